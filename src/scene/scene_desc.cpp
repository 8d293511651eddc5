// The built-in default scene and the surface palette (scene_desc.h).
#include "isospline/scene/scene_desc.h"

#include "isospline/core/error.h"

#include <iterator>

namespace isospline {

Vec3 surfacePalette(std::size_t index) {
  // A light grey first (one surface looks neutral), then well separated hues for the layers.
  static const Vec3 kPalette[] = {{0.8, 0.8, 0.8},   {0.9, 0.55, 0.4}, {0.45, 0.65, 0.9}, {0.55, 0.8, 0.45},
                                  {0.9, 0.8, 0.35},  {0.75, 0.5, 0.85}, {0.4, 0.8, 0.8},  {0.9, 0.45, 0.6}};
  return kPalette[index % std::size(kPalette)];
}

SceneDesc defaultScene() {
  SceneDesc s;
  s.file = "";
  GeneratorOptions g;
  g.kind = "marschner-lobb";
  g.size = 64;
  s.volume.generator = g;
  s.volume.reconstruction = Reconstruction::BSplineInterp;
  s.volume.boundary = Boundary::Mirror;
  s.surfaces = {SurfaceDesc{}};
  s.surfaces[0].iso = 0.5;
  s.surfaces[0].color = surfacePalette(0);
  s.normals = NormalMode::Analytic;
  s.camera = CameraDesc{};
  s.camera.type = CameraType::Auto;
  s.camera.azimuth = 30;
  s.camera.elevation = 35;  // from above at an angle: the waves of the Marschner-Lobb surface show
  s.camera.zoom = 1.3;  // the bounding sphere of a cube is loose: fill more of the frame
  return s;
}

void replaceIsovalues(SceneDesc& scene, const std::vector<double>& isovalues, const std::string& what) {
  if (isovalues.empty()) throw Error(what, "must list at least one isovalue");
  std::vector<SurfaceDesc> surfaces;
  for (std::size_t i = 0; i < isovalues.size(); ++i) {
    SurfaceDesc s;
    if (i < scene.surfaces.size()) s = scene.surfaces[i];
    else s.color = surfacePalette(i);
    s.iso = isovalues[i];
    surfaces.push_back(s);
  }
  scene.surfaces = std::move(surfaces);
}

}  // namespace isospline
