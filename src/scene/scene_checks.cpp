#include "isospline/scene/scene_checks.h"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <sstream>

#include "isospline/core/error.h"

namespace isospline {

namespace fs = std::filesystem;

std::string formatNumber(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

std::string integerRule(int64_t lo, int64_t hi) {
  std::string rule = lo == 1   ? "must be a positive integer"
                     : lo == 0 ? "must be a non-negative integer"
                               : fmt::format("must be an integer >= {}", lo);
  return fmt::format("{} (at most {})", rule, hi);
}

int64_t checkInteger(int64_t value, int64_t lo, int64_t hi, const std::string& what) {
  if (value < lo || value > hi) throw Error(what, fmt::format("{}, got {}", integerRule(lo, hi), value));
  return value;
}

int checkImageSide(int64_t value, const std::string& what) {
  return static_cast<int>(checkInteger(value, 1, kMaxImageSide, what));
}

int checkSamplesPerPixel(int64_t value, const std::string& what) {
  return static_cast<int>(checkInteger(value, 1, kMaxSamplesPerPixel, what));
}

int checkThreads(int64_t value, const std::string& what) {
  return static_cast<int>(checkInteger(value, 0, kMaxThreads, what));
}

double checkFinite(double value, const std::string& what) {
  if (!std::isfinite(value)) throw Error(what, "must be a finite number");
  return value;
}

double checkPositive(double value, const std::string& what) {
  if (!(value > 0 && std::isfinite(value)))
    throw Error(what, "must be a positive number, got " + formatNumber(value));
  return value;
}

double checkElevation(double value, const std::string& what) {
  if (!(value > -90 && value < 90))
    throw Error(what, "must be a number of degrees strictly between -90 and 90, got " + formatNumber(value));
  return value;
}

fs::path resolvePath(const fs::path& folder, const std::string& path) {
  fs::path p(path);
  if (p.is_relative()) p = folder / p;
  return p.lexically_normal();
}

void checkSceneFiles(const SceneDesc& scene) {
  std::string file = scene.file.empty() ? std::string("scene") : scene.file;
  if (scene.volume.path) {
    std::error_code ec;
    if (!fs::exists(*scene.volume.path, ec))
      throw Error(file + ": /volume/path", "no such file: " + *scene.volume.path);
  }
  if (!scene.output.aovs.empty()) {
    std::string ext = fs::path(scene.output.path).extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
    if (ext != ".exr")
      throw Error(file + ": /output/aovs", fmt::format("AOVs need an .exr output, not '{}'", scene.output.path));
  }
}

void replaceVolumeFile(SceneDesc& scene, const std::string& path, const std::string& option) {
  if (path.empty()) throw Error(option, "must not be empty");
  std::error_code ec;
  if (!fs::exists(path, ec)) throw Error(path, fmt::format("no such file (given by {})", option));
  scene.volume.path = resolvePath(fs::current_path(), path).string();
  scene.volume.generator.reset();
  scene.volume.load.raw.reset();
}

}  // namespace isospline
