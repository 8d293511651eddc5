// `isospline-mpi render SCENE [the render command's options]`, started by `mpirun -np P`: the
// volume split into P bricks (volume/bricks.h), each rank reading only its brick and ghosts
// (volume/volume_region.h), building its own field, bounds and BVH (a Renderer over the brick)
// and tracing the whole image's primary rays through its brick only (FrameOptions::brick); the
// layers composited front to back along the k-d split (render/composite.h), the background added
// once, the image and --stats written by rank 0. docs/mpi.md describes the method and its limits.
#include <mpi.h>
#include <sys/resource.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "../cmd/render_options.h"  // the render command's options (tests/layout_test.py)
#include "isospline/core/atomic_file.h"
#include "isospline/core/error.h"
#include "isospline/core/progress.h"
#include "isospline/core/timer.h"
#include "isospline/field/prefilter.h"
#include "isospline/render/composite.h"
#include "isospline/render/renderer.h"
#include "isospline/render/stats_json.h"
#include "isospline/scene/json_format.h"
#include "isospline/scene/scene_io.h"
#include "isospline/scene/scene_volume.h"
#include "isospline/volume/bricks.h"
#include "isospline/volume/itk/itk_reader.h"
#include "isospline/volume/volume_io.h"
#include "isospline/volume/volume_region.h"
#include "mpi_world.h"

namespace isospline::mpi {

namespace {

uint64_t peakRssBytes() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return uint64_t(usage.ru_maxrss) * 1024u;  // Linux reports kilobytes
}

bool isExr(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  return ext == ".exr";
}

// The geometry every rank must agree on, as doubles: dims, spacing, origin, direction.
std::vector<double> geometryOf(const Volume& v) {
  std::vector<double> g;
  for (int a = 0; a < 3; ++a) g.push_back(double(v.dims[a]));
  for (int a = 0; a < 3; ++a) g.push_back(v.spacing[a]);
  for (int a = 0; a < 3; ++a) g.push_back(v.origin[a]);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) g.push_back(v.direction.m[r][c]);
  return g;
}

// One rank's costs, gathered to rank 0 for --stats (`ranks`).
struct RankCosts {
  RenderStats render;      // summed over frames as the single-node command sums them
  double loadSeconds = 0;  // reading (or receiving) the brick and its ghosts
  double setupSeconds = 0;
  double compositeSeconds = 0;
  uint64_t bytesSent = 0;
  uint64_t peakRss = 0;
  uint64_t windowPixels = 0;  // the pixels that can see the brick (those it traces)
  uint64_t setupPeakRss = 0;  // the peak once the field, bounds and BVH are built (before any layer)
  CellBox brick;
  SampleBox samples;

  std::vector<double> pack() const {
    std::vector<double> v{double(render.rays), double(render.callbacks), double(render.roots),
                          double(render.rootIterations), loadSeconds, render.prefilterSeconds, render.boundsSeconds,
                          render.buildSeconds, render.renderSeconds, double(render.macrocellsComputed),
                          double(render.macrocellsReused), double(render.activeCells), double(render.bvhBytes),
                          setupSeconds, compositeSeconds, double(bytesSent), double(peakRss)};
    for (int a = 0; a < 3; ++a) v.push_back(double(brick.lo[a]));
    for (int a = 0; a < 3; ++a) v.push_back(double(brick.hi[a]));
    for (int a = 0; a < 3; ++a) v.push_back(double(samples.lo[a]));
    for (int a = 0; a < 3; ++a) v.push_back(double(samples.hi[a]));
    v.push_back(double(windowPixels));
    v.push_back(double(setupPeakRss));
    v.push_back(double(render.floatRejects));
    v.push_back(double(render.floatRoots));
    v.push_back(double(render.shellRejects));
    return v;
  }
  static RankCosts unpack(const double* v) {
    RankCosts c;
    c.render.rays = uint64_t(v[0]);
    c.render.callbacks = uint64_t(v[1]);
    c.render.roots = uint64_t(v[2]);
    c.render.rootIterations = uint64_t(v[3]);
    c.loadSeconds = v[4];
    c.render.prefilterSeconds = v[5];
    c.render.boundsSeconds = v[6];
    c.render.buildSeconds = v[7];
    c.render.renderSeconds = v[8];
    c.render.macrocellsComputed = uint64_t(v[9]);
    c.render.macrocellsReused = uint64_t(v[10]);
    c.render.activeCells = uint64_t(v[11]);
    c.render.bvhBytes = uint64_t(v[12]);
    c.setupSeconds = v[13];
    c.compositeSeconds = v[14];
    c.bytesSent = uint64_t(v[15]);
    c.peakRss = uint64_t(v[16]);
    for (int a = 0; a < 3; ++a) {
      c.brick.lo[a] = int64_t(v[17 + a]);
      c.brick.hi[a] = int64_t(v[20 + a]);
      c.samples.lo[a] = int64_t(v[23 + a]);
      c.samples.hi[a] = int64_t(v[26 + a]);
    }
    c.windowPixels = uint64_t(v[29]);
    c.setupPeakRss = uint64_t(v[30]);
    c.render.floatRejects = uint64_t(v[31]);
    c.render.floatRoots = uint64_t(v[32]);
    c.render.shellRejects = uint64_t(v[33]);
    return c;
  }
};

