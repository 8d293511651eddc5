// One isosurface as an Embree 3 user geometry: its primitives are the active cells of one
// isovalue (CellBounds::activeCells, then isoCellBox drops the cells it proves empty), each boxed in
// index space by the part of the cell where the surface can lie; the intersect callback clips the
// ray to the whole cell and finds the first crossing with the certified per-cell root finder. The geometry lives
// in a child scene that an instance carrying worldFromIndex places in the world, so the callbacks
// see index-space rays whose t is still the world distance (Embree does not renormalise an
// instanced ray's direction).
#pragma once

#include <embree3/rtcore.h>

#include <array>
#include <cstdint>
#include <optional>
#include <utility>
#include <vector>

#include "isospline/core/cpu_features.h"
#include "isospline/field/cell_bounds.h"
#include "isospline/field/patch_cache.h"
#include "isospline/field/spline_field.h"
#include "isospline/trace/iso_cell_shell.h"
#include "isospline/trace/root_find.h"
#include "isospline/trace/tracer.h"

namespace isospline {

// Embree 3's way to pass per-call data to callbacks: a struct that starts with the context.
struct TraceContext {
  RTCIntersectContext embree;  // must stay first: the callbacks cast the context pointer back
  TraceCounters* counters = nullptr;  // set by initTraceContext, which every trace call runs
  PatchCache* patches = nullptr;  // the calling thread's, or none (then every visit converts)
  // For single-ray calls: the index-space ray in double (indexFromWorld of the world ray). Embree
  // hands the callback its own float transform of the ray, off by ~1e-7 relative, which at
  // grazing angles moves t by 1e-4 voxel; with this the callback sees exactly the ray the DDA
  // reference path sees, and both find bit-identical roots.
  bool hasIndexRay = false;
  Vec3 indexOrigin, indexDirection;
  // For packets: the same per lane, looked up by the ray's id (its lane in the packet the tracer
  // built), which Embree carries through the instance and through packet splits. Stored by
  // component, as Embree stores its packets (laneRays[c * laneCount + lane]: origin x, y, z, then
  // direction x, y, z), so that the callback of a 16-lane packet loads each as vectors.
  const double* laneRays = nullptr;
  unsigned laneCount = 0;
  // Set where the tracer leaves the lane rays to be made on first use: most packets of a frame
  // reach no cell (the background, the rays past the surface's bounds), and their rays' transform
  // was 1.4% of an implicit render. The callbacks call makeLaneRays before reading laneRays.
  void (*pendingLaneRays)(void* source) = nullptr;
  void* pendingLaneRaysSource = nullptr;
  // Set (TraceScratch::hitGradients): where a callback that accepts a root writes the analytic
  // gradient there (index space), by ray id (a single ray's is 0); the last accepted is the hit's.
  Vec3* hitGradients = nullptr;
  unsigned hitGradientCount = 0;
};

// Initialises the Embree part (rtcInitIntersectContext, required before every call).
inline void initTraceContext(TraceContext& context, TraceCounters& counters, PatchCache* patches = nullptr) {
  rtcInitIntersectContext(&context.embree);
  context.counters = &counters;
  context.patches = patches;
  context.hasIndexRay = false;
  context.laneCount = 0;
  context.pendingLaneRays = nullptr;
  context.hitGradients = nullptr;
  context.hitGradientCount = 0;
}

// The lane rays, made now if the tracer left them pending (TraceContext::pendingLaneRays).
inline void makeLaneRays(TraceContext& context) {
  if (context.pendingLaneRays) {
    context.pendingLaneRays(context.pendingLaneRaysSource);
    context.pendingLaneRays = nullptr;
  }
}

class IsoGeometry {
 public:
  // `field` and `bounds` must outlive this object; `candidateCells` are cell ids
  // (CellBounds::cellId) whose Bezier range holds `iso`. Each is clipped by isoCellBox (in
  // parallel): cells it proves empty are dropped, the others become primitives boxed by their
  // clipped box, so rays that miss the sheet of surface inside a cell never reach its callback.
  // The candidates come grouped by macrocell, as CellBounds::activeCellsByMacrocell gives them
  // (macrocellStarts: where each macrocell's cells begin, then the end).
  // `grouped`: one primitive per group of kept cells (see kGroupCells), else one per cell.
  // `clipRounds`: the rounds of isoCellBox (at most; docs/renderer.md, "Clipped cell boxes").
  // 0: no clip, every candidate is kept with its whole cell as its box (the first image of a large
  // surface: the clip of millions of candidates costs more than the extra callbacks of one frame;
  // docs/renderer.md, "BVH quality"). The hits are the same.
  IsoGeometry(RTCDevice device, const SplineField& field, const CellBounds& bounds, double iso,
              const std::vector<uint32_t>& candidateCells, const std::vector<uint32_t>& macrocellStarts,
              bool grouped = true, int clipRounds = 1);
  ~IsoGeometry();
  IsoGeometry(const IsoGeometry&) = delete;
  IsoGeometry& operator=(const IsoGeometry&) = delete;

