// The case table and the slab stitching shared by every extractor, and the slab-sweep reference
// extractor of the raw samples (the samples path before the edge-based one of
// marching_cubes_edges.cpp, kept as its test oracle). Conventions: marching_cubes_engine.h.
#include "isospline/mesh/marching_cubes.h"

#include <tbb/parallel_for.h>

#include <cmath>

#include "isospline/core/error.h"
#include "marching_cubes_engine.h"

namespace isospline::mc {
namespace {

int edgeBetween(int c, int d) {
  const int axis = __builtin_ctz(unsigned(c ^ d));
  const int lower = std::min(c, d);
  const int bx = lower & 1, by = lower >> 1 & 1, bz = lower >> 2 & 1;
  const int b = axis == 0 ? by | bz << 1 : axis == 1 ? bx | bz << 1 : bx | by << 1;
  return axis * 4 + b;
}

Vec3 cornerPosition(int n) { return {double(n & 1), double(n >> 1 & 1), double(n >> 2 & 1)}; }

Vec3 edgeMidpoint(int e) {
  const auto d = edgeOffset(e);
  Vec3 p{double(d[0]), double(d[1]), double(d[2])};
  p[e / 4] = 0.5;
  return p;
}

// The two cell faces edge e lies on, as 2 * axis + side.
std::array<int, 2> edgeFaces(int e) {
  const auto d = edgeOffset(e);
  const int axis = e / 4, a = (axis + 1) % 3, b = (axis + 2) % 3;
  return {2 * a + d[a], 2 * b + d[b]};
}

bool shareFace(int e1, int e2) {
  for (int f1 : edgeFaces(e1))
    for (int f2 : edgeFaces(e2))
      if (f1 == f2) return true;
  return false;
}

// Triangulates a contour loop without a diagonal between two vertices of one cell face: such a
// diagonal could be drawn by the neighbouring cell too, and four triangles would share an edge.
// Diagonals through the cell's interior belong to this cell alone. Backtracking over the apex of
// the triangle on edge (loop[0], loop[1]); loops have at most 12 vertices.
bool triangulate(const std::vector<int>& loop, std::vector<std::array<int, 3>>& out) {
  const std::size_t n = loop.size();
  if (n < 3) return n == 0;
  if (n == 3) {
    out.push_back({loop[0], loop[1], loop[2]});
    return true;
  }
  for (std::size_t k = 2; k < n; ++k) {
    // Chords (loop[1], loop[k]) unless k == 2, and (loop[k], loop[0]) unless k == n - 1.
    if (k != 2 && shareFace(loop[1], loop[k])) continue;
    if (k != n - 1 && shareFace(loop[k], loop[0])) continue;
    std::vector<int> left(loop.begin() + 1, loop.begin() + long(k) + 1);
    std::vector<int> right(loop.begin() + long(k), loop.end());
    right.push_back(loop[0]);
    const std::size_t mark = out.size();
    out.push_back({loop[0], loop[1], loop[k]});
    if ((left.size() < 3 || triangulate(left, out)) && (right.size() < 3 || triangulate(right, out))) return true;
    out.resize(mark);
  }
  return false;
}

// Builds every (case, face decision) entry by walking the face contours. On each face, viewed
// from outside the cell with its corners counter-clockwise, a contour segment runs from an edge
// where the walk leaves the inside (inside -> outside corner) to the edge where it re-enters, so
// the inside lies to the segment's left. A cube edge is inside->outside on exactly one of its two
// faces (the faces traverse it in opposite directions), so every edge vertex has one successor
// and the segments close into loops; each loop is fanned into triangles.
CaseTable buildCaseTable() {
  CaseTable table;
  for (int axis = 0; axis < 3; ++axis)
    for (int side = 0; side < 2; ++side) {
      // Tangent axes (u, v) with u x v = the face's outward normal.
      const int u = side ? (axis + 1) % 3 : (axis + 2) % 3;
      const int v = side ? (axis + 2) % 3 : (axis + 1) % 3;
      const int base = side << axis;
      const int uv[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
      for (int k = 0; k < 4; ++k)
        table.faceCorners[2 * axis + side][k] = uint8_t(base | uv[k][0] << u | uv[k][1] << v);
    }

  table.entries.resize(256 * 64);
  for (int cubeCase = 0; cubeCase < 256; ++cubeCase) {
    auto inside = [&](int corner) { return (cubeCase >> corner & 1) != 0; };
    for (int f = 0; f < 6; ++f) {
      const auto& c = table.faceCorners[f];
      if (inside(c[0]) == inside(c[2]) && inside(c[1]) == inside(c[3]) && inside(c[0]) != inside(c[1]))
        table.ambiguousFaces[cubeCase] |= uint8_t(1u << f);
    }
    const unsigned ambiguous = table.ambiguousFaces[cubeCase];
    for (int faceBits = 0; faceBits < 64; ++faceBits) {
      // Only the bits of ambiguous faces change the walk: the other entries are copies (this
      // table is built once per process, inside the first extraction's time).
      if (unsigned(faceBits) & ~ambiguous) {
        table.entries[(cubeCase << 6) | faceBits] = table.entries[(cubeCase << 6) | (unsigned(faceBits) & ambiguous)];
        continue;
      }
      int next[12];
      std::fill(std::begin(next), std::end(next), -1);
      for (int f = 0; f < 6; ++f) {
        const auto& c = table.faceCorners[f];
        const bool ambiguous = table.ambiguousFaces[cubeCase] >> f & 1;
        const bool connected = faceBits >> f & 1;
        for (int k = 0; k < 4; ++k) {
          if (!(inside(c[k]) && !inside(c[(k + 1) % 4]))) continue;
          int m;
          if (ambiguous && !connected) {
            m = (k + 3) % 4;  // the inside corner c[k] is cut off on its own
          } else {
            m = (k + 1) % 4;  // skip outside corners to the next outside -> inside edge
            while (!(!inside(c[m]) && inside(c[(m + 1) % 4]))) m = (m + 1) % 4;
          }
          next[edgeBetween(c[k], c[(k + 1) % 4])] = edgeBetween(c[m], c[(m + 1) % 4]);
        }
      }
      CaseEntry& entry = table.entries[(cubeCase << 6) | faceBits];
      bool visited[12] = {};
      for (int start = 0; start < 12; ++start) {
        if (next[start] < 0 || visited[start]) continue;
        int loop[12], length = 0;
        for (int e = start; !visited[e]; e = next[e]) {
          visited[e] = true;
          loop[length++] = e;
        }
        std::vector<std::array<int, 3>> triangles;
        if (!triangulate(std::vector<int>(loop, loop + length), triangles)) {
          // No admissible triangulation (the loop runs through both segments of an ambiguous
          // face): fan it around a vertex of its own at the loop's centroid.
          triangles.clear();
          const int centre = 12 + entry.centreCount;
          uint16_t members = 0;
          for (int i = 0; i < length; ++i) {
            triangles.push_back({centre, loop[i], loop[(i + 1) % length]});
            members |= uint16_t(1u << loop[i]);
          }
          entry.centreLoops[entry.centreCount++] = members;
        }
        for (const auto& t : triangles) {
          uint8_t* tri = &entry.edges[3 * entry.triangleCount++];
          for (int k = 0; k < 3; ++k) tri[k] = uint8_t(t[k]);
        }
      }
    }
  }

  // Orientation: with only corner 0 inside, the outward normal points away from it, to
  // (1,1,1). Reverse every triangle if the walk's winding came out the other way.
  const CaseEntry& single = table.entries[1 << 6];
  const Vec3 a = edgeMidpoint(single.edges[0]), b = edgeMidpoint(single.edges[1]),
             c = edgeMidpoint(single.edges[2]);
  if (dot(cross(b - a, c - a), Vec3{1, 1, 1} - cornerPosition(0)) < 0)
    for (CaseEntry& entry : table.entries)
      for (int t = 0; t < entry.triangleCount; ++t) std::swap(entry.edges[3 * t + 1], entry.edges[3 * t + 2]);
  return table;
}

}  // namespace

const CaseTable& caseTable() {
  static const CaseTable table = buildCaseTable();
  return table;
}

namespace {

// Central differences of the samples at grid point q (one-sided at the border), read through
// strides: this runs twice per vertex and is most of the samples path's vertex cost.
Vec3 centralDifference(const Volume& volume, const std::array<int64_t, 3>& q) {
  const float* at = volume.data() + volume.linearIndex(q[0], q[1], q[2]);
  const int64_t stride[3] = {1, volume.dims[0], volume.dims[0] * volume.dims[1]};
  Vec3 g;
  for (int a = 0; a < 3; ++a) {
    const int64_t down = q[a] > 0 ? stride[a] : 0, up = q[a] + 1 < volume.dims[a] ? stride[a] : 0;
    const double span = double(down != 0) + double(up != 0);
    g[a] = span > 0 ? (double(at[up]) - at[-down]) / span : 0.0;
  }
  return g;
}

}  // namespace

IndexVertex sampleEdgeVertex(const Volume& volume, int64_t x, int64_t y, int64_t z, int axis, double v0, double v1,
                             double iso) {
  const double t = (iso - v0) / (v1 - v0);
  std::array<int64_t, 3> q{x, y, z};
  Vec3 p{double(x), double(y), double(z)};
  p[axis] += t;
  const Vec3 g0 = centralDifference(volume, q);
  ++q[axis];
  const Vec3 g1 = centralDifference(volume, q);
  Vec3 outward = -(g0 * (1 - t) + g1 * t);
  // A flat gradient (e.g. a thin plate sampled once) still has the edge's own sign change.
  if (!(dot(outward, outward) > 0)) {
    outward = Vec3{};
    outward[axis] = v1 > v0 ? -1 : 1;
  }
  return {p, outward};
}

TriangleMesh assembleSlabs(std::vector<SlabOutput>& slabs) {
  // Vertices a slab shares with the slab below (same plane edge key) take the lower slab's id.
  const std::size_t slabCount = slabs.size();
  std::vector<std::vector<int64_t>> duplicateOf(slabCount);  // local -> local id in slab s-1
  for (std::size_t s = 1; s < slabCount; ++s) {
    auto& below = slabs[s - 1].topKeys;
    auto& here = slabs[s].bottomKeys;
    std::sort(below.begin(), below.end());
    std::sort(here.begin(), here.end());
    duplicateOf[s].assign(slabs[s].positions.size(), -1);
    std::size_t i = 0;
    for (const auto& [key, local] : here) {
      while (i < below.size() && below[i].first < key) ++i;
      if (i < below.size() && below[i].first == key) duplicateOf[s][local] = below[i].second;
    }
  }
  std::vector<std::vector<uint32_t>> globalId(slabCount);
  std::vector<std::size_t> firstTriangle(slabCount + 1, 0);
  uint32_t vertexCount = 0;
  for (std::size_t s = 0; s < slabCount; ++s) {
    globalId[s].resize(slabs[s].positions.size());
    for (std::size_t v = 0; v < slabs[s].positions.size(); ++v) {
      const int64_t dup = s > 0 ? duplicateOf[s][v] : -1;
      globalId[s][v] = dup >= 0 ? globalId[s - 1][std::size_t(dup)] : vertexCount++;
    }
    firstTriangle[s + 1] = firstTriangle[s] + slabs[s].triangles.size();
  }

  TriangleMesh mesh;
  mesh.vertices.resize(vertexCount);
  mesh.normals.resize(vertexCount);
  mesh.triangles.resize(firstTriangle[slabCount]);
  tbb::parallel_for(std::size_t(0), slabCount, [&](std::size_t s) {
    const SlabOutput& slab = slabs[s];
    for (std::size_t v = 0; v < slab.positions.size(); ++v) {
      if (s > 0 && duplicateOf[s][v] >= 0) continue;
      const uint32_t g = globalId[s][v];
      mesh.vertices[g] = slab.positions[v];
      mesh.normals[g] = slab.normals[v];
    }
    for (std::size_t t = 0; t < slab.triangles.size(); ++t) {
      const auto& tri = slab.triangles[t];
      mesh.triangles[firstTriangle[s] + t] = {globalId[s][tri[0]], globalId[s][tri[1]], globalId[s][tri[2]]};
    }
  });
  return mesh;
}

namespace {

// The raw samples as the virtual grid; normals from central differences of the samples
// (one-sided at the border), interpolated along the edge.
class SampleSource {
 public:
  explicit SampleSource(const Volume& volume) : volume_(volume), n_(volume.dims) {}