nlohmann::json boxJson(const Dims& lo, const Dims& hi) {
  return {{"lo", {lo[0], lo[1], lo[2]}}, {"hi", {hi[0], hi[1], hi[2]}}};
}

// Composites the layers of the subtree at `node` into its first rank's `layer`, bottom-up: the
// high child's first rank sends its layer to the low child's first rank, which puts them in the
// camera's order. Returns false once this rank has sent its layer (it takes no further part).
// `window` holds the pixels of `layer` that are not empty: the rank's own brick window, then the
// union with what it received; only those pixels travel.
bool compositeSubtree(const BrickLayout& layout, int node, const IndexViewer& viewer, const World& world,
                      RenderImage& layer, PixelWindow& window, RenderImage& received, bool aovs, uint64_t& bytesSent) {
  const BrickNode& n = layout.nodes[std::size_t(node)];
  if (n.axis < 0) return true;
  const int lowFirst = layout.nodes[std::size_t(n.low)].firstBrick;
  const int highFirst = layout.nodes[std::size_t(n.high)].firstBrick;
  if (world.rank < highFirst) {
    if (!compositeSubtree(layout, n.low, viewer, world, layer, window, received, aovs, bytesSent)) return false;
    if (world.rank != lowFirst) return true;
    const PixelWindow got = receiveLayer(received, aovs, highFirst);
    const bool mineInFront = lowChildInFront(n, viewer);
    const std::size_t width = std::size_t(layer.width);
    for (int y = got.y0; y < got.y1; ++y) {
      const std::size_t begin = std::size_t(y) * width + std::size_t(got.x0), end = begin + std::size_t(got.x1 - got.x0);
      if (mineInFront)
        compositeOver(layer, received, begin, end);
      else
        compositeUnder(layer, received, begin, end);
    }
    window = unionOf(window, got);
    return true;
  }
  if (!compositeSubtree(layout, n.high, viewer, world, layer, window, received, aovs, bytesSent)) return false;
  if (world.rank != highFirst) return true;
  bytesSent += sendLayer(layer, aovs, window, lowFirst);
  return false;
}

// Adds one render() call's costs; `withBuild` for the first call after a build (every call
// reports the build that made the current state).
void accumulate(RenderStats& total, const RenderStats& s, bool withBuild) {
  total.addTraceCounts(s);
  total.renderSeconds += s.renderSeconds;
  if (!withBuild) return;
  total.prefilterSeconds += s.prefilterSeconds;
  total.boundsSeconds += s.boundsSeconds;
  total.macrocellsComputed += s.macrocellsComputed;
  total.macrocellsReused += s.macrocellsReused;
  total.buildSeconds += s.buildSeconds;
  total.activeCells = std::max(total.activeCells, s.activeCells);
  total.bvhBytes = std::max(total.bvhBytes, s.bvhBytes);
  total.bvhQuality = s.bvhQuality;
  total.clippedCellBoxes = s.clippedCellBoxes;
  total.packetLanes = s.packetLanes;
}

