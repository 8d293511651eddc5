// `isospline render [SCENE] [-o OUT] [overrides]`: scene file (or the built-in
// default) -> overrides -> Renderer -> image, with a progress bar, a summary line and --stats.
// Every override is applied by applyOverrides (render_overrides.h) with the same checks as the
// scene key it stands for (scene_checks.h), so the command and the scene format cannot drift apart.

#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <tbb/global_control.h>

#include "commands.h"
#include "isospline/core/atomic_file.h"
#include "isospline/core/error.h"
#include "isospline/core/progress.h"
#include "isospline/core/timer.h"
#include "isospline/scene/json_format.h"
#include "isospline/scene/scene_checks.h"
#include "isospline/scene/scene_io.h"
#include "render_options.h"

#include "isospline/render/renderer.h"
#include "isospline/render/stats_json.h"

namespace isospline::cmd {

namespace {

// `command` runs from the command's start: total_s is the time to the last image written.
void renderFrames(const SceneDesc& scene, const RenderArgs& args, const Stopwatch& command) {
  const std::vector<std::vector<SurfaceDesc>> frames = renderFrameSurfaces(scene, args);

  std::optional<tbb::global_control> threadLimit;
  if (scene.threads > 0)
    threadLimit.emplace(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(scene.threads));

  const bool showProgress = !args.quiet && stderrIsTerminal();
  Stopwatch setup;
  SceneDesc first = scene;
  first.surfaces = frames.front();
  std::optional<ProgressBar> setupBar(std::in_place, showProgress, std::cerr);
  // Loads or generates the volume, builds the field, the bounds and the first surfaces.
  // The command renders one scene at its isovalues: once the coefficients exist the samples are
  // dead weight (4 bytes per voxel), so the renderer frees them.
  RendererOptions options;
  options.releaseSamples = true;
  // A frame or a short sweep per build: low where the build dominates (many cells per ray, a
  // large volume), medium where the render does (docs/renderer.md, "BVH quality").
  options.autoBvhQuality = BvhQuality::Auto;
  Renderer renderer(
      first, nullptr, [&](const std::string& stage) {
        if (setupBar) setupBar->stage(stage);
      },
      options);
  double setupSeconds = setup.seconds();
  setupBar.reset();
  nlohmann::json frameStats = nlohmann::json::array();
  RenderStats total;
  double totalWriteSeconds = 0;
  for (std::size_t f = 0; f < frames.size(); ++f) {
    if (f > 0) {
      setupBar.emplace(showProgress, std::cerr);
      renderer.setSurfaces(frames[f]);  // reuses the field, rebuilds active cells + BVH
      setupBar.reset();
    }
    OutputDesc output = scene.output;
    if (args.isoSweep) output.path = numberedPath(scene.output.path, static_cast<int>(f), static_cast<int>(frames.size()));
    RenderResult result;
    {
      ProgressBar bar(showProgress, std::cerr);
      bar.stage("rendering");
      FrameOptions frameOptions;
      frameOptions.progress = [&bar](int done, int all) { bar.update(done, all); };
      frameOptions.aovs = outputNeedsAovs(output);  // an 8-bit file stores colour only
      result = renderer.render(frameOptions);
    }
    createOutputFolder(std::filesystem::path(output.path).parent_path().string(), "-o " + output.path);
    const Stopwatch write;
    writeRenderImage(result.image, output);
    const double writeSeconds = write.seconds();

    RenderStats& s = result.stats;
    if (!args.quiet) {
      RenderSummary summary{result.image.width, result.image.height, s.renderSeconds,
                            setupSeconds * (f == 0) + s.buildSeconds, s.raysPerSecond, s.activeCells, output.path};
      std::cerr << "isospline: " << summaryLine(summary) << '\n';
    }
    nlohmann::json js = renderStatsJson(s);
    js["write_s"] = writeSeconds;
    js["iso"] = nlohmann::json::array();
    for (const SurfaceDesc& surface : frames[f]) js["iso"].push_back(surface.iso);
    js["output"] = output.path;
    frameStats.push_back(js);
    total.addTraceCounts(s);
    total.loadSeconds += s.loadSeconds;
    total.prefilterSeconds += s.prefilterSeconds;
    total.boundsSeconds += s.boundsSeconds;
    total.macrocellsComputed += s.macrocellsComputed;
    total.macrocellsReused += s.macrocellsReused;
    total.buildSeconds += s.buildSeconds;
    totalWriteSeconds += writeSeconds;
    total.renderSeconds += s.renderSeconds;
    total.activeCells = std::max(total.activeCells, s.activeCells);
    total.bvhBytes = std::max(total.bvhBytes, s.bvhBytes);
    total.bvhQuality = s.bvhQuality;
    total.packetLanes = s.packetLanes;
    total.clippedCellBoxes = s.clippedCellBoxes;  // the last frame's (a sweep's frames may differ: see "frames")
    total.peakRssBytes = std::max(total.peakRssBytes, s.peakRssBytes);
  }
  if (args.stats) {
    total.raysPerSecond = total.renderSeconds > 0 ? total.rays / total.renderSeconds : 0;
    nlohmann::json stats = renderStatsJson(total);
    stats["setup_s"] = setupSeconds;  // volume load or generation, prefilter, bounds, first build
    stats["write_s"] = totalWriteSeconds;
    stats["total_s"] = command.seconds();  // command start to the last image written
    stats["width"] = scene.image.width;
    stats["height"] = scene.image.height;
    stats["samples_per_pixel"] = scene.image.samplesPerPixel;
    if (frames.size() > 1) stats["frames"] = frameStats;
    writeStats(*args.stats, stats);
  }
}

void run(RenderArgs& args) {
  const Stopwatch command;
  const SceneDesc scene = renderScene(args);
  if (args.printScene) {
    std::cout << formatJson(sceneToJson(scene)) << '\n';
    return;
  }
  renderFrames(scene, args, command);
}

}  // namespace

void addRenderCommand(CLI::App& app) {
  auto args = std::make_shared<RenderArgs>();
  auto* sub = app.add_subcommand("render", "ray-trace isosurfaces to an image");
  addRenderOptions(sub, *args);
  sub->callback([args] { run(*args); });
}

}  // namespace isospline::cmd