  // Attaches the (committed) geometry to `scene`; returns its geometry id there.
  unsigned attachTo(RTCScene scene);
  // Boxes the primitives in world space, through `worldFromIndex` (its linear part diagonal: each
  // index axis on one world axis), for a scene that holds the cells without the instance; before
  // the scene is committed. The callbacks' rays stay the index-space ones of the trace context.
  void boxInWorld(const Affine& worldFromIndex) { worldFromIndex_ = worldFromIndex, boxesInWorld_ = true; }

  // The compile of the callbacks that a geometry built now registers (core/cpu_features.h): the
  // AVX-512 one where the root finder runs its AVX-512 paths (floatPassIsa(), so that
  // ISOSPLINE_ROOT_ISA chooses for both) and the CPU has every feature it was compiled with; else
  // the AVX2 one where the root finder runs AVX2 paths and the CPU has x86-64-v3; else the baseline.
  static KernelTarget callbackTarget();

  double iso() const { return iso_; }
  // The kept cells (candidates that survive the clip), the "active cells" of the stats.
  std::size_t primitiveCount() const { return cells_.size(); }
  // Embree's primitives: groups of kept cells (see kGroupCells).
  std::size_t groupCount() const { return grouped_ ? groupStart_.size() - 1 : cells_.size(); }
  // Cell (i, j, k) of the hit's primitive id, which is the cell's index among the kept cells (the
  // callbacks report the cell, not its group).
  std::array<int64_t, 3> cellOfPrimitive(unsigned primId) const { return bounds_.cellIndex(cells_[primId]); }

  // A group is the kept cells of one aligned block of kGroupCells cells (x, y, z) inside one
  // macrocell: one Embree primitive, boxed by the union of its cells' clipped boxes. Fewer
  // primitives build the BVH faster; the callback then tries the group's cells itself
  // (docs/renderer.md, "Cell groups"). The tracer groups for a low-quality BVH only (the time to
  // a new image), and keeps one cell per primitive for medium and high (throughput).
  static constexpr std::array<int, 3> kGroupCells{4, 2, 2};
  static constexpr int kGroupSize = kGroupCells[0] * kGroupCells[1] * kGroupCells[2];

 private:
  // What the callbacks run is compiled once per KernelTarget (core/cpu_features.h): the member
  // templates below, defined in src/trace/iso_geometry_kernels.h and instantiated by
  // iso_geometry.cpp (Baseline), iso_geometry_avx2.cpp (Avx2) and iso_geometry_avx512.cpp
  // (Avx512); the constructor registers the callbacks of the target this CPU runs.
  //
  // The first crossing of o + t d (index space) with this surface inside kept cell `cellIndex`
  // (an index into cells_), in [tnear, tfar]: what the callbacks run per ray lane and cell.
  // `patches` (optional) caches the cell's Bezier conversion across calls of one thread.
  // `entry` (optional) receives where the ray enters the cell (clipped to [tnear, tfar]).
  // The root finder's counters are added to `stats`, which the caller counts once for all its
  // cells (count() in iso_geometry.cpp), the callback and shell counters to `counters`.
  template <KernelTarget T>
  std::optional<double> intersectCell(unsigned cellIndex, const Vec3& o, const Vec3& d, double tnear, double tfar,
                                      TraceCounters& counters, RootStats& stats, PatchCache* patches = nullptr,
                                      double* entry = nullptr) const;

  // A kept cell as a callback meets it: what every lane visiting it shares, worked out once (the
  // id's division into (i, j, k), and the patch, fetched by the first lane that reaches inside:
  // the patch cache's entry, or without a cache a conversion into `converted`). A pending search
  // points at the patch until it is refined, so the visit outlives its lanes' refinement (and is
  // not copied).
  struct CellVisit {
    uint32_t id;
    std::array<int64_t, 3> index;
    Vec3 origin;
    const CellShell* shell;              // nullptr without shells
    const std::array<float, 64>* patch;  // nullptr until fetched
    std::array<float, 64> converted;
  };
  template <KernelTarget T>
  void beginVisit(unsigned cellIndex, CellVisit& cell) const;
  // The visited cell's patch, fetched on the first call (from `patches`, else converted into
  // cell.converted) and kept in cell.patch.
  template <KernelTarget T>
  const std::array<float, 64>& patchOf(CellVisit& cell, PatchCache* patches) const;
  // The analytic gradient at an accepted root of lane `i` into TraceContext::hitGradients (if
  // set): of `patch`, the cell's, at o + root d in the cell's local coordinates.
  template <KernelTarget T>
  static void recordGradient(const TraceContext& context, RTCRayN* ray, unsigned n, unsigned i,
                             const std::array<float, 64>& patch, const Vec3& cellOrigin, const Vec3& o, const Vec3& d,
                             double root);
  // recordGradient for `count` roots a packet callback accepted in one cell (lane lanes[k], root
  // roots[k]), their gradients computed side by side where there are enough (bezierPatchGradients:
  // the same bits).
  template <KernelTarget T>
  static void recordGradients(const TraceContext& context, RTCRayN* ray, unsigned n,
                              const std::array<float, 64>& patch, const Vec3& cellOrigin, const unsigned* lanes,
                              const double* roots, unsigned count);

