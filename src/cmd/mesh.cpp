// `isospline mesh VOLUME|SCENE --iso V [--refine R] [--snap] [--samples] [--self-intersect]
//  [-o OUT.ply|.obj|.off|.stl]`: marching cubes on the spline field (or the raw samples), CGAL's
// validity checks, export (docs/meshes.md).
#include <fmt/format.h>

#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include "commands.h"
#include "volume_options.h"
#include "isospline/core/error.h"
#include "isospline/field/cell_bounds.h"
#include "isospline/mesh/marching_cubes.h"
#include "isospline/mesh/cgal/cgal_mesh.h"
#include "isospline/core/timer.h"
#include "isospline/scene/scene_io.h"
#include "isospline/scene/scene_volume.h"
#include "isospline/field/spline_field.h"

namespace isospline::cmd {
namespace {

struct MeshArgs {
  std::string input;
  std::optional<double> iso;
  std::optional<int> refine;
  bool snap = false;
  bool samples = false;
  bool selfIntersect = false;
  std::string reconstruction, boundary;
  std::string output;
  VolumeCliOptions volume;
};

bool isScene(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  return ext == ".json";
}

const char* yesNo(bool b) { return b ? "yes" : "no"; }

void runMesh(const MeshArgs& args) {
  SceneDesc scene;  // a volume input: a scene of that volume alone
  std::optional<double> iso = args.iso;
  if (isScene(args.input)) {
    scene = loadScene(args.input);  // volume.path comes back resolved against the scene's folder
    if (!iso && !scene.surfaces.empty()) iso = scene.surfaces.front().iso;
  } else {
    scene.volume.path = args.input;
    scene.volume.load = toLoadOptions(args.volume);
  }
  VolumeDesc& volumeDesc = scene.volume;
  MeshDesc& meshDesc = scene.mesh;
  if (!iso) throw Error("--iso", "an isovalue is required for a volume input");
  if (args.refine) meshDesc.refine = *args.refine;
  if (args.snap) meshDesc.snap = true;
  if (meshDesc.refine < 1 || meshDesc.refine > kMaxMeshRefine)
    throw Error("--refine", fmt::format("must be between 1 and {}, got {}", kMaxMeshRefine, meshDesc.refine));
  if (!args.reconstruction.empty()) {
    const auto r = parseReconstruction(args.reconstruction);
    if (!r) throw Error("--reconstruction", "unknown '" + args.reconstruction + "' (bspline-interp, bspline-approx, trilinear)");
    volumeDesc.reconstruction = *r;
  }
  if (!args.boundary.empty()) {
    const auto b = parseBoundary(args.boundary);
    if (!b) throw Error("--boundary", "unknown '" + args.boundary + "' (mirror, periodic)");
    volumeDesc.boundary = *b;
  }
  if (args.samples && (args.snap || args.refine))
    throw Error("--samples", "raw-sample marching cubes takes neither --refine nor --snap");
  // Fail on a bad extension before spending the extraction time.
  if (!args.output.empty()) mesh::checkMeshPath(args.output);

  // The spline path needs only the coefficients: a file readable by offset is read slice by slice
  // into the prefilter (as `render` does), the samples never whole in memory.
  std::optional<SlicedSceneVolume> sliced;
  if (!args.samples) sliced = openSceneVolumeBySlices(scene);
  const std::shared_ptr<const Volume> volume = sliced ? sliced->header : loadSceneVolume(scene);
  // A slab (a dimension of 1) has no cells: an empty mesh would look like a missed isovalue.
  volume->requireCells("extracting a mesh");
  TriangleMesh mesh;
  double extraction = 0;
  if (args.samples) {
    const Stopwatch watch;
    mesh = marchingCubesSamples(*volume, *iso);
    extraction = watch.seconds();
    std::printf("input: %s (%lldx%lldx%lld), iso %g, raw samples\n", volume->source.c_str(),
                (long long)volume->dims[0], (long long)volume->dims[1], (long long)volume->dims[2], *iso);
  } else {
    // The field (prefilter) and its macrocell bounds are the setup a renderer keeps across
    // isovalues; they are timed apart from the extraction, which is what one isovalue costs.
    Stopwatch watch;
    const SplineField field = sliced ? SplineField(volume, sliced->slices(), volumeDesc.reconstruction, volumeDesc.boundary)
                                     : SplineField(volume, volumeDesc.reconstruction, volumeDesc.boundary);
    if (sliced) sliced->checkFinite();
    const double fieldSeconds = watch.seconds();
    watch.restart();
    const CellBounds bounds(field);
    const double boundsSeconds = watch.seconds();
    watch.restart();
    mesh = marchingCubesField(field, bounds, *iso, meshDesc);
    extraction = watch.seconds();
    // A file read by slices is read inside the field's construction: its time is the field's.
    std::printf("input: %s (%lldx%lldx%lld), iso %g, %s spline, refine %d%s (field %.3f s%s, bounds %.3f s)\n",
                volume->source.c_str(), (long long)volume->dims[0], (long long)volume->dims[1],
                (long long)volume->dims[2], *iso, std::string(reconstructionName(volumeDesc.reconstruction)).c_str(),
                meshDesc.refine, meshDesc.snap ? ", snapped" : "", fieldSeconds, sliced ? " with the read" : "",
                boundsSeconds);
  }
  // Microseconds: the small CTs extract in 3-6 ms, where a millisecond's rounding was a fifth of
  // the figure that scripts/bench.py divides by VTK's (timed to the microsecond).
  std::printf("triangles: %zu\nvertices: %zu\nextraction: %.6f s\n", mesh.triangles.size(),
              mesh.vertices.size(), extraction);
  if (mesh.triangles.empty()) warn(fmt::format("the mesh is empty: isovalue {:f} is not crossed", *iso));

  const mesh::MeshCheck check = mesh::checkMesh(mesh, args.selfIntersect);
  std::printf("valid (CGAL is_valid, manifold): %s (%zu triangles refused)\n", yesNo(check.valid),
              check.rejectedTriangles);
  std::printf("closed: %s (%zu border edges; open where the surface leaves the volume)\n", yesNo(check.closed),
              check.borderEdges);
  std::printf("components: %zu\n", check.components);
  std::printf("outward: %s\n", check.outward ? yesNo(*check.outward) : "n/a (open mesh)");
  std::printf("self-intersecting: %s\n",
              check.selfIntersecting ? yesNo(*check.selfIntersecting) : "not checked (--self-intersect)");
  std::printf("area: %.9g\n", check.area);
  if (check.volume)
    std::printf("volume: %.9g\n", *check.volume);
  else
    std::printf("volume: n/a (open mesh)\n");
  if (!args.output.empty()) {
    mesh::writeMesh(mesh, args.output);
    std::printf("written: %s\n", args.output.c_str());
  }
}

}  // namespace

void addMeshCommand(CLI::App& app) {
  auto args = std::make_shared<MeshArgs>();
  auto* sub = app.add_subcommand("mesh", "extract a marching-cubes mesh and check it with CGAL");
  sub->add_option("input", args->input, "volume file or scene (.json)")->required();
  sub->add_option("--iso", args->iso, "isovalue (default: the scene's first surface)");
  sub->add_option("--refine", args->refine, "spline samples per voxel edge (1, 2, 4, 8, ...)");
  sub->add_flag("--snap", args->snap, "place vertices on the spline surface by a root solve along each edge");
  sub->add_flag("--samples", args->samples, "classic marching cubes on the raw samples (no spline)");
  sub->add_flag("--self-intersect", args->selfIntersect, "also run CGAL's self-intersection test (slow)");
  sub->add_option("--reconstruction", args->reconstruction, "bspline-interp (default), bspline-approx, trilinear");
  sub->add_option("--boundary", args->boundary, "mirror (default) or periodic");
  sub->add_option("-o,--output", args->output, "OUT.ply|.obj|.off|.stl");
  addVolumeOptions(sub, args->volume);
  sub->callback([args] { runMesh(*args); });
}

}  // namespace isospline::cmd
