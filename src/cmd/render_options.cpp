#include "render_options.h"

#include <iostream>

#include "isospline/core/atomic_file.h"
#include "isospline/scene/json_format.h"
#include "isospline/scene/scene_checks.h"
#include "isospline/scene/scene_io.h"

namespace isospline::cmd {

void addRenderOptions(CLI::App* sub, RenderArgs& args) {
  RenderOverrides& o = args.overrides;
  sub->footer(
      "Every option overrides the scene key it names, with that key's checks (docs/scenes.md).\n"
      "Without SCENE the built-in default renders: Marschner-Lobb 64^3, interpolation spline,\n"
      "analytic normals, iso 0.5.");
  sub->add_option("scene", args.scene, "scene file (JSON with comments); - reads standard input");
  sub->add_option("-o,--output", o.output, "output image: .png/.jpg/.tif (8-bit sRGB) or .exr (float, AOVs)");
  auto* iso = sub->add_option("--iso", o.isoList, "isovalues V1,V2,... replacing those of the surfaces, in order");
  sub->add_option("--volume", o.volume, "volume file replacing the scene's volume");
  sub->add_option("--reconstruction", o.reconstruction, "bspline-approx | bspline-interp | trilinear");
  sub->add_option("--boundary", o.boundary, "mirror | periodic");
  sub->add_option("--normals", o.normals, "analytic | icd | cd");
  sub->add_option("--accel", o.accel, "embree | dda | march");
  sub->add_option("--bvh-quality", o.bvhQuality,
                  "auto | low | medium | high: Embree's build effort for the cell BVH (auto here: low, the "
                  "fastest build, when the surface has at least one candidate cell per primary ray, as on "
                  "a large CT; else medium, the faster traversal; medium or high also when many frames "
                  "share one build)");
  sub->add_option("--geometry", o.geometry, "implicit | mesh, for every surface");
  sub->add_option("--size", o.size, "image size WIDTHxHEIGHT");
  sub->add_option("--spp", o.spp, "samples per pixel");
  sub->add_option("--threads", o.threads, "worker threads (0: all cores)");
  sub->add_option("--camera-azimuth", o.cameraAzimuth, "auto camera azimuth, degrees");
  sub->add_option("--camera-elevation", o.cameraElevation, "auto camera elevation, degrees");
  sub->add_option("--camera-zoom", o.cameraZoom, "auto camera zoom (1 fits the bounding sphere)");
  auto* sweep = sub->add_option("--iso-sweep", args.isoSweep,
                                 "FROM:TO:COUNT: COUNT images of the first surface, OUT_000.png ...");
  sweep->excludes(iso);
  sub->add_option("--stats", args.stats, "write render statistics as JSON (- for standard output)");
  sub->add_flag("--print-scene", args.printScene,
                "print the effective scene (defaults filled in) as JSON and exit");
  sub->add_flag("-q,--quiet", args.quiet, "no progress bar and no summary line");
  addVolumeOptions(sub, args.volume);
}

SceneDesc renderScene(RenderArgs& args) {
  SceneDesc scene = args.scene.empty() ? defaultScene() : loadScene(args.scene);
  LoadOptions load = toLoadOptions(args.volume);
  args.overrides.volumeRaw = load.raw;
  args.overrides.allowNonfinite = load.allowNonfinite;
  applyOverrides(scene, args.overrides);
  if (args.isoSweep) parseIsoSweep(*args.isoSweep);  // a bad sweep fails before any work
  checkSceneFiles(scene);
  return scene;
}

std::vector<std::vector<SurfaceDesc>> renderFrameSurfaces(const SceneDesc& scene, const RenderArgs& args) {
  std::vector<std::vector<SurfaceDesc>> frames;
  if (args.isoSweep) {
    for (double iso : parseIsoSweep(*args.isoSweep).values()) {
      SurfaceDesc surface = scene.surfaces.front();
      surface.iso = iso;
      frames.push_back({surface});
    }
  } else {
    frames.push_back(scene.surfaces);
  }
  return frames;
}

void writeStats(const std::string& path, const nlohmann::json& stats) {
  if (path == "-") {
    std::cout << formatJson(stats) << '\n';
    return;
  }
  writeFileAtomically(path, [&](std::ostream& out) { out << formatJson(stats) << '\n'; });
}

}  // namespace isospline::cmd
