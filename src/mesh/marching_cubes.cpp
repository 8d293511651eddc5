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

// The table is a constant of the cube's topology: it is built at compile time (kCaseTable below),
// so no extraction pays for it. Everything here is constexpr and allocation-free for that.

constexpr int edgeBetween(int c, int d) {
  const int axis = __builtin_ctz(unsigned(c ^ d));
  const int lower = c < d ? c : d;
  const int bx = lower & 1, by = lower >> 1 & 1, bz = lower >> 2 & 1;
  const int b = axis == 0 ? by | bz << 1 : axis == 1 ? bx | bz << 1 : bx | by << 1;
  return axis * 4 + b;
}

constexpr Vec3 cornerPosition(int n) {
  return {double(n & 1), double(n >> 1 & 1), double(n >> 2 & 1)};
}

constexpr Vec3 edgeMidpoint(int e) {
  const auto d = edgeOffset(e);
  Vec3 p{double(d[0]), double(d[1]), double(d[2])};
  p[e / 4] = 0.5;
  return p;
}

// The two cell faces edge e lies on, as 2 * axis + side.
constexpr std::array<int, 2> edgeFaces(int e) {
  const auto d = edgeOffset(e);
  const int axis = e / 4, a = (axis + 1) % 3, b = (axis + 2) % 3;
  return {2 * a + d[a], 2 * b + d[b]};
}

constexpr bool shareFace(int e1, int e2) {
  for (int f1 : edgeFaces(e1))
    for (int f2 : edgeFaces(e2))
      if (f1 == f2) return true;
  return false;
}

// A contour loop's edge ids (at most the 12 edges), and the triangles of one loop or one entry.
struct EdgeLoop {
  int length = 0;
  std::array<int, 12> edges{};
};
struct LoopTriangles {
  int count = 0;
  std::array<std::array<int, 3>, 12> triangles{};
  constexpr void push(int a, int b, int c) { triangles[std::size_t(count++)] = {a, b, c}; }
};

// The loop's vertices first .. last (inclusive, cyclically from `first`), then `extra` if >= 0.
constexpr EdgeLoop subLoop(const EdgeLoop& loop, int first, int last, int extra) {
  EdgeLoop part;
  for (int i = first; i <= last; ++i)
    part.edges[std::size_t(part.length++)] = loop.edges[std::size_t(i)];
  if (extra >= 0) part.edges[std::size_t(part.length++)] = extra;
  return part;
}

// Triangulates a contour loop without a diagonal between two vertices of one cell face: such a
// diagonal could be drawn by the neighbouring cell too, and four triangles would share an edge.
// Diagonals through the cell's interior belong to this cell alone. Backtracking over the apex of
// the triangle on edge (loop[0], loop[1]); loops have at most 12 vertices.
constexpr bool triangulate(const EdgeLoop& loop, LoopTriangles& out) {
  const int n = loop.length;
  const auto& v = loop.edges;
  if (n < 3) return n == 0;
  if (n == 3) {
    out.push(v[0], v[1], v[2]);
    return true;
  }
  for (int k = 2; k < n; ++k) {
    // Chords (loop[1], loop[k]) unless k == 2, and (loop[k], loop[0]) unless k == n - 1.
    if (k != 2 && shareFace(v[1], v[std::size_t(k)])) continue;
    if (k != n - 1 && shareFace(v[std::size_t(k)], v[0])) continue;
    const EdgeLoop left = subLoop(loop, 1, k, -1);
    const EdgeLoop right = subLoop(loop, k, n - 1, v[0]);
    const int mark = out.count;
    out.push(v[0], v[1], v[std::size_t(k)]);
    if ((left.length < 3 || triangulate(left, out)) &&
        (right.length < 3 || triangulate(right, out)))
      return true;
    out.count = mark;
  }
  return false;
}

