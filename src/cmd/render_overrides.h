// The overrides of `isospline render`: option values as typed, each replacing what its scene key
// says with that key's rule (scene_checks.h), errors naming the option (`--spp: ...`), so the
// command and the scene format cannot drift apart. Also the text formats of the compound options
// (`--size WxH`, `--iso V1,V2`, `--iso-sweep FROM:TO:COUNT`) and the sweep's numbered outputs.
//
// CLI11 types the scalar options (--spp, --threads, --camera-*: a value that is not a number is a
// usage error, exit 2). The compound ones arrive as text and are parsed here, after the scene is
// loaded, so that a malformed value is an isospline::Error (exit 1) like an out-of-range one.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "isospline/scene/scene_desc.h"

namespace isospline::cmd {

// The most frames --iso-sweep renders.
constexpr int64_t kMaxSweepCount = 100000;

// "1:2:5" -> 1, 1.25, ..., 2 (N >= 1 values, both ends included; N = 1 gives A).
struct IsoSweep {
  double from = 0, to = 0;
  int count = 1;
  std::vector<double> values() const;
};

struct RenderOverrides {
  std::optional<std::string> output;          // -o: output/path (relative to the working folder)
  std::optional<std::string> isoList;         // --iso V1,V2,...
  std::optional<std::string> volume;          // --volume FILE: volume/path, replacing a generator
  std::optional<RawOptions> volumeRaw;        // --raw ... (volume/raw)
  bool allowNonfinite = false;                // --allow-nonfinite (volume/allow_nonfinite: true)
  std::optional<std::string> reconstruction;  // --reconstruction
  std::optional<std::string> boundary;        // --boundary
  std::optional<std::string> normals;         // --normals
  std::optional<std::string> accel;           // --accel
  std::optional<std::string> bvhQuality;      // --bvh-quality
  std::optional<std::string> geometry;        // --geometry: every surface's geometry
  std::optional<std::string> size;            // --size WxH
  std::optional<int64_t> spp;                 // --spp
  std::optional<int64_t> threads;             // --threads (0: all cores)
  std::optional<double> cameraAzimuth;        // --camera-azimuth (auto camera)
  std::optional<double> cameraElevation;      // --camera-elevation (auto camera)
  std::optional<double> cameraZoom;           // --camera-zoom (auto camera)
};

void applyOverrides(SceneDesc& scene, const RenderOverrides& overrides);

// Comma-separated finite numbers, at least one ("500,1150"); errors name `option`.
std::vector<double> parseNumberList(const std::string& text, const std::string& option);
IsoSweep parseIsoSweep(const std::string& text, const std::string& option = "--iso-sweep");

// out.png, frame 3 of 12 -> out_003.png (at least 3 digits, more when count needs them).
std::string numberedPath(const std::string& path, int index, int count);

}  // namespace isospline::cmd
