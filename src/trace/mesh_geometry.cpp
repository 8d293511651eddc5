#include "isospline/trace/mesh_geometry.h"

#include <array>
#include <cstdint>

#include "isospline/core/check.h"

namespace isospline {

MeshGeometry::MeshGeometry(RTCDevice device, std::shared_ptr<const TriangleMesh> mesh) : mesh_(std::move(mesh)) {
  CHECK(mesh_ != nullptr);
  const TriangleMesh& m = *mesh_;
  vertexBuffer_.resize(3 * m.vertices.size() + 1);  // +1: Embree reads 16 bytes per vertex
  for (std::size_t v = 0; v < m.vertices.size(); ++v)
    for (int k = 0; k < 3; ++k) vertexBuffer_[3 * v + k] = float(m.vertices[v][k]);
  geometry_ = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
  rtcSetSharedGeometryBuffer(geometry_, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, vertexBuffer_.data(), 0,
                             3 * sizeof(float), m.vertices.size());
  // Embree only reads a shared index buffer; the mesh may be the caller's const one.
  rtcSetSharedGeometryBuffer(geometry_, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                             const_cast<std::array<uint32_t, 3>*>(m.triangles.data()), 0, 3 * sizeof(uint32_t),
                             m.triangles.size());
  rtcCommitGeometry(geometry_);
}

MeshGeometry::~MeshGeometry() {
  if (geometry_) rtcReleaseGeometry(geometry_);
}

unsigned MeshGeometry::attachTo(RTCScene scene) { return rtcAttachGeometry(scene, geometry_); }

}  // namespace isospline
