#include "isospline/scene/scene_volume.h"

#include "isospline/volume/volume_io.h"

#include <filesystem>

#include "isospline/core/error.h"
#include "isospline/volume/generators.h"
#include "isospline/volume/volume_io.h"

namespace isospline {

std::optional<std::string> sceneVolumePath(const SceneDesc& scene) {
  namespace fs = std::filesystem;
  if (!scene.volume.path) return std::nullopt;
  fs::path path(*scene.volume.path);
  if (path.is_relative() && !scene.file.empty() && !fs::exists(path)) path = fs::path(scene.file).parent_path() / path;
  return path.string();
}

SliceSource SlicedSceneVolume::slices() const {
  const VolumeSliceReader* r = reader.get();
  return [r](int64_t k, int64_t firstRow, int64_t rows, float* out) { r->readRows(k, firstRow, rows, out); };
}

void SlicedSceneVolume::checkFinite() const {
  if (const int64_t bad = reader->nonfiniteSamples(); bad > 0) throw nonfiniteSamplesError(path, bad);
}

std::optional<SlicedSceneVolume> openSceneVolumeBySlices(const SceneDesc& scene) {
  const std::optional<std::string> path = sceneVolumePath(scene);
  if (!path) return std::nullopt;
  std::optional<VolumeSlices> opened = openVolumeSlices(*path, scene.volume.load);
  if (!opened) return std::nullopt;
  SlicedSceneVolume sliced;
  sliced.path = *path;
  sliced.header = std::move(opened->header);
  sliced.reader = std::move(opened->reader);
  return sliced;
}

std::shared_ptr<Volume> loadSceneVolume(const SceneDesc& scene) {
  const VolumeDesc& desc = scene.volume;
  if (const auto path = sceneVolumePath(scene)) return std::make_shared<Volume>(loadVolume(*path, desc.load));
  if (desc.generator) return std::make_shared<Volume>(generateVolume(*desc.generator));
  throw Error(scene.file.empty() ? "scene" : scene.file, "volume needs a path or a generator");
}

}  // namespace isospline
