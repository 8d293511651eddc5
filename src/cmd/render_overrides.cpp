#include "render_overrides.h"

#include <fmt/format.h>

#include <filesystem>

#include "isospline/core/error.h"
#include "isospline/core/names.h"
#include "isospline/core/parse.h"
#include "isospline/scene/scene_checks.h"

namespace isospline::cmd {

namespace fs = std::filesystem;

namespace {

void requireAutoCamera(const SceneDesc& scene, const std::string& option) {
  if (scene.camera.type != CameraType::Auto)
    throw Error(option, fmt::format("applies to an auto camera, and this scene's camera is {}",
                                    nameOf(kCameraTypeNames, scene.camera.type)));
}

// "640x480" -> width and height, each with image/width's rule.
void applySize(SceneDesc& scene, const std::string& text) {
  const std::string rule = fmt::format("must be WIDTHxHEIGHT, e.g. 640x480 (got '{}')", text);
  auto parts = split(text, 'x');
  if (parts.size() != 2) throw Error("--size", rule);
  auto w = parseInteger(parts[0]), h = parseInteger(parts[1]);
  if (!w || !h) throw Error("--size", rule);
  scene.image.width = checkImageSide(*w, "--size");
  scene.image.height = checkImageSide(*h, "--size");
}

}  // namespace

std::vector<double> IsoSweep::values() const {
  std::vector<double> v;
  if (count == 1) return {from};
  for (int i = 0; i < count; ++i) v.push_back(i == count - 1 ? to : from + (to - from) * i / (count - 1));
  return v;
}

std::vector<double> parseNumberList(const std::string& text, const std::string& option) {
  auto values = parseNumbers(text);
  if (!values) throw Error(option, fmt::format("must be comma-separated numbers like 500,1150 (got '{}')", text));
  return *values;
}

IsoSweep parseIsoSweep(const std::string& text, const std::string& option) {
  auto parts = split(text, ':');
  const std::string rule = fmt::format("must be FROM:TO:COUNT, e.g. 0.3:0.7:5 (got '{}')", text);
  if (parts.size() != 3) throw Error(option, rule);
  auto from = parseNumber(parts[0]), to = parseNumber(parts[1]);
  auto count = parseInteger(parts[2]);
  if (!from || !to || !count) throw Error(option, rule);
  return {*from, *to, static_cast<int>(checkInteger(*count, 1, kMaxSweepCount, option + " COUNT"))};
}

std::string numberedPath(const std::string& path, int index, int count) {
  int digits = 3;
  for (int n = count - 1; n >= 1000; n /= 10) ++digits;
  fs::path p(path);
  fs::path name = fmt::format("{}_{:0{}}{}", p.stem().string(), index, digits, p.extension().string());
  return (p.parent_path() / name).string();
}


void applyOverrides(SceneDesc& scene, const RenderOverrides& o) {
  if (o.output) {
    if (o.output->empty()) throw Error("-o", "must not be empty");
    scene.output.path = *o.output;
  }
  if (o.isoList) replaceIsovalues(scene, parseNumberList(*o.isoList, "--iso"), "--iso");
  if (o.volume) replaceVolumeFile(scene, *o.volume, "--volume");
  if (o.volumeRaw || o.allowNonfinite) {
    if (!scene.volume.path)
      throw Error(o.volumeRaw ? "--raw" : "--allow-nonfinite", "applies to a volume file, and this scene generates its volume");
    if (o.volumeRaw) scene.volume.load.raw = *o.volumeRaw;
    if (o.allowNonfinite) scene.volume.load.allowNonfinite = true;
  }
  if (o.reconstruction) scene.volume.reconstruction = parseChoice(kReconstructionNames, *o.reconstruction, "--reconstruction");
  if (o.boundary) scene.volume.boundary = parseChoice(kBoundaryNames, *o.boundary, "--boundary");
  if (o.normals) scene.normals = parseChoice(kNormalModeNames, *o.normals, "--normals");
  if (o.accel) scene.accel = parseChoice(kAccelNames, *o.accel, "--accel");
  if (o.bvhQuality) scene.bvhQuality = parseChoice(kBvhQualityNames, *o.bvhQuality, "--bvh-quality");
  if (o.geometry) {
    SurfaceGeometry g = parseChoice(kGeometryNames, *o.geometry, "--geometry");
    for (SurfaceDesc& s : scene.surfaces) s.geometry = g;
  }
  if (o.size) applySize(scene, *o.size);
  if (o.spp) scene.image.samplesPerPixel = checkSamplesPerPixel(*o.spp, "--spp");
  if (o.threads) scene.threads = checkThreads(*o.threads, "--threads");
  if (o.cameraAzimuth) {
    requireAutoCamera(scene, "--camera-azimuth");
    scene.camera.azimuth = checkFinite(*o.cameraAzimuth, "--camera-azimuth");
  }
  if (o.cameraElevation) {
    requireAutoCamera(scene, "--camera-elevation");
    scene.camera.elevation = checkElevation(*o.cameraElevation, "--camera-elevation");
  }
  if (o.cameraZoom) {
    requireAutoCamera(scene, "--camera-zoom");
    scene.camera.zoom = checkPositive(*o.cameraZoom, "--camera-zoom");
  }
}

}  // namespace isospline::cmd
