// The rules of the scene keys, shared by the scene parser (scene_io.cpp) and the command-line
// options that stand for those keys (src/cmd/render_overrides.cpp), so that both refuse the same
// values with the same words. Each check returns the value or throws Error(what, rule), where
// `what` names the key (`scene.json: /image/width`) or the option (`--size`).
//
// Enumerated keys go through parseChoice (core/names.h) with the tables of scene_desc.h and
// field_options.h.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>

#include "isospline/scene/scene_desc.h"

namespace isospline {

// Limits that keep a typo from asking for terabytes; far beyond any sensible render.
constexpr int64_t kMaxImageSide = 32768;
constexpr int64_t kMaxSamplesPerPixel = 4096;
constexpr int64_t kMaxThreads = 4096;
constexpr int64_t kMaxAoSamples = 4096;
constexpr int64_t kMaxGeneratorSize = 2048;

// A number as the messages print it ("0.25", "1e+06"; ostream's default format).
std::string formatNumber(double v);

// "must be a positive integer (at most 32768)", "must be a non-negative integer (at most ...)",
// "must be an integer >= 2 (at most ...)".
std::string integerRule(int64_t lo, int64_t hi);
// lo <= value <= hi, or Error(what, integerRule + ", got VALUE").
int64_t checkInteger(int64_t value, int64_t lo, int64_t hi, const std::string& what);

// Per key: image/width and image/height, image/samples_per_pixel, the worker threads (0: all
// cores).
int checkImageSide(int64_t value, const std::string& what);
int checkSamplesPerPixel(int64_t value, const std::string& what);
int checkThreads(int64_t value, const std::string& what);

// "must be a finite number".
double checkFinite(double value, const std::string& what);
// "must be a positive number, got V" (finite and > 0): camera/zoom, sizes and radii.
double checkPositive(double value, const std::string& what);
// "must be a number of degrees strictly between -90 and 90, got V": camera/elevation.
double checkElevation(double value, const std::string& what);

// A path as the scene means it: relative to `folder`, lexically normal.
std::filesystem::path resolvePath(const std::filesystem::path& folder, const std::string& path);

// A volume file in place of the scene's file or generator, as `--volume` gives it: relative to the
// working folder, which must hold it; the scene's raw layout is dropped (it described the scene's
// file). `option` names the source in errors ("--volume").
void replaceVolumeFile(SceneDesc& scene, const std::string& path, const std::string& option);

// Fails unless the volume file (or DICOM folder) exists, naming `<file>: /volume/path`, and
// unless AOVs are only requested for an EXR output. Call after the overrides.
void checkSceneFiles(const SceneDesc& scene);

}  // namespace isospline
