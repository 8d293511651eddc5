// firstCrossingInCell throughput on random rays through the active cells of Marschner-Lobb 64^3
// (interpolation spline, iso 0.5), split into calls that find a root and calls that do not; and
// whole index-space rays through the dda and march reference paths for comparison. Each
// FirstCrossing case runs four ways (the argument): with the float first pass under the ISA the
// CPU picks (AVX2 here), forced to SSE2, forced to the scalar loops, and the double path alone
// (detail::firstCrossingInCellDoubleOnly, the finder before the float pass; the label names the
// ISA of its contraction, ISOSPLINE_ROOT_ISA=sse2 in the environment gives main's code).
//   build/tests/isospline_bench --benchmark_filter='FirstCrossing|Traversal'
//   --benchmark_min_time=0.2
#include <benchmark/benchmark.h>

#include <filesystem>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "isospline/field/cell_bounds.h"
#include "isospline/volume/generators.h"
#include "isospline/trace/grid_traversal.h"
#include "isospline/trace/iso_cell_box.h"
#include "isospline/trace/iso_cell_shell.h"
#include "isospline/trace/root_find.h"
#include "isospline/field/spline_field.h"
#include "isospline/volume/volume_io.h"

using namespace isospline;

namespace {

struct CellRay {
  std::array<float, 64> bezier;
  Vec3 cellOrigin, o, d;
  double t0, t1;
};

// Random lines through random active cells: a point inside, a uniform direction; 8192 of them,
// also split by whether they find a root.
void randomCellRays(const SplineField& field, const ActiveCellMask& mask, double iso,
                    std::mt19937& rng, std::normal_distribution<double>& gauss,
                    std::vector<CellRay>& all, std::vector<CellRay>* hits,
                    std::vector<CellRay>* misses) {
  std::vector<std::array<int64_t, 3>> active;
  const SplineCellField cells(field);
  const Dims n = cells.cellDims();
  for (int64_t k = 0; k < n[2]; ++k)
    for (int64_t j = 0; j < n[1]; ++j)
      for (int64_t i = 0; i < n[0]; ++i)
        if (mask.active(i, j, k)) active.push_back({i, j, k});
  std::uniform_real_distribution<double> uni(0, 1);
  RootStats stats;
  while (all.size() < 8192) {
    const auto& c = active[std::size_t(uni(rng) * double(active.size())) % active.size()];
    CellRay r;
    r.cellOrigin = {double(c[0]), double(c[1]), double(c[2])};
    r.o = r.cellOrigin + Vec3{uni(rng), uni(rng), uni(rng)};
    r.d = normalize(Vec3{gauss(rng), gauss(rng), gauss(rng)});
    r.t0 = -2;
    r.t1 = 2;
    if (!clipToBox(r.o, r.d, r.cellOrigin, r.cellOrigin + Vec3{1, 1, 1}, r.t0, r.t1)) continue;
    r.bezier = field.cellBezier(c[0], c[1], c[2]);
    all.push_back(r);
    const bool hit = firstCrossingInCell(r.bezier, r.cellOrigin, r.o, r.d, r.t0, r.t1, iso, stats)
                         .has_value();
    if (hits && hit) hits->push_back(r);
    if (misses && !hit) misses->push_back(r);
  }
}

struct MarschnerLobbSet {
  std::shared_ptr<const Volume> volume;
  std::unique_ptr<SplineField> field;
  std::unique_ptr<SplineCellField> cells;
  ActiveCellMask mask;
  double iso = 0.5;
  std::vector<CellRay> all, hits, misses;
  std::vector<std::pair<Vec3, Vec3>> rays;  // whole rays in index space: origin, unit direction