constexpr std::array<std::array<uint8_t, 4>, 6> buildFaceCorners() {
  std::array<std::array<uint8_t, 4>, 6> corners{};
  for (int axis = 0; axis < 3; ++axis)
    for (int side = 0; side < 2; ++side) {
      // Tangent axes (u, v) with u x v = the face's outward normal.
      const int u = side ? (axis + 1) % 3 : (axis + 2) % 3;
      const int v = side ? (axis + 2) % 3 : (axis + 1) % 3;
      const int base = side << axis;
      const int uv[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
      for (int k = 0; k < 4; ++k)
        corners[std::size_t(2 * axis + side)][std::size_t(k)] =
            uint8_t(base | uv[k][0] << u | uv[k][1] << v);
    }
  return corners;
}

// The faces of a case with two inside corners on one diagonal and two outside on the other.
constexpr uint8_t ambiguousFacesOf(const std::array<std::array<uint8_t, 4>, 6>& faceCorners,
                                   int cubeCase) {
  auto inside = [&](int corner) { return (cubeCase >> corner & 1) != 0; };
  uint8_t faces = 0;
  for (int f = 0; f < 6; ++f) {
    const auto& c = faceCorners[std::size_t(f)];
    if (inside(c[0]) == inside(c[2]) && inside(c[1]) == inside(c[3]) &&
        inside(c[0]) != inside(c[1]))
      faces |= uint8_t(1u << f);
  }
  return faces;
}

// The entry of one case under face bits `faceBits` (bit f: face f's inside corners connect; read on
// ambiguous faces only), by walking the face contours. On each face, viewed from outside the cell
// with its corners counter-clockwise, a contour segment runs from an edge where the walk leaves the
// inside (inside -> outside corner) to the edge where it re-enters, so the inside lies to the
// segment's left. A cube edge is inside->outside on exactly one of its two faces (the faces
// traverse it in opposite directions), so every edge vertex has one successor and the segments
// close into loops; each loop is fanned into triangles.
constexpr CaseEntry buildEntry(const std::array<std::array<uint8_t, 4>, 6>& faceCorners,
                               int cubeCase, unsigned ambiguous, unsigned faceBits) {
  auto inside = [&](int corner) { return (cubeCase >> corner & 1) != 0; };
  std::array<int, 12> next{};
  for (int& n : next) n = -1;
  for (int f = 0; f < 6; ++f) {
    const auto& c = faceCorners[std::size_t(f)];
    const bool ambiguousFace = ambiguous >> f & 1;
    const bool connected = faceBits >> f & 1;
    for (int k = 0; k < 4; ++k) {
      if (!(inside(c[std::size_t(k)]) && !inside(c[std::size_t((k + 1) % 4)]))) continue;
      int m;
      if (ambiguousFace && !connected) {
        m = (k + 3) % 4;  // the inside corner c[k] is cut off on its own
      } else {
        m = (k + 1) % 4;  // skip outside corners to the next outside -> inside edge
        while (!(!inside(c[std::size_t(m)]) && inside(c[std::size_t((m + 1) % 4)])))
          m = (m + 1) % 4;
      }
      next[std::size_t(edgeBetween(c[std::size_t(k)], c[std::size_t((k + 1) % 4)]))] =
          edgeBetween(c[std::size_t(m)], c[std::size_t((m + 1) % 4)]);
    }
  }
  CaseEntry entry;
  std::array<bool, 12> visited{};
  for (int start = 0; start < 12; ++start) {
    if (next[std::size_t(start)] < 0 || visited[std::size_t(start)]) continue;
    EdgeLoop loop;
    for (int e = start; !visited[std::size_t(e)]; e = next[std::size_t(e)]) {
      visited[std::size_t(e)] = true;
      loop.edges[std::size_t(loop.length++)] = e;
    }
    LoopTriangles triangles;
    if (!triangulate(loop, triangles)) {
      // No admissible triangulation (the loop runs through both segments of an ambiguous
      // face): fan it around a vertex of its own at the loop's centroid.
      triangles.count = 0;
      const int centre = 12 + entry.centreCount;
      uint16_t members = 0;
      for (int i = 0; i < loop.length; ++i) {
        triangles.push(centre, loop.edges[std::size_t(i)],
                       loop.edges[std::size_t((i + 1) % loop.length)]);
        members |= uint16_t(1u << loop.edges[std::size_t(i)]);
      }
      entry.centreLoops[entry.centreCount++] = members;
    }
    for (int t = 0; t < triangles.count; ++t) {
      const std::size_t first = std::size_t(3 * entry.triangleCount++);
      for (std::size_t k = 0; k < 3; ++k)
        entry.edges[first + k] = uint8_t(triangles.triangles[std::size_t(t)][k]);
    }
  }
  return entry;
}

constexpr CaseTable buildCaseTable() {
  CaseTable table;
  table.faceCorners = buildFaceCorners();
  int entries = 0;
  for (int cubeCase = 0; cubeCase < 256; ++cubeCase) {
    const unsigned ambiguous = ambiguousFacesOf(table.faceCorners, cubeCase);
    table.ambiguousFaces[std::size_t(cubeCase)] = uint8_t(ambiguous);
    for (unsigned amb = ambiguous; amb; amb &= amb - 1)
      for (const uint8_t corner : table.faceCorners[std::size_t(__builtin_ctz(amb))])
        table.ambiguousCorners[std::size_t(cubeCase)] |= uint8_t(1u << corner);
    table.firstEntry[std::size_t(cubeCase)] = uint16_t(entries);
    const int faces = __builtin_popcount(ambiguous);
    for (unsigned decisions = 0; decisions < 1u << faces; ++decisions) {
      // Decision bit k belongs to the k-th ambiguous face (faceDecisions' order).
      unsigned faceBits = 0;
      int k = 0;
      for (unsigned amb = ambiguous; amb; amb &= amb - 1, ++k)
        faceBits |= (decisions >> k & 1) << __builtin_ctz(amb);
      if (entries == kCaseEntryCount)
        throw "marching cubes: more case entries than kCaseEntryCount";
      table.entries[std::size_t(entries++)] =
          buildEntry(table.faceCorners, cubeCase, ambiguous, faceBits);
    }
  }
  if (entries != kCaseEntryCount) throw "marching cubes: fewer case entries than kCaseEntryCount";

  // Orientation: with only corner 0 inside, the outward normal points away from it, to
  // (1,1,1). Reverse every triangle if the walk's winding came out the other way.
  const CaseEntry& single = table.entry(1, 0);
  const Vec3 a = edgeMidpoint(single.edges[0]), b = edgeMidpoint(single.edges[1]),
             c = edgeMidpoint(single.edges[2]);
  if (dot(cross(b - a, c - a), Vec3{1, 1, 1} - cornerPosition(0)) < 0)
    for (CaseEntry& entry : table.entries)
      for (int t = 0; t < entry.triangleCount; ++t) std::swap(entry.edges[3 * t + 1], entry.edges[3 * t + 2]);
  return table;
}

constexpr CaseTable kCaseTable = buildCaseTable();

}  // namespace

const CaseTable& caseTable() { return kCaseTable; }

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
    isoFloat_ = floatThreshold(iso);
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
