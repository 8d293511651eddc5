// `isospline compare SCENE [--refine 1,2,4,8] [--report OUT.json] [--images DIR]`: the first
// surface of a scene as a marching-cubes mesh at each refinement, measured against the implicit
// surface the ray tracer hits (docs/meshes.md, "compare"). The measuring is the library's
// (render/compare/mesh_comparison.h); this front end parses, prints the table and writes the report.
#include <fmt/format.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "commands.h"
#include "isospline/core/atomic_file.h"
#include "isospline/core/error.h"
#include "isospline/mesh/mesh_options.h"
#include "isospline/render/compare/mesh_comparison.h"
#include "isospline/scene/scene_io.h"
#include "render_overrides.h"

namespace isospline::cmd {
namespace {

struct CompareArgs {
  std::string scene;
  std::string refine = "1,2,4,8";
  std::string report;
  std::string images;
};

void runCompare(const CompareArgs& args) {
  MeshComparisonOptions options;
  options.refinements.clear();
  for (double r : parseNumberList(args.refine, "--refine")) {
    if (r < 1 || r > kMaxMeshRefine || r != std::floor(r))
      throw Error("--refine", fmt::format("refinements are integers 1..{}", kMaxMeshRefine));
    options.refinements.push_back(int(r));
  }
  options.imagesFolder = args.images;
  options.name = args.scene;
  const SceneDesc scene = loadScene(args.scene);
  const nlohmann::json result = compareMeshes(scene, nullptr, options);

  std::printf("%s: iso %g, %zu implicit hit points, voxel %.4g world units\n", args.scene.c_str(),
              result["iso"].get<double>(), result["implicit_hits"].get<std::size_t>(), result["voxel"].get<double>());
  std::printf("%6s %10s | %11s %11s %11s | %11s %11s | %11s | %11s %11s %9s\n", "refine", "triangles", "m2i rms vx",
              "m2i p95 vx", "m2i max vx", "i2m rms vx", "i2m max vx", "hausdorff", "depth rms", "normal deg", "mismatch");
  for (const nlohmann::json& r : result["refinements"]) {
    const auto& m2i = r["mesh_to_implicit"]["voxels"];
    const auto& i2m = r["implicit_to_mesh"]["voxels"];
    std::printf("%6d %10zu | %11.3e %11.3e %11.3e | %11.3e %11.3e | %11.3e | %11.3e %11.3f %9.5f\n",
                r["refine"].get<int>(), r["triangles"].get<std::size_t>(), m2i["rms"].get<double>(),
                m2i["p95"].get<double>(), m2i["max"].get<double>(), i2m["rms"].get<double>(), i2m["max"].get<double>(),
                r["hausdorff"]["voxels"].get<double>(), r["image_depth"]["voxels"]["rms"].get<double>(),
                r["image_normal_deg"]["mean"].get<double>(), r["image_mismatch_fraction"].get<double>());
  }
  std::printf("(distances in voxels; normal: mean angle; mismatch: fraction of covered pixels hit by one only)\n");
  if (!args.report.empty()) {
    // The report file keeps its form: the list of refinements.
    writeFileAtomically(args.report, [&](std::ostream& out) { out << result["refinements"].dump(2) << '\n'; });
  }
}

}  // namespace

void addCompareCommand(CLI::App& app) {
  auto args = std::make_shared<CompareArgs>();
  auto* sub = app.add_subcommand("compare", "measure marching-cubes meshes against the implicit surface");
  sub->add_option("scene", args->scene, "scene file (.json)")->required();
  sub->add_option("--refine", args->refine, "refinements, comma-separated (default 1,2,4,8)");
  sub->add_option("--report", args->report, "write the measurements as JSON");
  sub->add_option("--images", args->images, "write per-pixel heat maps (PNG) into this folder");
  sub->callback([args] { runCompare(*args); });
}

}  // namespace isospline::cmd
