// One triangle mesh as an Embree 3 triangle geometry in world space. The mesh is shared, not
// copied; only its vertices are repacked, because Embree reads 16 bytes per float3 vertex.
#pragma once

#include <embree3/rtcore.h>

#include <memory>
#include <vector>

#include "isospline/mesh/triangle_mesh.h"

namespace isospline {

class MeshGeometry {
 public:
  MeshGeometry(RTCDevice device, std::shared_ptr<const TriangleMesh> mesh);
  ~MeshGeometry();
  MeshGeometry(const MeshGeometry&) = delete;
  MeshGeometry& operator=(const MeshGeometry&) = delete;

  // Attaches the (committed) geometry to `scene`; returns its geometry id there. The scene must
  // be released before this object (it reads the buffers below).
  unsigned attachTo(RTCScene scene);
  std::size_t triangleCount() const { return mesh_->triangles.size(); }

 private:
  std::shared_ptr<const TriangleMesh> mesh_;
  std::vector<float> vertexBuffer_;  // x y z per vertex, plus one float of padding at the end
  RTCGeometry geometry_ = nullptr;
};

}  // namespace isospline
