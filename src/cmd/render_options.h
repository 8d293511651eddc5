// The options of `isospline render` and what they make of the scene: registered on a CLI11
// command by both front ends that render scenes, the single-node `isospline render` and the
// distributed `isospline-mpi render` (src/mpi; tests/layout_test.py lists this header as the one
// entry point the MPI front end may include), so the two take the same options with the same
// checks and cannot drift apart.
#pragma once

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "isospline/scene/scene_desc.h"
#include "render_overrides.h"
#include "volume_options.h"

namespace isospline::cmd {

struct RenderArgs {
  std::string scene;  // empty: the built-in default
  RenderOverrides overrides;
  VolumeCliOptions volume;  // --raw ... --allow-nonfinite, for the scene's file or --volume
  std::optional<std::string> isoSweep;
  std::optional<std::string> stats;
  bool printScene = false;
  bool quiet = false;
};

// Registers SCENE and every render option on `command`; `args` must outlive parsing.
void addRenderOptions(CLI::App* command, RenderArgs& args);

// The scene to render: the file (or the built-in default), the overrides applied, the sweep
// and the scene's files checked. Errors name the option or key.
SceneDesc renderScene(RenderArgs& args);

// The surfaces of each frame: the scene's, or one frame per isovalue of --iso-sweep showing the
// first surface at that value.
std::vector<std::vector<SurfaceDesc>> renderFrameSurfaces(const SceneDesc& scene, const RenderArgs& args);

// Writes --stats JSON to `path` atomically, or to standard output for "-".
void writeStats(const std::string& path, const nlohmann::json& stats);

}  // namespace isospline::cmd
