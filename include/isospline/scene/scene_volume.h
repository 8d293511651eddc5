// The volume a scene names, read or generated. Apart from scene_io.h so that the scene parser
// (and its fuzzer, which compiles the parser alone) needs no volume readers or generators.
#pragma once

#include <memory>
#include <optional>
#include <string>

#include "isospline/scene/scene_desc.h"
#include "isospline/field/spline_field.h"
#include "isospline/volume/volume.h"
#include "isospline/volume/volume_region.h"

namespace isospline {

// Loads scene.volume's file (with its load options) or runs its generator. A relative path that
// does not exist from the working folder names a file next to scene.file (parsed scenes hold
// absolute paths already; this serves scenes built in code).
std::shared_ptr<Volume> loadSceneVolume(const SceneDesc& scene);

// The file loadSceneVolume reads (the same resolution of a relative path); nullopt for a generator.
std::optional<std::string> sceneVolumePath(const SceneDesc& scene);

// A scene volume read one z slice at a time (SplineField's slice constructor) instead of whole:
// for a consumer that needs only the coefficients, so the samples are never whole in memory.
struct SlicedSceneVolume {
  std::shared_ptr<Volume> header;  // dims and geometry; no samples (hasSamples() false)
  std::unique_ptr<VolumeSliceReader> reader;
  std::string path;
  SliceSource slices() const;
  // After the pass over every slice: the whole-volume reader's error for NaN/Inf samples.
  void checkFinite() const;
};
// openVolumeSlices (volume_region.h) of scene.volume's file; std::nullopt also for a generator.
std::optional<SlicedSceneVolume> openSceneVolumeBySlices(const SceneDesc& scene);

}  // namespace isospline
