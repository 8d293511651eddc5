// Private to the marching-cubes translation units: the case table built from the cube's topology,
// and the slab sweep shared by the samples path and the spline path (docs/meshes.md).
//
// Topology. Corner n of a cell sits at (n&1, (n>>1)&1, (n>>2)&1). Edge e has axis e/4 and the
// other two coordinates in the bits of e%4 (x edges: y = bit0, z = bit1; y edges: x = bit0,
// z = bit1; z edges: x = bit0, y = bit1). A corner is inside when its value is > iso.
//
// Ambiguous faces (two inside corners on one diagonal, two outside on the other) are resolved by
// the asymptotic decider (Nielson & Hamann 1991): the bilinear interpolant's saddle lies above
// iso exactly when (a-iso)(c-iso) > (b-iso)(d-iso), with a, c the inside diagonal. Both cells that
// share a face evaluate these two products of the same two pairs of numbers, so they decide alike
// (the products are commutative in IEEE arithmetic; no sum whose order could differ is involved).
// The per-cell polygons are the closed walks of the face contours; a cell's interior ambiguity is
// resolved by never adding a tunnel (each walk becomes its own sheet), which keeps the mesh closed.
#pragma once

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <utility>
#include <vector>

#include "isospline/core/math.h"
#include "isospline/mesh/triangle_mesh.h"
#include "isospline/volume/volume.h"

