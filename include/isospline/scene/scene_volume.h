// The volume a scene names, read or generated. Apart from scene_io.h so that the scene parser
// (and its fuzzer, which compiles the parser alone) needs no volume readers or generators.
#pragma once

#include <memory>
#include <optional>
#include <string>

#include "isospline/scene/scene_desc.h"
#include "isospline/volume/volume.h"

namespace isospline {

// Loads scene.volume's file (with its load options) or runs its generator. A relative path that
// does not exist from the working folder names a file next to scene.file (parsed scenes hold
// absolute paths already; this serves scenes built in code).
std::shared_ptr<Volume> loadSceneVolume(const SceneDesc& scene);

// The file loadSceneVolume reads (the same resolution of a relative path); nullopt for a generator.
std::optional<std::string> sceneVolumePath(const SceneDesc& scene);

}  // namespace isospline
