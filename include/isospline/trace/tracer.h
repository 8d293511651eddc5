// The tracer interface: what the integrator (render/renderer.cpp) asks of a traversal. Behind it
// sit the Embree path (user geometry over the active cells, mesh triangles, the instance that
// carries worldFromIndex; embree_tracer.h) and the reference grid paths (`dda`, `march`;
// grid_tracer.h), so tiles, compositing and shading never branch on the acceleration structure.
//
// Hits come in two phases (style.md 5, Mitsuba's preliminary intersection): a tracer reports only
// t, the surface and where on it (a cell, or a triangle with barycentrics); the renderer computes
// the point, normal and epsilon once, for the accepted hit (render/surface.h). One exception, as
// Embree's own geometries fill in Ng: the Embree tracer may hand an implicit hit its analytic
// gradient (TraceScratch::hitGradients), which the accepting callback computes more cheaply.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

#include "isospline/core/math.h"
#include "isospline/core/ray.h"
#include "isospline/field/cell_bounds.h"
#include "isospline/field/patch_cache.h"
#include "isospline/mesh/triangle_mesh.h"

namespace isospline {

// One scene surface as a tracer sees it: the implicit surface f = iso, or a triangle mesh.
struct TraceSurface {
  double iso = 0;
  std::shared_ptr<const TriangleMesh> mesh;  // set: trace this mesh instead of the implicit surface
  bool isMesh() const { return mesh != nullptr; }
};

// A tracer's answer. `cell` is set for implicit surfaces, `triangle`, `u`, `v` (Embree's
// barycentrics) for meshes. With TraceScratch::hitGradients the Embree tracer also gives an
// implicit hit the analytic gradient of its cell's patch at the root (index space, `gradient`):
// the callback that accepted the root has the patch and the double ray at hand, where the
// renderer would look the patch up again and map the world point back into the cell.
struct TraceHit {
  static constexpr uint32_t kNoTriangle = ~0u;
  double t = std::numeric_limits<double>::infinity();
  int surface = -1;  // index into the surfaces the tracer was built over; -1: no hit
  std::array<int64_t, 3> cell{-1, -1, -1};
  uint32_t triangle = kNoTriangle;
  float u = 0, v = 0;
  bool hasGradient = false;
  Vec3 gradient;  // set with hasGradient
  bool valid() const { return surface >= 0; }
};

// Per-thread counters the traversals bump; summed once per render (no atomics in the hot loop).
struct TraceCounters {
  uint64_t callbacks = 0;       // cell visits: one per active ray lane (dda: cells root-found)
  uint64_t roots = 0;           // roots accepted (below the current tfar)
  uint64_t rootIterations = 0;  // the root finder's steps (march: field samples)
  uint64_t floatRejects = 0;    // cell visits the root finder's float pass settled (no double pass)
  uint64_t floatRoots = 0;      // roots the float pass isolated and point values certified (no double pass)
  uint64_t shellRejects = 0;    // cell visits whose segment missed the cell's shell (no root finding)
};

// What one thread carries through its traversals: its counters and its recent cell patches.
struct TraceScratch {
  TraceCounters counters;
  PatchCache patches;
  bool hitGradients = false;  // implicit hits carry their analytic gradient (TraceHit::gradient)
};

// What the build made of one surface, for the renderer's warnings and the stats.
struct SurfaceBuild {
  uint64_t candidateCells = 0;  // implicit: cells whose Bezier range holds iso
  uint64_t primitives = 0;      // implicit: cells traced (after the clip); mesh: triangles
  CellSelectionStats selection;  // implicit: what CellBounds::activeCells did
};

// Coherent rays traced together: a 4x4 block of primary rays (one 16-wide Embree packet where its
// AVX-512 traversal is native, else two 8-wide ones: EmbreeTracer::packetLanes). Lanes with
// `active` false are not traced, and their hits are left as they were.
inline constexpr int kPacketWidth = 16;
struct RayPacket {
  std::array<Ray, kPacketWidth> rays;
  std::array<double, kPacketWidth> tnear{}, tfar{};
  std::array<bool, kPacketWidth> active{};
};
using PacketHits = std::array<TraceHit, kPacketWidth>;

class Tracer {
 public:
  virtual ~Tracer() = default;

  // The closest hit with t in [tnear, tfar] (world distances along the unit direction).
  virtual TraceHit intersect(const Ray& ray, double tnear, double tfar, TraceScratch& scratch) const = 0;
  // Whether any surface lies on the segment t in [0, tfar] (shadow and occlusion rays).
  virtual bool occluded(const Ray& ray, double tfar, TraceScratch& scratch) const = 0;
  // intersect() for each active lane: hits[i] is what intersect(rays[i], tnear[i], tfar[i]) gives,
  // bit for bit (tested); inactive lanes' hits are untouched. The default traces lane by lane;
  // the Embree tracer traces one packet.
  virtual void intersectPacket(const RayPacket& packet, PacketHits& hits, TraceScratch& scratch) const;

  // Per surface, in the order the tracer was built over.
  virtual const std::vector<SurfaceBuild>& surfaceBuilds() const = 0;
  // Bytes the acceleration structure holds (0 for the grid paths).
  virtual uint64_t accelerationBytes() const = 0;
};

// The closest hit of several tracers over disjoint subsets of the surfaces (each reports surface
// indices of the full list): used where meshes go through Embree and the implicit surfaces
// through a grid traversal. On equal t the later tracer's hit wins.
class ClosestHitTracer final : public Tracer {
 public:
  explicit ClosestHitTracer(std::vector<std::unique_ptr<Tracer>> parts);
  TraceHit intersect(const Ray& ray, double tnear, double tfar, TraceScratch& scratch) const override;
  bool occluded(const Ray& ray, double tfar, TraceScratch& scratch) const override;
  const std::vector<SurfaceBuild>& surfaceBuilds() const override { return builds_; }
  uint64_t accelerationBytes() const override;

 private:
  std::vector<std::unique_ptr<Tracer>> parts_;
  std::vector<SurfaceBuild> builds_;  // summed over the parts
};

}  // namespace isospline