  // Also classifies the plane's points (inside = 1), for the fast skip in forEachCell.
  const float* plane(int64_t z) {
    const std::size_t size = std::size_t(n_[0] * n_[1]);
    const float* values = volume_.data() + std::size_t(z) * size;
    std::vector<uint8_t>& inside = inside_[z & 1];
    inside.resize(size);
    const float iso = isoFloat_;
    for (std::size_t i = 0; i < size; ++i) inside[i] = uint8_t(values[i] > iso);
    return values;
  }

  // Only the cells with corners on both sides. Per column x of a row of cells, 4 bits say which
  // of its corners (y, y+1) x (z, z+1) are inside; a cell is skipped when its two columns are
  // both all-outside or both all-inside. This scan is most of the work on large volumes.
  template <class F>
  void forEachCell(int64_t z, F&& f) {
    const uint8_t* lo = inside_[z & 1].data();
    const uint8_t* hi = inside_[(z + 1) & 1].data();
    const int64_t nx = n_[0];
    columns_.resize(std::size_t(nx));
    uint8_t* col = columns_.data();
    for (int64_t y = 0; y + 1 < n_[1]; ++y) {
      const std::size_t row = std::size_t(y * nx);
      for (int64_t x = 0; x < nx; ++x) {
        const std::size_t at = row + std::size_t(x);
        col[x] = uint8_t(lo[at] | lo[at + nx] << 1 | hi[at] << 2 | hi[at + nx] << 3);
      }
      for (int64_t x = 0; x + 1 < nx; ++x) {
        const unsigned a = col[x], b = col[x + 1];
        if ((a | b) == 0 || (a & b) == 15) continue;
        f(x, y);
      }
    }
  }