void render(const World& world, cmd::RenderArgs& args, const Stopwatch& command) {
  SceneDesc scene;
  checkpoint(world, [&] {
    scene = cmd::renderScene(args);
    if (world.size > 1 && scene.volume.boundary == Boundary::Periodic)
      throw Error("--boundary periodic", "isospline-mpi renders periodic volumes on one rank only (a brick at a face "
                                         "would need the opposite face's samples as ghosts)");
  });
  if (args.printScene) {
    if (world.root()) std::cout << formatJson(sceneToJson(scene)) << '\n';
    return;
  }
  std::optional<tbb::global_control> threadLimit;
  if (scene.threads > 0)
    threadLimit.emplace(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(scene.threads));

  // What the distributed mode changes, said once for the job.
  if (world.root() && world.size > 1) {
    if (scene.shadows || scene.ambientOcclusion.samples > 0)
      std::cerr << "isospline-mpi: warning: shadows and ambient occlusion are brick-local with more than one rank: "
                   "an occluder in another brick, beyond the ghost layers, casts nothing (docs/mpi.md, \"Shadows and "
                   "ambient occlusion\")\n";
  }
  // The library's warnings are collected on every rank and reported once by rank 0.
  std::vector<std::string> warnings;
  setWarningSink([&](const std::string& w) { warnings.push_back(w); });

  // The whole volume's header: every rank reads it; rank 0's is the truth the others must match.
  const Stopwatch setup;
  const Stopwatch load;  // load_s: the header and the brick (rank 0 reads a whole file here)
  std::optional<VolumeLayout> fileLayout;
  std::shared_ptr<Volume> wholeOnRoot;  // formats that cannot be read by offset: rank 0 reads all
  Volume header;
  checkpoint(world, [&] {
    if (scene.volume.path) fileLayout = readVolumeLayout(*scene.volume.path, scene.volume.load);
    if (fileLayout) {
      header = fileLayout->header;
    } else if (world.root()) {
      wholeOnRoot = loadSceneVolume(scene);
      header = regionHeader(*wholeOnRoot, SampleBox{{0, 0, 0}, {wholeOnRoot->dims[0] - 1, wholeOnRoot->dims[1] - 1,
                                                                 wholeOnRoot->dims[2] - 1}});
    }
  });
  std::vector<double> geometry = geometryOf(header);
  std::vector<double> rootGeometry = geometry;
  MPI_Bcast(rootGeometry.data(), int(rootGeometry.size()), MPI_DOUBLE, 0, MPI_COMM_WORLD);
  // Every rank must take the same path (read by offset, or wait for rank 0's scatter).
  int byOffset = fileLayout.has_value(), allByOffset = 0, anyByOffset = 0;
  MPI_Allreduce(&byOffset, &allByOffset, 1, MPI_INT, MPI_MIN, MPI_COMM_WORLD);
  MPI_Allreduce(&byOffset, &anyByOffset, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
  BrickLayout layout;
  checkpoint(world, [&] {
    if (allByOffset != anyByOffset)
      throw Error(scene.volume.path.value_or("volume"), "some ranks can read this file by offset and others cannot: "
                                                         "the file differs between the ranks");
    if (!fileLayout && !world.root()) {  // rank 0 read the file: take its header
      header.dims = {int64_t(rootGeometry[0]), int64_t(rootGeometry[1]), int64_t(rootGeometry[2])};
      for (int a = 0; a < 3; ++a) header.spacing[a] = rootGeometry[3 + a], header.origin[a] = rootGeometry[6 + a];
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) header.direction.m[r][c] = rootGeometry[9 + 3 * r + c];
      header.source = scene.volume.path.value_or("generated");
    } else if (geometry != rootGeometry) {
      throw Error(header.source, fmt::format("this rank reads a {}x{}x{} volume, rank 0 a {}x{}x{} one (or another "
                                             "geometry): the file differs between the ranks",
                                             header.dims[0], header.dims[1], header.dims[2], rootGeometry[0],
                                             rootGeometry[1], rootGeometry[2]));
    }
    header.requireCells("rendering");
    layout = splitIntoBricks(header.dims, world.size);
  });
  RankCosts costs;
  costs.brick = layout.bricks[std::size_t(world.rank)];
  costs.samples = ghostedSamples(costs.brick, header.dims, kBrickGhostSamples);

  // This rank's samples: read by offset, or sent by rank 0.
  std::shared_ptr<Volume> brickVolume;
  checkpoint(world, [&] {
    if (fileLayout) {
      brickVolume = std::make_shared<Volume>(readVolumeRegion(*fileLayout, costs.samples));
    } else if (!world.root()) {
      brickVolume = std::make_shared<Volume>(regionHeader(header, costs.samples));
      brickVolume->allocate(costs.samples.dims(), header.source);  // before the exchange: no failure inside it
    }
  });
  if (!fileLayout) abortOnFailure(world, [&] {
    if (world.root()) {
      for (int r = 1; r < world.size; ++r) {
        const SampleBox box = ghostedSamples(layout.bricks[std::size_t(r)], header.dims, kBrickGhostSamples);
        const Volume part = cropVolume(*wholeOnRoot, box);
        sendFloats(part.samples.data(), part.samples.size(), r);
      }
      brickVolume = std::make_shared<Volume>(cropVolume(*wholeOnRoot, costs.samples));
      wholeOnRoot.reset();
    } else {
      receiveFloats(brickVolume->samples.data(), brickVolume->samples.size(), 0);
    }
  });
  checkpoint(world, [&] {
    const int64_t bad = countNonfinite(*brickVolume);
    if (bad > 0) {
      if (!scene.volume.load.allowNonfinite)
        throw Error(header.source, fmt::format("{} samples of this rank's brick are NaN or Inf; --allow-nonfinite "
                                               "replaces them by the nearest finite neighbour", bad));
      replaceNonfinite(*brickVolume);  // the nearest within the brick and its ghosts
    }
    brickVolume->validate();
  });
  costs.loadSeconds = load.seconds();

  const std::vector<std::vector<SurfaceDesc>> frames = cmd::renderFrameSurfaces(scene, args);
  std::unique_ptr<Renderer> renderer;
  checkpoint(world, [&] {
    SceneDesc first = scene;
    first.surfaces = frames.front();
    // The rank renders one brick at the scene's isovalues: once its coefficients exist the
    // samples are dead weight (4 bytes per voxel), so the renderer frees them, as the
    // single-node command does.
    RendererOptions options;
    options.releaseSamples = true;
    options.autoBvhQuality = BvhQuality::Low;  // as the single-node command: one build, few frames
    renderer = Renderer::overHandedVolume(first, std::move(brickVolume), options);
  });
  costs.setupSeconds = setup.seconds();
  costs.setupPeakRss = peakRssBytes();
  // A surface missing from one brick is no news; one missing from every brick is.
  reportWarnings(world, warnings, [](const std::string& w) { return w.starts_with("surface "); });
  warnings.clear();

  const bool aovs = isExr(scene.output.path);
  const int width = scene.image.width, height = scene.image.height;
  const IndexViewer viewer = indexViewer(scene, width, height, header);
  FrameOptions frame;
  frame.brick = brickFrame(header, costs.brick, costs.samples);
  frame.brick->aovs = aovs;
  const PixelWindow brickWindow = brickPixelWindow(scene, width, height, header, costs.brick);
  frame.brick->window = brickWindow;
  costs.windowPixels = uint64_t(brickWindow.pixels());
  double writeSeconds = 0;
  nlohmann::json frameStats = nlohmann::json::array();
  // Each sample of a pixel is composited on its own, as single-node composites each sample's
  // layers along its ray, and the composited samples are averaged after: compositing pixel means
  // would differ at silhouettes that cross a brick face.
  const int spp = scene.image.samplesPerPixel;
  for (std::size_t f = 0; f < frames.size(); ++f) {
    if (f > 0) checkpoint(world, [&] { renderer->setSurfaces(frames[f]); });
    RenderImage image;        // rank 0: the frame (sample 0 brings the AOVs)
    std::vector<double> sum;  // rank 0, several samples: their composited RGBA, summed
    for (int sample = 0; sample < spp; ++sample) {
      if (spp > 1) frame.onlySample = sample;
      RenderResult result;
      RenderImage received;
      checkpoint(world, [&] {
        result = renderer->render(frame);
        // The receive buffer, allocated before the exchange (no failure inside it), with the
        // channels the layers carry.
        received.width = width, received.height = height;
        received.rgba.assign(result.image.rgba.size(), 0.0f);
        if (aovs) {
          received.depth = result.image.depth;
          received.normal = result.image.normal;
          received.position = result.image.position;
          received.cell = result.image.cell;
          received.aovOpaque = result.image.aovOpaque;
        }
        if (world.root() && spp > 1 && sample == 0) sum.assign(result.image.rgba.size(), 0.0);
      });
      accumulate(costs.render, result.stats, sample == 0);
      const Stopwatch composite;
      PixelWindow window = brickWindow;
      abortOnFailure(world, [&] {
        compositeSubtree(layout, 0, viewer, world, result.image, window, received, aovs, costs.bytesSent);
      });
      costs.compositeSeconds += composite.seconds();
      if (!world.root()) continue;
      if (spp > 1)
        for (std::size_t i = 0; i < sum.size(); ++i) sum[i] += double(result.image.rgba[i]);
      if (sample == 0) image = std::move(result.image);
    }
    if (world.root() && spp > 1)
      for (std::size_t i = 0; i < sum.size(); ++i) image.rgba[i] = float(sum[i] / spp);
    OutputDesc output = scene.output;
    if (args.isoSweep) output.path = cmd::numberedPath(scene.output.path, int(f), int(frames.size()));
    checkpoint(world, [&] {
      if (!world.root()) return;
      compositeBackground(image, scene.background);
      createOutputFolder(std::filesystem::path(output.path).parent_path().string(), "-o " + output.path);
      const Stopwatch write;
      writeRenderImage(image, output);
      writeSeconds += write.seconds();
      nlohmann::json js;
      js["iso"] = nlohmann::json::array();
      for (const SurfaceDesc& surface : frames[f]) js["iso"].push_back(surface.iso);
      js["output"] = output.path;
      frameStats.push_back(js);
    });
    reportWarnings(world, warnings, [](const std::string&) { return false; });
    warnings.clear();
  }
  setWarningSink({});

  costs.peakRss = peakRssBytes();
  const std::vector<double> all = gatherToRoot(world, costs.pack());
  if (!world.root()) return;
  std::vector<RankCosts> ranks;
  // Every rank packed the same fields: each rank's share of the gather is one pack().
  const std::size_t packed = all.size() / std::size_t(world.size);
  for (int r = 0; r < world.size; ++r) ranks.push_back(RankCosts::unpack(all.data() + std::size_t(r) * packed));
  // Totals: counters summed over the ranks, stage times the slowest rank's (the stages run side by
  // side), peak RSS the largest rank's.
  RenderStats total;
  // Every rank builds its cells at the same quality (the scene's, or low): the root's own.
  total.bvhQuality = costs.render.bvhQuality;
  total.clippedCellBoxes = costs.render.clippedCellBoxes;
  total.packetLanes = costs.render.packetLanes;
  double setupSeconds = 0, compositeSeconds = 0;
  uint64_t bytesSent = 0;
  nlohmann::json perRank = nlohmann::json::array();
  for (int r = 0; r < world.size; ++r) {
    const RankCosts& c = ranks[std::size_t(r)];
    total.addTraceCounts(c.render);
    total.macrocellsComputed += c.render.macrocellsComputed;
    total.macrocellsReused += c.render.macrocellsReused;
    total.activeCells += c.render.activeCells;
    total.bvhBytes += c.render.bvhBytes;
    total.loadSeconds = std::max(total.loadSeconds, c.loadSeconds);
    total.prefilterSeconds = std::max(total.prefilterSeconds, c.render.prefilterSeconds);
    total.boundsSeconds = std::max(total.boundsSeconds, c.render.boundsSeconds);
    total.buildSeconds = std::max(total.buildSeconds, c.render.buildSeconds);
    total.renderSeconds = std::max(total.renderSeconds, c.render.renderSeconds);
    total.peakRssBytes = std::max(total.peakRssBytes, c.peakRss);
    setupSeconds = std::max(setupSeconds, c.setupSeconds);
    compositeSeconds = std::max(compositeSeconds, c.compositeSeconds);
    bytesSent += c.bytesSent;
    perRank.push_back({{"rank", r},
                       {"brick_cells", boxJson(c.brick.lo, c.brick.hi)},
                       {"brick_samples", boxJson(c.samples.lo, c.samples.hi)},
                       {"load_s", c.loadSeconds},
                       {"prefilter_s", c.render.prefilterSeconds},
                       {"bounds_s", c.render.boundsSeconds},
                       {"build_s", c.render.buildSeconds},
                       {"render_s", c.render.renderSeconds},
                       {"composite_s", c.compositeSeconds},
                       {"bytes_sent", c.bytesSent},
                       {"window_pixels", c.windowPixels},
                       {"active_cells", c.render.activeCells},
                       {"rays", c.render.rays},
                       {"setup_peak_rss_bytes", c.setupPeakRss},
                       {"peak_rss_bytes", c.peakRss}});
  }
  total.raysPerSecond = total.renderSeconds > 0 ? double(total.rays) / total.renderSeconds : 0;
  if (!args.quiet) {
    RenderSummary summary{width, height, total.renderSeconds, setupSeconds, total.raysPerSecond, total.activeCells,
                          scene.output.path};
    std::cerr << "isospline-mpi: " << summaryLine(summary) << fmt::format(" ({} ranks, {:.1f} MiB composited)",
                                                                          world.size, double(bytesSent) / (1 << 20))
              << '\n';
  }
  if (args.stats) {
    nlohmann::json stats = renderStatsJson(total);
    stats["setup_s"] = setupSeconds;
    stats["write_s"] = writeSeconds;
    stats["total_s"] = command.seconds();
    stats["width"] = width;
    stats["height"] = height;
    stats["samples_per_pixel"] = scene.image.samplesPerPixel;
    if (frames.size() > 1) stats["frames"] = frameStats;
    stats["composite_s"] = compositeSeconds;
    stats["bytes_sent"] = bytesSent;
    stats["ghost_samples"] = kBrickGhostSamples;
    stats["ranks"] = perRank;
    cmd::writeStats(*args.stats, stats);
  }
}

}  // namespace

}  // namespace isospline::mpi

int main(int argc, char** argv) {
  using namespace isospline;
  MPI_Init(&argc, &argv);
  mpi::World world;
  MPI_Comm_rank(MPI_COMM_WORLD, &world.rank);
  MPI_Comm_size(MPI_COMM_WORLD, &world.size);
  const Stopwatch command;
  registerItkReaders();

  CLI::App app{"isospline-mpi: the render command over MPI ranks, the volume split into bricks", "isospline-mpi"};
  app.require_subcommand(1);
  auto args = std::make_shared<cmd::RenderArgs>();
  auto* sub = app.add_subcommand("render", "ray-trace isosurfaces to an image, one volume brick per rank");
  cmd::addRenderOptions(sub, *args);
  int code = 0;
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // Every rank parses the same arguments; one prints. CLI11's codes are 100+: usage is 2.
    if (world.root()) code = app.exit(e);
    else code = e.get_exit_code();
    if (code != 0) code = 2;
    MPI_Finalize();
    return code;
  }
  // Every failure a checkpoint can meet is reported there; this catches the rest (the stats).
  mpi::abortOnFailure(world, [&] { mpi::render(world, *args, command); });
  MPI_Finalize();
  return 0;
}
