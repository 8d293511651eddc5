// Scenes shared by the renderer and film tests.
#pragma once

#include "isospline/scene/scene_desc.h"
#include "isospline/volume/generators.h"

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

}  // namespace isospline::test
