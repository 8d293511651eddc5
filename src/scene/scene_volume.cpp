// loadSceneVolume (scene_io.h): reading or generating the volume a scene names. In its own file so
// that the scene parser (and its fuzzer, which compiles scene_io.cpp alone) needs no volume
// readers or generators.
#include <filesystem>
#include <memory>

#include "isospline/core/error.h"
#include "isospline/volume/generators.h"
#include "isospline/scene/scene_io.h"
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
