#include "isospline/scene/scene_volume.h"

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

std::shared_ptr<Volume> loadSceneVolume(const SceneDesc& scene) {
  const VolumeDesc& desc = scene.volume;
  if (const auto path = sceneVolumePath(scene)) return std::make_shared<Volume>(loadVolume(*path, desc.load));
  if (desc.generator) return std::make_shared<Volume>(generateVolume(*desc.generator));
  throw Error(scene.file.empty() ? "scene" : scene.file, "volume needs a path or a generator");
}

}  // namespace isospline
