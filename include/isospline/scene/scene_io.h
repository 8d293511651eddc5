// Scene files: JSON with comments -> SceneDesc, the effective scene back to JSON, and
// the command-line overrides of `isospline render`, which go through the same checks as the scene
// keys they stand for. The format is documented key by key in docs/scenes.md.
//
// Errors are isospline::Error with `what` = "<file>: <JSON pointer>" (`scene.json: /image/width`)
// or "<file>:<line>:<column>" for syntax errors; an override's errors name the option (`--spp`).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <memory>

#include <nlohmann/json.hpp>

#include "isospline/scene/scene_desc.h"
#include "isospline/volume/volume.h"

namespace isospline {

// Reads and parses a scene file. The file name as given is kept in SceneDesc::file for messages.
SceneDesc loadScene(const std::string& path);

// Parses scene text; `file` names it in errors and relative volume paths resolve against its
// folder (to absolute, lexically normal paths, so the effective scene means the same from any
// directory). Checks types and ranges, not whether files exist (see checkSceneFiles).
SceneDesc parseScene(const std::string& text, const std::string& file);

// Every key with its effective value (defaults filled in): parseScene(sceneToJson(s).dump(), f)
// gives back s. Keys that do not apply (a perspective camera's azimuth) are left out.
nlohmann::json sceneToJson(const SceneDesc& scene);

// JSON text for people: indented, with any array or object that fits in a short line kept on one
// line (`"eye": [0, -4, 1]`). What --print-scene prints.
std::string formatJson(const nlohmann::json& j);

// Fails unless the volume file (or DICOM folder) exists, naming `<file>: /volume/path`, and
// unless AOVs are only requested for an EXR output. Call after the overrides.
void checkSceneFiles(const SceneDesc& scene);

// Loads scene.volume's file (with its load options) or runs its generator. A relative path that
// does not exist from the working folder names a file next to scene.file (parsed scenes hold
// absolute paths already; this serves scenes built in code).
std::shared_ptr<Volume> loadSceneVolume(const SceneDesc& scene);

// "1:2:5" -> 1, 1.25, ..., 2 (N >= 1 values, both ends included; N = 1 gives A).
struct IsoSweep {
  double from = 0, to = 0;
  int count = 1;
  std::vector<double> values() const;
};

// Values of the list-valued and compound options of `isospline render`, as typed. Each set field
// replaces what its scene key says, with the key's checks, errors naming the option.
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
  std::optional<std::string> geometry;        // --geometry: every surface's geometry
  std::optional<std::string> size;            // --size WxH
  std::optional<int64_t> spp;                 // --spp
  std::optional<int64_t> threads;             // --threads (0: all cores)
  std::optional<double> cameraAzimuth;        // --camera-azimuth (auto camera)
  std::optional<double> cameraElevation;      // --camera-elevation (auto camera)
  std::optional<double> cameraZoom;           // --camera-zoom (auto camera)
};

void applyOverrides(SceneDesc& scene, const RenderOverrides& overrides);

// `--iso`: replaces the isovalues of scene.surfaces in order, keeping their colours, opacities
// and geometries; fewer values drop the surfaces left over, more add surfaces coloured from
// surfacePalette().
void replaceIsovalues(SceneDesc& scene, const std::vector<double>& isovalues);
Vec3 surfacePalette(std::size_t index);

// Comma-separated finite numbers, at least one ("500,1150"); errors name `option`.
std::vector<double> parseNumberList(const std::string& text, const std::string& option);
IsoSweep parseIsoSweep(const std::string& text, const std::string& option = "--iso-sweep");

// out.png, frame 3 of 12 -> out_003.png (at least 3 digits, more when count needs them).
std::string numberedPath(const std::string& path, int index, int count);

}  // namespace isospline