  IndexVertex vertex(int64_t x, int64_t y, int64_t z, int axis, double v0, double v1) const {
    return sampleEdgeVertex(volume_, x, y, z, axis, v0, v1, iso_);
  }

  IndexVertex refineCentre(const Vec3& p) const { return {p, Vec3{}}; }

  void setIso(double iso) {
    iso_ = iso;
    // For a float v, v > iso (in double) exactly when v > the largest float <= iso, so the
    // float classification agrees with the sweep's double test.
    isoFloat_ = float(iso);
    if (double(isoFloat_) > iso) isoFloat_ = std::nextafter(isoFloat_, -INFINITY);
  }

 private:
  const Volume& volume_;
  Dims n_;
  double iso_ = 0;
  float isoFloat_ = 0;
  std::vector<uint8_t> inside_[2];
  std::vector<uint8_t> columns_;
};

// Layers per slab: fixed (not per thread count) so the output does not depend on scheduling.
constexpr int64_t kSampleSlabLayers = 8;

}  // namespace
}  // namespace isospline::mc

namespace isospline {

TriangleMesh marchingCubesSamplesReference(const Volume& volume, double iso) {
  volume.validate();
  if (!std::isfinite(iso)) throw Error("--iso", "isovalue must be finite");
  const Dims& n = volume.dims;
  if (n[0] < 2 || n[1] < 2 || n[2] < 2) return {};
  const int64_t layers = n[2] - 1;
  const int64_t slabCount = (layers + mc::kSampleSlabLayers - 1) / mc::kSampleSlabLayers;
  std::vector<mc::SlabOutput> slabs(static_cast<std::size_t>(slabCount));
  tbb::enumerable_thread_specific<mc::SweepScratch> scratch;
  const mc::WorldMap map(volume.worldFromIndex(), volume.worldGradientFromIndexGradient());
  tbb::parallel_for(int64_t(0), slabCount, [&](int64_t s) {
    mc::SampleSource source(volume);
    source.setIso(iso);
    const int64_t z0 = s * mc::kSampleSlabLayers;
    const int64_t z1 = std::min(layers, z0 + mc::kSampleSlabLayers);
    mc::sweepSlab(source, n[0], n[1], z0, z1, iso, s == 0, s + 1 == slabCount, map, scratch.local(),
                  slabs[std::size_t(s)]);
  });
  return mc::assembleSlabs(slabs);
}

}  // namespace isospline
