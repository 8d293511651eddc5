// Scene files: JSON with comments -> SceneDesc, and the effective scene back to JSON.
// The format is documented key by key in docs/scenes.md; the rules of the keys are
// scene_checks.h, which the render command's overrides (src/cmd) share.
//
// Errors are isospline::Error with `what` = "<file>: <JSON pointer>" (`scene.json: /image/width`)
// or "<file>:<line>:<column>" for syntax errors.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "isospline/scene/scene_desc.h"

namespace isospline {

// Reads and parses a scene file ("-": standard input). The file name as given is kept in
// SceneDesc::file for messages.
SceneDesc loadScene(const std::string& path);

// Parses scene text; `file` names it in errors and relative volume paths resolve against its
// folder (to absolute, lexically normal paths, so the effective scene means the same from any
// directory). Checks types and ranges, not whether files exist (see checkSceneFiles in
// scene_checks.h).
SceneDesc parseScene(const std::string& text, const std::string& file);

// Every key with its effective value (defaults filled in): parseScene(sceneToJson(s).dump(), f)
// gives back s. Keys that do not apply (a perspective camera's azimuth) are left out. Printed
// for people by formatJson (json_format.h).
nlohmann::json sceneToJson(const SceneDesc& scene);

}  // namespace isospline
