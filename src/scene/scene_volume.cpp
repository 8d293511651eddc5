#include "isospline/scene/scene_volume.h"

#include <filesystem>

#include "isospline/core/error.h"
#include "isospline/volume/generators.h"
#include "isospline/volume/volume_io.h"

namespace isospline {

std::shared_ptr<Volume> loadSceneVolume(const SceneDesc& scene) {
  namespace fs = std::filesystem;
  const VolumeDesc& desc = scene.volume;
  if (desc.path) {
    fs::path path(*desc.path);
    if (path.is_relative() && !scene.file.empty() && !fs::exists(path))
      path = fs::path(scene.file).parent_path() / path;
    return std::make_shared<Volume>(loadVolume(path.string(), desc.load));
  }
  if (desc.generator) return std::make_shared<Volume>(generateVolume(*desc.generator));
  throw Error(scene.file.empty() ? "scene" : scene.file, "volume needs a path or a generator");
}

}  // namespace isospline
