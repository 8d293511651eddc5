// Scenes shared by the renderer and film tests.
#pragma once

#include <memory>

#include "isospline/scene/scene_desc.h"
#include "isospline/volume/generators.h"
#include "isospline/volume/volume.h"

namespace isospline::test {

// A sphere of radius 0.6 sampled on size^3 points of [-1,1]^3 (iso 0), seen by an orthographic
// camera from -y that frames [-1,1]^2 in a pixels x pixels image, on one thread.
inline SceneDesc sphereScene(int size, int pixels) {
  SceneDesc scene;
  GeneratorOptions g;
  g.kind = "sphere";
  g.size = size;
  g.radius = 0.6;
  scene.volume.generator = g;
  scene.surfaces = {SurfaceDesc{}};
  scene.surfaces[0].iso = 0.0;
  scene.camera.type = CameraType::Orthographic;
  scene.camera.eye = {0, -4, 0};
  scene.camera.lookAt = {0, 0, 0};
  scene.camera.up = {0, 0, 1};
  scene.camera.height = 2.0;
  scene.image.width = scene.image.height = pixels;
  scene.threads = 1;
  return scene;
}

// A sphere of radius `radius` about `center`, sampled on a 36 x 28 x 22 anisotropic grid (spacing
// 0.04, 0.05, 0.07) whose index axes point along the columns of `direction`, centred on the sphere.
inline std::shared_ptr<Volume> sphereOnGrid(const Vec3& center, double radius, const Mat3& direction) {
  auto volume = std::make_shared<Volume>();
  volume->allocate({36, 28, 22});
  volume->spacing = {0.04, 0.05, 0.07};
  volume->direction = direction;
  volume->origin = center - direction * hadamard(volume->spacing, Vec3{35, 27, 21}) * 0.5;
  volume->source = "sphere on a grid";
  sampleInto(*volume, SphereField(radius, center));
  return volume;
}

// Its isosurface 0 seen by a perspective camera from 2.9 away, 25 degrees, on two threads.
inline SceneDesc sphereOnGridScene(const Vec3& center, int pixels) {
  SceneDesc scene;
  scene.surfaces = {SurfaceDesc{}};
  scene.surfaces[0].iso = 0.0;
  scene.camera.type = CameraType::Perspective;
  scene.camera.eye = center + Vec3{1.2, -2.5, 0.9};
  scene.camera.lookAt = center;
  scene.camera.fov = 25;
  scene.image.width = scene.image.height = pixels;
  scene.threads = 2;
  return scene;
}

}  // namespace isospline::test