  MarschnerLobbSet() {
    GeneratorOptions options;
    options.kind = "marschner-lobb";
    options.size = 64;
    volume = std::make_shared<const Volume>(generateVolume(options));
    field = std::make_unique<SplineField>(volume, Reconstruction::BSplineInterp);
    cells = std::make_unique<SplineCellField>(*field);
    // As the renderer builds it: from CellBounds' 16-bit ranges (a few more active cells than the
    // exact float ranges of fromPatches) and with the inactive cells' signs.
    mask = ActiveCellMask(CellBounds(*field), iso);
    std::mt19937 rng(2024);
    std::uniform_real_distribution<double> uni(0, 1);
    std::normal_distribution<double> gauss;
    randomCellRays(*field, mask, iso, rng, gauss, all, &hits, &misses);
    const Vec3 centre{31.5, 31.5, 31.5};
    while (rays.size() < 1024) {
      const Vec3 o = centre + 80.0 * normalize(Vec3{gauss(rng), gauss(rng), gauss(rng)});
      const Vec3 target =
          centre + 20.0 * Vec3{2 * uni(rng) - 1, 2 * uni(rng) - 1, 2 * uni(rng) - 1};
      rays.emplace_back(o, normalize(target - o));
    }
  }
};

// The CT head of the render benchmark's bone surface (vtk-headsq-quarter, iso 1150): Hounsfield-
// like values around 1e3, where the float pass must cope with a large offset. Empty when the data
// set is missing.
struct CtBoneSet {
  double iso = 1150;
  std::vector<CellRay> all;
  CtBoneSet() {
    const std::string path =
        std::string(ISOSPLINE_SHARED_DATA) + "/vtk-headsq-quarter/quarter.nhdr";
    if (!std::filesystem::exists(path)) return;
    auto volume = std::make_shared<const Volume>(loadVolume(path));
    const SplineField field(volume, Reconstruction::BSplineInterp);
    const ActiveCellMask mask(CellBounds(field), iso);
    std::mt19937 rng(2025);
    std::normal_distribution<double> gauss;
    randomCellRays(field, mask, iso, rng, gauss, all, nullptr, nullptr);
  }
};

const CtBoneSet& ctSet() {
  static const CtBoneSet set;
  return set;
}

const MarschnerLobbSet& mlSet() {
  static const MarschnerLobbSet set;
  return set;
}

// The finder to run: the float pass under the CPU's ISA, forced to SSE2 or to the scalar loops,
// or the double path alone (under the CPU's ISA).
enum class Finder { FloatPass, FloatPassSse2, FloatPassScalar, DoubleOnly };

void runCellRays(benchmark::State& state, const std::vector<CellRay>& rays, double iso,
                 Finder finder) {
  const SimdIsa original = floatPassIsa();
  if (finder == Finder::FloatPassSse2) detail::setFloatPassIsa(SimdIsa::Sse2);
  if (finder == Finder::FloatPassScalar) detail::setFloatPassIsa(SimdIsa::Scalar);
  const SimdIsa used = floatPassIsa();
  RootStats stats;
  std::size_t next = 0;
  for (auto _ : state) {
    const CellRay& r = rays[next];
    next = next + 1 == rays.size() ? 0 : next + 1;
    benchmark::DoNotOptimize(
        finder == Finder::DoubleOnly
            ? detail::firstCrossingInCellDoubleOnly(r.bezier, r.cellOrigin, r.o, r.d, r.t0, r.t1,
                                                    iso, stats)
            : firstCrossingInCell(r.bezier, r.cellOrigin, r.o, r.d, r.t0, r.t1, iso, stats));
  }
  detail::setFloatPassIsa(original);
  state.SetItemsProcessed(state.iterations());
  state.SetLabel(std::string(finder == Finder::DoubleOnly ? "double only, " : "float pass, ") +
                 simdIsaName(used));
  const double calls = double(stats.calls);
  state.counters["roots/call"] = double(stats.roots) / calls;
  state.counters["earlyout/call"] = double(stats.earlyOuts) / calls;
  state.counters["floatrej/call"] = double(stats.floatRejects) / calls;
  state.counters["iter/call"] = double(stats.iterations) / calls;
  state.counters["subdiv/call"] = double(stats.subdivisions) / calls;
}

void BM_FirstCrossing_RandomActiveCells(benchmark::State& state) {
  runCellRays(state, mlSet().all, mlSet().iso, Finder(state.range(0)));
}
void BM_FirstCrossing_Hits(benchmark::State& state) {
  runCellRays(state, mlSet().hits, mlSet().iso, Finder(state.range(0)));
}
void BM_FirstCrossing_Misses(benchmark::State& state) {
  runCellRays(state, mlSet().misses, mlSet().iso, Finder(state.range(0)));
}

void BM_FirstCrossing_CtBone(benchmark::State& state) {
  if (ctSet().all.empty()) {
    state.SkipWithError("vtk-headsq-quarter not found under ISOSPLINE_SHARED_DATA");
    return;
  }
  runCellRays(state, ctSet().all, ctSet().iso, Finder(state.range(0)));
}

// The per-cell build of the Embree path on the cells of those rays: isoCellBox's 3 clipping rounds
// (argument 0), then also the cell's shell from the last round's net (1), per cell; and the shell
// test on the rays (iso_cell_shell.h). ML 64^3 unless the argument is >= 2 (the CT head's bone).
// The rays of the ML set, or of the CT head's bone (SkipWithError, and nullptr, without the data).
struct CellRaySet {
  const std::vector<CellRay>* rays;
  double iso;
  const char* label;
};
CellRaySet cellRaySet(benchmark::State& state, bool ct) {
  if (!ct) return {&mlSet().all, mlSet().iso, "ML 64^3"};
  if (ctSet().all.empty()) {
    state.SkipWithError("vtk-headsq-quarter not found under ISOSPLINE_SHARED_DATA");
    return {nullptr, 0, ""};
  }
  return {&ctSet().all, ctSet().iso, "CT bone"};
}

void BM_CellBoxAndShell(benchmark::State& state) {
  const bool shell = state.range(0) % 2 == 1;
  const CellRaySet set = cellRaySet(state, state.range(0) >= 2);
  if (!set.rays) return;
  const auto& rays = *set.rays;
  std::size_t next = 0;
  ClipNet net;
  for (auto _ : state) {
    const CellRay& r = rays[next];
    next = next + 1 == rays.size() ? 0 : next + 1;
    const auto box = isoCellBox(r.bezier, set.iso, 3, &net);
    benchmark::DoNotOptimize(box);
    if (box && shell) benchmark::DoNotOptimize(isoCellShell(r.bezier, set.iso, *box, &net));
  }
  state.SetItemsProcessed(state.iterations());
  state.SetLabel(std::string(set.label) + (shell ? ", box + shell" : ", box"));
}

void BM_ShellTest(benchmark::State& state) {
  const CellRaySet set = cellRaySet(state, state.range(0) == 1);
  if (!set.rays) return;
  const auto& rays = *set.rays;
  const double iso = set.iso;
  std::vector<CellShell> shells;
  for (const CellRay& r : rays) {
    ClipNet net;
    const auto box = isoCellBox(r.bezier, iso, 3, &net);
    shells.push_back(box ? isoCellShell(r.bezier, iso, *box, &net) : CellShell{});
  }
  std::size_t next = 0, misses = 0, tests = 0;
  for (auto _ : state) {
    const CellRay& r = rays[next];
    const bool miss = segmentMissesShell(shells[next], r.o - r.cellOrigin, r.d, r.t0, r.t1);
    benchmark::DoNotOptimize(miss);
    misses += miss, ++tests;
    next = next + 1 == rays.size() ? 0 : next + 1;
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["misses/test"] = double(misses) / double(tests);
  state.SetLabel(set.label);
}

void BM_Traversal_Dda(benchmark::State& state) {
  const auto& set = mlSet();
  TraversalStats stats;
  std::size_t next = 0;
  for (auto _ : state) {
    const auto& [o, d] = set.rays[next];
    next = (next + 1) % set.rays.size();
    benchmark::DoNotOptimize(intersectDda(*set.cells, set.mask, o, d, 0, 1e3, stats));
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["cells/ray"] = double(stats.cellsTested) / double(stats.rays);
}

void runMarch(benchmark::State& state, bool useMask) {
  const auto& set = mlSet();
  TraversalStats stats;
  std::size_t next = 0;
  for (auto _ : state) {
    const auto& [o, d] = set.rays[next];
    next = (next + 1) % set.rays.size();
    benchmark::DoNotOptimize(useMask ? intersectMarch(*set.cells, set.mask, o, d, 0, 1e3, stats)
                                     : intersectMarch(*set.cells, set.iso, o, d, 0, 1e3, stats));
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["samples/ray"] = double(stats.samples) / double(stats.rays);
  state.counters["skipped/ray"] = double(stats.samplesSkipped) / double(stats.rays);
}

void BM_Traversal_March(benchmark::State& state) { runMarch(state, false); }
void BM_Traversal_MarchMasked(benchmark::State& state) { runMarch(state, true); }

}  // namespace

// Argument: a Finder (0 float pass with the CPU's ISA, 1 SSE2, 2 scalar, 3 double only).
BENCHMARK(BM_FirstCrossing_RandomActiveCells)->DenseRange(0, 3);
BENCHMARK(BM_FirstCrossing_Hits)->DenseRange(0, 3);
BENCHMARK(BM_FirstCrossing_Misses)->DenseRange(0, 3);
BENCHMARK(BM_FirstCrossing_CtBone)->DenseRange(0, 3);
BENCHMARK(BM_CellBoxAndShell)->DenseRange(0, 3);
BENCHMARK(BM_ShellTest)->DenseRange(0, 1);
BENCHMARK(BM_Traversal_Dda);
BENCHMARK(BM_Traversal_March);
BENCHMARK(BM_Traversal_MarchMasked);
