// The Embree wrappers (trace/embree_scene.h): the device's error callback turns Embree errors into
// isospline::Error at the next check, the memory monitor sees what a BVH build allocates and
// releases, and the FTZ/DAZ guard sets and restores the thread's MXCSR.
#include <catch2/catch.hpp>

#include <xmmintrin.h>

#include <vector>

#include "isospline/core/error.h"
#include "isospline/trace/embree_scene.h"

namespace isospline::test {

TEST_CASE("Embree errors surface as isospline::Error at the next check", "[embree]") {
  EmbreeDevice device;
  CHECK_NOTHROW(device.check("nothing yet"));
  // An invalid operation on a geometry of this device: reported through its error callback.
  RTCGeometry triangles = rtcNewGeometry(device.get(), RTC_GEOMETRY_TYPE_TRIANGLE);
  rtcSetGeometryUserPrimitiveCount(triangles, 4);  // only user geometries have a primitive count
  rtcReleaseGeometry(triangles);
  CHECK_THROWS_AS(device.check("committing nothing"), Error);
  CHECK_NOTHROW(device.check("after the report"));  // reported once
}

TEST_CASE("the memory monitor counts a scene's BVH and its release", "[embree]") {
  EmbreeDevice device;
  const int64_t before = device.allocatedBytes();
  std::vector<float> vertices;
  std::vector<unsigned> indices;
  for (int t = 0; t < 2000; ++t) {
    const float x = float(t);
    vertices.insert(vertices.end(), {x, 0, 0, x + 1, 0, 0, x, 1, 0});
    indices.insert(indices.end(), {unsigned(3 * t), unsigned(3 * t + 1), unsigned(3 * t + 2)});
  }
  vertices.push_back(0);  // Embree reads 16 bytes per float3 vertex
  {
    EmbreeScene scene(device, RTC_SCENE_FLAG_NONE);
    RTCGeometry geometry = rtcNewGeometry(device.get(), RTC_GEOMETRY_TYPE_TRIANGLE);
    rtcSetSharedGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, vertices.data(), 0,
                               3 * sizeof(float), 6000);
    rtcSetSharedGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, indices.data(), 0,
                               3 * sizeof(unsigned), 2000);
    rtcCommitGeometry(geometry);
    rtcAttachGeometry(scene.get(), geometry);
    rtcReleaseGeometry(geometry);
    rtcCommitScene(scene.get());
    device.check("building");
    CHECK(device.allocatedBytes() > before + 2000 * 16);  // at least a few bytes per triangle
    EmbreeScene moved = std::move(scene);
    CHECK_FALSE(scene);
    CHECK(moved);
  }
  CHECK(device.allocatedBytes() <= before + 4096);  // released with the scene
}

TEST_CASE("ScopedFlushDenormals sets FTZ and DAZ and restores the caller's mode", "[embree]") {
  const unsigned saved = _mm_getcsr();
  _mm_setcsr(saved & ~unsigned(_MM_FLUSH_ZERO_ON | 0x0040));  // both off
  const unsigned off = _mm_getcsr();
  {
    ScopedFlushDenormals guard;
    CHECK((_mm_getcsr() & _MM_FLUSH_ZERO_ON) != 0);
    CHECK((_mm_getcsr() & 0x0040) != 0);  // DAZ
  }
  CHECK(_mm_getcsr() == off);
  _mm_setcsr(saved);
}

}  // namespace isospline::test
