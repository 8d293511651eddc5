// The Embree path behind the Tracer interface: each implicit surface is an IsoGeometry (user
// primitives over its active cells) in an index-space child scene that one instance carrying
// worldFromIndex places in the world, so the callbacks see index-space rays whose t is still the
// world distance; meshes are world-space triangle geometries beside the instance. On a grid
// without rotation and with no meshes, the cells sit in the top scene itself, boxed in world space
// (no instance to enter); the callbacks take their index-space rays from the trace context.
#pragma once

#include <memory>
#include <vector>

#include "isospline/core/math.h"
#include "isospline/field/cell_bounds.h"
#include "isospline/field/spline_field.h"
#include "isospline/trace/bvh_quality.h"
#include "isospline/trace/embree_scene.h"
#include "isospline/trace/iso_geometry.h"
#include "isospline/trace/mesh_geometry.h"
#include "isospline/trace/tracer.h"

namespace isospline {

// What "auto" means for a build of `candidateCells` candidate cells whose frames trace about
// `primaryRays` primary rays: low (cell groups, the fastest build) from one candidate per ray
// up, where the build outweighs the traversal; medium (one cell per primitive, the faster
// traversal) below, where cells are large on screen and the render dominates. Other values are
// returned unchanged.
BvhQuality resolveBvhQuality(BvhQuality quality, uint64_t candidateCells, uint64_t primaryRays);

// The rounds of isoCellBox that clip the boxes of `candidateCells` cells whose frames trace about
// `primaryRays` primary rays: each further round tightens the boxes about the sheet of surface,
// saving callbacks in proportion to the rays at a cost in proportion to the cells. 3 from 16 rays
// per candidate up, 2 from 8, else 1 (and 1 when the rays are unknown, 0): docs/renderer.md,
// "Clipped cell boxes".
int cellBoxClipRounds(uint64_t candidateCells, uint64_t primaryRays);

class EmbreeTracer final : public Tracer {
 public:
  enum class Implicit {
    Traced,  // the implicit surfaces become user geometry (accel embree)
    Skipped  // only the meshes: another tracer walks the implicit surfaces (accel dda | march)
  };

  // Builds the BVHs; run it inside the task arena the build may use. `device`, `field` and
  // `bounds` must outlive the tracer. Throws Error("embree", ...) when Embree reports an error.
  // `quality` is the cell BVH's (the top scene holds a handful of instances and meshes and is
  // always built at medium); Auto resolves by resolveBvhQuality with `primaryRays`, the rays of
  // one frame (pixels x samples per pixel).
  EmbreeTracer(const EmbreeDevice& device, const SplineField& field, const CellBounds& bounds,
               const std::vector<TraceSurface>& surfaces, Implicit implicit = Implicit::Traced,
               BvhQuality quality = BvhQuality::Medium, uint64_t primaryRays = 0);
  ~EmbreeTracer() override;

  TraceHit intersect(const Ray& ray, double tnear, double tfar, TraceScratch& scratch) const override;
  bool occluded(const Ray& ray, double tfar, TraceScratch& scratch) const override;
  // One rtcIntersect16, or two rtcIntersect8 (packetLanes): the same hits as intersect() lane by
  // lane (the callbacks read each lane's double index-space ray through its id), with Embree's
  // packet traversal.
  void intersectPacket(const RayPacket& packet, PacketHits& hits, TraceScratch& scratch) const override;
  // The lanes of one Embree packet call: 16 where the device traverses 16-wide packets natively
  // (AVX-512), else 8. A non-native rtcIntersect16 would go through Embree's stream path instead.
  int packetLanes() const { return packetLanes_; }
  const std::vector<SurfaceBuild>& surfaceBuilds() const override { return builds_; }
  // The cell BVH's quality as built (Auto resolved).
  BvhQuality bvhQuality() const { return quality_; }
  // Whether the cell primitives are boxed by their clipped boxes (isoCellBox, cellBoxClipRounds
  // rounds), or are the whole candidate cells (Auto resolved to low: IsoGeometry's clipRounds 0).
  bool clippedBoxes() const { return clipRounds_ > 0; }
  uint64_t accelerationBytes() const override { return bvhBytes_; }

 private:
  // The index-space ray in double for the callbacks (TraceContext::hasIndexRay).
  void initContext(TraceContext& context, const Ray& ray, TraceScratch& scratch) const;
  // The TraceHit of Embree's answer for one ray (no hit: geomId invalid), written into `hit`
  // field by field. `gradient` (with TraceScratch::hitGradients): where the callbacks wrote the
  // ray's gradient, read for an implicit hit. In place, not returned: the copy of a returned
  // TraceHit loads 16 bytes at a time over the 4- and 8-byte stores that just wrote it, and such a
  // load waits for them to retire (store-to-load forwarding fails): a third of the packet
  // function's samples, in the mesh render and the implicit one alike.
  void writeHit(TraceHit& hit, unsigned geomId, unsigned instId, unsigned primId, float u, float v, float tfar,
                const Vec3* gradient = nullptr) const;
  // The index-space rays in double of lanes [first, first + K) of `packet`, by component
  // (TraceContext::laneRays), for the cells' callbacks: the active lanes at least.
  template <int K>
  void indexRays(const RayPacket& packet, int first, double (*laneRays)[K]) const;
  // Lanes [first, first + K) of `packet` as one K-wide Embree packet (RTCRayHitK, rtcIntersectK).
  template <int K, typename RayHitK>
  void intersectLanes(const RayPacket& packet, int first, PacketHits& hits, TraceScratch& scratch) const;

  Affine indexFromWorld_;
  std::vector<SurfaceBuild> builds_;
  uint64_t bvhBytes_ = 0;
  BvhQuality quality_ = BvhQuality::Medium;
  int clipRounds_ = 1;  // isoCellBox rounds of the cell boxes; 0: unclipped
  int packetLanes_ = 8;
  // Geometries before scenes: members are destroyed in reverse, and a scene reads its
  // geometries' buffers until it is released.
  std::vector<std::unique_ptr<IsoGeometry>> isoGeometries_;
  std::vector<std::unique_ptr<MeshGeometry>> meshGeometries_;
  // The surface of each geometry id: of the cells' scene (the child, or the top one where
  // flatCells_), and of the top scene (meshes, and -1 for the instance).
  std::vector<int> surfaceOfCellGeom_, surfaceOfTopGeom_;
  bool flatCells_ = false;  // the cells in the top scene, boxed in world space (no instance)
  // Implicit surfaces traced as cells: their callbacks need the lanes' double rays, and packets go
  // without Embree's coherent flag (which hands a user geometry every lane that reached the leaf).
  bool hasCells() const { return !isoGeometries_.empty(); }
  // The scene the cells are built in: the child, or the top one where flatCells_.
  RTCScene cellScene() const { return flatCells_ ? top_.get() : child_.get(); }
  std::vector<const IsoGeometry*> isoOfSurface_;  // per surface; null for meshes and skipped ones
  EmbreeScene child_, top_;  // index-space implicit surfaces; world with the instance and meshes (or the cells)
};

}  // namespace isospline