namespace isospline::mc {

// The largest float <= iso: for a float v, v > iso (in double) exactly when v > it, so a float
// classification agrees with the sweep's double test.
inline float floatThreshold(double iso) {
  float threshold = float(iso);
  if (double(threshold) > iso) threshold = std::nextafter(threshold, -INFINITY);
  return threshold;
}

// Triangles of one (case, face decision) pair as cube edge ids, wound counter-clockwise seen from
// outside (towards lower values) in a right-handed index space.
// Ids 12.. name extra vertices at the centroid of a contour loop that has no triangulation
// free of same-face diagonals (centreLoops: the loop's edges as a bit mask).
struct CaseEntry {
  uint8_t triangleCount = 0;
  uint8_t centreCount = 0;
  std::array<uint8_t, 36> edges{};  // at most 12 triangles (12 edge vertices)
  std::array<uint16_t, 4> centreLoops{};
};

// Only the decisions on a case's ambiguous faces can change its walk, so a case has one entry per
// combination of those: 656 entries in all (an index of case and all six face bits would hold
// 16384, nearly all copies, 750 KB to build and to miss in cache).
inline constexpr int kCaseEntryCount = 656;

struct CaseTable {
  std::array<CaseEntry, kCaseEntryCount> entries{};
  // Case c's entries start at firstEntry[c]; see entry().
  std::array<uint16_t, 256> firstEntry{};
  // Per case: which faces are ambiguous (bit f), and the corners of those faces (bit n), the
  // values faceDecisions reads.
  std::array<uint8_t, 256> ambiguousFaces{}, ambiguousCorners{};
  // Per face f = 2 * axis + side: its corners counter-clockwise seen from outside the cell.
  std::array<std::array<uint8_t, 4>, 6> faceCorners{};
  // `decisions` bit k: whether the inside corners of the case's k-th ambiguous face (in increasing
  // face order) connect, as faceDecisions returns it.
  constexpr const CaseEntry& entry(unsigned cubeCase, unsigned decisions) const {
    return entries[std::size_t(firstEntry[cubeCase] + decisions)];
  }
  constexpr CaseEntry& entry(unsigned cubeCase, unsigned decisions) {
    return entries[std::size_t(firstEntry[cubeCase] + decisions)];
  }
};

const CaseTable& caseTable();

// Offsets of edge e's lower end point and its axis.
inline constexpr std::array<int, 3> edgeOffset(int e) {
  const int axis = e / 4, b = e % 4;
  if (axis == 0) return {0, b & 1, b >> 1};
  if (axis == 1) return {b & 1, 0, b >> 1};
  return {b & 1, b >> 1, 0};
}

// One emitted vertex: index-space position and index-space outward normal direction (not yet
// transformed or normalised).
struct IndexVertex {
  Vec3 position;
  Vec3 outward;
};

// The vertex on the sample grid's edge from point (x, y, z) along `axis` (values v0 at the point,
// v1 at the other end): linear interpolation, and the outward direction from central differences
// of the samples at both ends (one-sided at the border), interpolated alike.
IndexVertex sampleEdgeVertex(const Volume& volume, int64_t x, int64_t y, int64_t z, int axis, double v0, double v1,
                             double iso);

// What a slab produced, with vertex ids local to the slab. Vertices on the slab's bottom and top
// planes carry their plane edge key so neighbouring slabs can be stitched by edge id.
struct SlabOutput {
  std::vector<std::array<float, 3>> positions, normals;  // world space; normals unit, outward
  std::vector<std::array<uint32_t, 3>> triangles;
  std::vector<std::pair<uint64_t, uint32_t>> bottomKeys, topKeys;
};

// Scratch of one thread: per plane edge-vertex ids (-1 when none yet) and the entries to reset.
struct SweepScratch {
  std::vector<int32_t> xEdges[2], yEdges[2], zEdges;
  std::vector<uint32_t> touchedX[2], touchedY[2], touchedZ;
  std::size_t lastVertices = 0, lastTriangles = 0;
  void prepare(std::size_t planeSize) {
    for (int s = 0; s < 2; ++s) {
      if (xEdges[s].size() != planeSize) xEdges[s].assign(planeSize, -1);
      if (yEdges[s].size() != planeSize) yEdges[s].assign(planeSize, -1);
    }
    if (zEdges.size() != planeSize) zEdges.assign(planeSize, -1);
  }
  static void reset(std::vector<int32_t>& ids, std::vector<uint32_t>& touched) {
    for (uint32_t t : touched) ids[t] = -1;
    touched.clear();
  }
};

// Sweeps the grid points [0,gx) x [0,gy) x [z0, z1] of a virtual grid, emitting the triangles
// of cells in layers [z0, z1). `source` provides:
//   const ValueT* plane(int64_t z)           values of plane z (x fastest), valid wherever a
//                                            visited cell needs them; may reuse storage for z-2
//   void forEachCell(int64_t z, F f)         calls f(x, y) for the candidate cells of layer z
//   IndexVertex vertex(x, y, z, axis, v0, v1)  the vertex on the edge from point (x,y,z) along axis
//   IndexVertex refineCentre(Vec3 p)         a loop-centroid vertex at index point p (may move it
//                                            onto the surface); a zero `outward` keeps the mean
//                                            of the loop's normals
// `lastSlab` says whether plane z1 belongs to no further slab (its vertices get no key).
// Vertices go to world space as they are made (`worldFromIndex`, normals by `gradientToWorld`,
// the inverse transpose); a mirrored map reverses the winding.
struct WorldMap {
  Affine worldFromIndex, indexFromWorld;
  Mat3 gradientToWorld;
  bool mirrored = false;
  WorldMap(const Affine& w, const Mat3& g)
      : worldFromIndex(w), indexFromWorld(w.inverse()), gradientToWorld(g), mirrored(w.linear.determinant() < 0) {}
};

// A vertex as the mesh stores it: world position and unit outward normal, rounded to float. Both
// extractors go through this one function, so that they round alike.
struct WorldVertex {
  std::array<float, 3> position, normal;
};
inline WorldVertex toWorld(const WorldMap& map, const Vec3& position, const Vec3& outward) {
  const Vec3 p = map.worldFromIndex.point(position);
  const Vec3 n = normalize(map.gradientToWorld * outward);
  return {{float(p.x), float(p.y), float(p.z)}, {float(n.x), float(n.y), float(n.z)}};
}

inline void pushVertex(const WorldMap& map, const Vec3& position, const Vec3& outward, SlabOutput& out) {
  const WorldVertex v = toWorld(map, position, outward);
  out.positions.push_back(v.position);
  out.normals.push_back(v.normal);
}

// The face decisions of a cell (CaseTable::entry's `decisions`) from its corner values: the
// asymptotic decider on each ambiguous face (see the top of this file).
inline unsigned faceDecisions(const CaseTable& table, unsigned cubeCase, const double v[8], double iso) {
  unsigned decisions = 0;
  int k = 0;
  for (unsigned amb = table.ambiguousFaces[cubeCase]; amb; amb &= amb - 1, ++k) {
    const int f = __builtin_ctz(amb);
    const auto& c = table.faceCorners[f];
    const double p02 = (v[c[0]] - iso) * (v[c[2]] - iso);
    const double p13 = (v[c[1]] - iso) * (v[c[3]] - iso);
    // The saddle is inside (inside corners connect) when the inside diagonal's product wins.
    const bool connected = (cubeCase >> c[0] & 1) ? p02 > p13 : p13 > p02;
    decisions |= unsigned(connected) << k;
  }
  return decisions;
}

// A loop-centroid vertex (CaseEntry::centreLoops): at the mean of its loop's vertices as the mesh
// stores them (world, float), summed in edge-id order, mapped back to index space; its outward
// direction from `outwardAt(index point)` (the spline's gradient), or where that is zero (the
// samples) the normalised sum of the loop's normals.
template <class MemberVertex, class OutwardAt>
inline WorldVertex loopCentre(const WorldMap& map, uint16_t loop, MemberVertex&& member, OutwardAt&& outwardAt) {
  Vec3 world, normal;
  int count = 0;
  for (unsigned m = loop; m; m &= m - 1) {
    const WorldVertex v = member(__builtin_ctz(m));
    world += Vec3{v.position[0], v.position[1], v.position[2]};
    normal += Vec3{v.normal[0], v.normal[1], v.normal[2]};
    ++count;
  }
  const Vec3 index = map.indexFromWorld.point(world / double(count));
  const Vec3 outward = outwardAt(index);
  if (dot(outward, outward) > 0) return toWorld(map, index, outward);
  const Vec3 p = map.worldFromIndex.point(index);
  const Vec3 n = normalize(normal);
  return {{float(p.x), float(p.y), float(p.z)}, {float(n.x), float(n.y), float(n.z)}};
}

template <class Source>
void sweepSlab(Source& source, int64_t gx, int64_t gy, int64_t z0, int64_t z1, double iso,
               bool firstSlab, bool lastSlab, const WorldMap& map, SweepScratch& scratch, SlabOutput& out) {
  const CaseTable& table = caseTable();
  const std::size_t planeSize = static_cast<std::size_t>(gx * gy);
  scratch.prepare(planeSize);
  // Neighbouring slabs are alike: reserve what this thread's previous slab needed.
  out.positions.reserve(scratch.lastVertices + scratch.lastVertices / 4);
  out.normals.reserve(scratch.lastVertices + scratch.lastVertices / 4);
  out.triangles.reserve(scratch.lastTriangles + scratch.lastTriangles / 4);
  auto* lo = source.plane(z0);
  for (int64_t z = z0; z < z1; ++z) {
    const int lower = int(z - z0) & 1, upper = lower ^ 1;
    auto* hi = source.plane(z + 1);
    auto vertexId = [&](int64_t x, int64_t y, int dz, int axis, double v0, double v1) -> uint32_t {
      const uint32_t at = static_cast<uint32_t>(x + gx * y);
      std::vector<int32_t>* ids;
      std::vector<uint32_t>* touched;
      if (axis == 2) {
        ids = &scratch.zEdges;
        touched = &scratch.touchedZ;
      } else {
        const int slot = dz ? upper : lower;
        ids = axis == 0 ? &scratch.xEdges[slot] : &scratch.yEdges[slot];
        touched = axis == 0 ? &scratch.touchedX[slot] : &scratch.touchedY[slot];
      }
      int32_t& id = (*ids)[at];
      if (id >= 0) return static_cast<uint32_t>(id);
      id = static_cast<int32_t>(out.positions.size());
      touched->push_back(at);
      const IndexVertex made = source.vertex(x, y, z + dz, axis, v0, v1);
      pushVertex(map, made.position, made.outward, out);
      if (axis != 2) {
        const uint64_t key = uint64_t(at) * 2 + uint64_t(axis);
        if (dz == 0 && z == z0 && !firstSlab) out.bottomKeys.emplace_back(key, uint32_t(id));
        if (dz == 1 && z + 1 == z1 && !lastSlab) out.topKeys.emplace_back(key, uint32_t(id));
      }
      return static_cast<uint32_t>(id);
    };
    source.forEachCell(z, [&](int64_t x, int64_t y) {
      const std::size_t at = static_cast<std::size_t>(x + gx * y);
      const double v[8] = {double(lo[at]),      double(lo[at + 1]),      double(lo[at + gx]),
                           double(lo[at + gx + 1]), double(hi[at]),      double(hi[at + 1]),
                           double(hi[at + gx]), double(hi[at + gx + 1])};
      unsigned cubeCase = 0;
      for (int n = 0; n < 8; ++n) cubeCase |= unsigned(v[n] > iso) << n;
      if (cubeCase == 0 || cubeCase == 255) return;
      const CaseEntry& entry = table.entry(cubeCase, faceDecisions(table, cubeCase, v, iso));
      uint32_t ids[16];
      uint16_t have = 0;
      auto edgeVertex = [&](int e) {
        if (!(have >> e & 1)) {
          const auto d = edgeOffset(e);
          const int axis = e / 4;
          const int c0 = d[0] + 2 * d[1] + 4 * d[2];
          const int c1 = c0 + (1 << axis);
          ids[e] = vertexId(x + d[0], y + d[1], d[2], axis, v[c0], v[c1]);
          have |= uint16_t(1u << e);
        }
        return ids[e];
      };
      for (int c = 0; c < entry.centreCount; ++c) {
        Vec3 world, normal;
        int count = 0;
        for (unsigned m = entry.centreLoops[c]; m; m &= m - 1) {
          const uint32_t member = edgeVertex(__builtin_ctz(m));
          const auto& p = out.positions[member];
          const auto& n = out.normals[member];
          world += Vec3{p[0], p[1], p[2]};
          normal += Vec3{n[0], n[1], n[2]};
          ++count;
        }
        const IndexVertex centre = source.refineCentre(map.indexFromWorld.point(world / double(count)));
        ids[12 + c] = static_cast<uint32_t>(out.positions.size());
        if (dot(centre.outward, centre.outward) > 0) {
          pushVertex(map, centre.position, centre.outward, out);
        } else {
          const Vec3 p = map.worldFromIndex.point(centre.position), n = normalize(normal);
          out.positions.push_back({float(p.x), float(p.y), float(p.z)});
          out.normals.push_back({float(n.x), float(n.y), float(n.z)});
        }
      }
      for (int t = 0; t < entry.triangleCount; ++t) {
        const uint8_t* e = &entry.edges[3 * t];
        const uint32_t a = e[0] < 12 ? edgeVertex(e[0]) : ids[e[0]];
        const uint32_t b = e[1] < 12 ? edgeVertex(e[1]) : ids[e[1]];
        const uint32_t d = e[2] < 12 ? edgeVertex(e[2]) : ids[e[2]];
        if (map.mirrored)
          out.triangles.push_back({a, d, b});
        else
          out.triangles.push_back({a, b, d});
      }
    });
    // Plane z is done: its x/y edge ids and the layer's z edge ids are no longer needed.
    SweepScratch::reset(scratch.xEdges[lower], scratch.touchedX[lower]);
    SweepScratch::reset(scratch.yEdges[lower], scratch.touchedY[lower]);
    SweepScratch::reset(scratch.zEdges, scratch.touchedZ);
    lo = hi;
  }
  for (int s = 0; s < 2; ++s) {
    SweepScratch::reset(scratch.xEdges[s], scratch.touchedX[s]);
    SweepScratch::reset(scratch.yEdges[s], scratch.touchedY[s]);
  }
  scratch.lastVertices = out.positions.size();
  scratch.lastTriangles = out.triangles.size();
}

// Stitches slabs (in z order) by plane edge keys.
TriangleMesh assembleSlabs(std::vector<SlabOutput>& slabs);

}  // namespace isospline::mc