  // intersectCell up to its root's refinement, which it may leave pending (root_find.h): the
  // packet callback refines the lanes' pending roots side by side.
  // The search is written into `out` in place (the packet callback keeps one per lane).
  // Its root-finder counters are added to `stats` (one tally for the caller's whole visit: RootStats
  // is 88 bytes to zero), the callback and shell counters to `counters`.
  template <KernelTarget T>
  void searchCell(CellVisit& cell, const Vec3& o, const Vec3& d, double tnear, double tfar, TraceCounters& counters,
                  PatchCache* patches, double* entry, RootStats& stats, RootSearch& out) const;
  // searchCell after its clip and shell test: the root search on the cell's segment [t0, t1],
  // its root-finder counters added to `stats`.
  template <KernelTarget T>
  void searchSegment(CellVisit& cell, const Vec3& o, const Vec3& d, double t0, double t1, PatchCache* patches,
                     RootStats& stats, RootSearch& out) const;

  static void boundsCallback(const RTCBoundsFunctionArguments* args);
  template <KernelTarget T>
  static void intersectCallback(const RTCIntersectFunctionNArguments* args);
  template <KernelTarget T>
  static void occludedCallback(const RTCOccludedFunctionNArguments* args);

  const SplineField& field_;
  const CellBounds& bounds_;
  Affine worldFromIndex_;  // boxInWorld's, where boxesInWorld_
  bool boxesInWorld_ = false;
  // A cell's clipped box in 1/255 steps of the cell, rounded outwards, and its place in its group
  // (7 bytes per kept cell).
  struct QuantizedBox {
    std::array<uint8_t, 3> lo, hi;
    uint8_t offset;  // the cell's place in its group's block: a + 4 (b + 2 c) for the 4x2x2 block
  };
  double iso_;
  std::vector<uint32_t> cells_;
  std::vector<QuantizedBox> boxes_;
  // Each kept cell's id and shell (iso_cell_shell.h) in one 32-byte record, so a visit reads one
  // cache line for both, when withShells(clipRounds); else empty. The id repeats cells_' (which the
  // bounds callback, groups and hits read): the shells in an array of their own beside cells_
  // rendered 0.4-1.1% slower (ml64, head-bone at 1024^2, two runs of 9 alternations).
  struct alignas(32) ShelledCell {
    uint32_t id;
    CellShell shell;
  };
  static_assert(sizeof(ShelledCell) == 32);
  std::vector<ShelledCell> shells_;
  // Grouped: group r holds the kept cells groupStart_[r] .. groupStart_[r + 1] - 1 (ascending
  // ids). One cell per primitive: empty, primitive r is kept cell r.
  bool grouped_;
  std::vector<uint32_t> groupStart_;
  std::pair<uint32_t, uint32_t> cellsOfPrimitive(unsigned primitive) const {
    return grouped_ ? std::pair{groupStart_[primitive], groupStart_[primitive + 1]} : std::pair{primitive, primitive + 1};
  }
  // What mayHitBox needs of one ray and one group, computed once per lane: each cell corner of
  // the group's block relative to the ray's origin, per axis and offset in the block, and 1 / d.
  struct GroupRay {
    double corner[3][kGroupCells[0]] = {};  // [axis][offset]: block + offset - o (x has the most offsets)
    double inverse[3] = {};
    bool parallel[3] = {};  // d[axis] == 0
  };
  static_assert(kGroupCells[0] >= kGroupCells[1] && kGroupCells[0] >= kGroupCells[2]);
  template <KernelTarget T>
  static GroupRay groupRay(const std::array<int64_t, 3>& block, const Vec3& o, const Vec3& d);
  // Whether the ray may cross kept cell `cellIndex`'s clipped box within [tnear, tfar]
  // (conservative: the box widened by kRunBoxMargin).
  template <KernelTarget T>
  bool mayHitBox(unsigned cellIndex, const GroupRay& ray, double tnear, double tfar) const;
  // The corner cell of group `group`'s block.
  std::array<int64_t, 3> blockOf(unsigned group) const;
  RTCGeometry geometry_ = nullptr;
};

}  // namespace isospline
