// Reconstruction core speed: value+gradient evaluations per second on one core, the
// interpolation prefilter in voxels per second (256^3 and 512^3, 1 and 2 threads), and the
// per-cell Bezier bounds. Run briefly, e.g.
//   build/tests/isospline_bench --benchmark_filter='Spline|Prefilter|CellBounds' --benchmark_min_time=0.2
#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include <cstring>
#include <memory>
#include <random>
#include <vector>

#include "isospline/field/cell_bounds.h"
#include "isospline/volume/generators.h"
#include "isospline/field/prefilter.h"
#include "isospline/field/bezier_patch.h"
#include "isospline/field/spline_field.h"

using namespace isospline;

namespace {

std::shared_ptr<Volume> marschnerLobb(int64_t n) {
  GeneratorOptions options;
  options.kind = "marschner-lobb";
  options.size = n;
  return std::make_shared<Volume>(generateVolume(options));
}

std::vector<Vec3> randomPoints(int64_t n, std::size_t count) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(0.0, double(n - 1));
  std::vector<Vec3> points(count);
  for (Vec3& p : points) p = {u(rng), u(rng), u(rng)};
  return points;
}

// Single-threaded evaluations at random points of a 128^3 field (8 MB of coefficients: mostly
// cache misses, as in a renderer). range(0): reconstruction, range(1): 1 = with Hessian.
void BM_SplineValueGradient(benchmark::State& state) {
  static const auto volume = marschnerLobb(128);
  const auto reconstruction = static_cast<Reconstruction>(state.range(0));
  const bool hessian = state.range(1) != 0;
  const SplineField field(volume, reconstruction);
  const std::vector<Vec3> points = randomPoints(128, 1 << 16);
  std::size_t q = 0;
  double sink = 0;
  for (auto _ : state) {
    const FieldSample s = field.sample(points[q], hessian);
    sink += s.value + s.gradient.x;
    q = (q + 1) & (points.size() - 1);
  }
  benchmark::DoNotOptimize(sink);
  state.SetItemsProcessed(state.iterations());
  state.SetLabel(std::string(reconstructionName(reconstruction)) + (hessian ? "+hessian" : ""));
}
BENCHMARK(BM_SplineValueGradient)
    ->Args({int(Reconstruction::BSplineInterp), 0})
    ->Args({int(Reconstruction::BSplineInterp), 1})
    ->Args({int(Reconstruction::Trilinear), 0});

// Coherent evaluation: consecutive points along a ray-like line (what root finding in one cell
// does), so the 64 taps stay in cache.
void BM_SplineValueGradientCoherent(benchmark::State& state) {
  static const auto volume = marschnerLobb(128);
  const SplineField field(volume, Reconstruction::BSplineInterp);
  Vec3 p{10.3, 20.7, 30.1};
  const Vec3 step{0.011, 0.007, 0.013};
  double sink = 0;
  int64_t q = 0;
  for (auto _ : state) {
    const FieldSample s = field.sample(p);
    sink += s.value + s.gradient.y;
    p += step;
    if (++q == 8000) p = {10.3, 20.7, 30.1}, q = 0;
  }
  benchmark::DoNotOptimize(sink);
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_SplineValueGradientCoherent);

// 64 cells' Bezier patches of Marschner-Lobb 128^3 (interpolation spline), for the gradient
// benchmarks below.
const std::vector<std::array<float, 64>>& gradientBenchPatches() {
  static const std::vector<std::array<float, 64>> patches = [] {
    const SplineField field(marschnerLobb(128), Reconstruction::BSplineInterp);
    std::vector<std::array<float, 64>> cells;
    for (int64_t c = 0; c < 64; ++c) cells.push_back(field.cellBezier(10 + c, 20 + c / 2, 30 + c / 3));
    return cells;
  }();
  return patches;
}

// The shading normal's gradient from a cell's Bezier patch (field/bezier_patch.h), the patch in
// cache as after the root finding: compare BM_SplineValueGradient(Coherent), the B-spline taps.
void BM_BezierPatchGradient(benchmark::State& state) {
  const std::vector<std::array<float, 64>>& patches = gradientBenchPatches();
  const std::vector<Vec3> points = randomPoints(2, 1 << 12);  // in [0, 1]^3
  std::size_t q = 0;
  double sink = 0;
  for (auto _ : state) {
    const FieldSample s = bezierPatchSample(patches[q & 63], points[q]);
    sink += s.value + s.gradient.x;
    q = (q + 1) & (points.size() - 1);
  }
  benchmark::DoNotOptimize(sink);
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_BezierPatchGradient);

// bezierPatchGradients: range(0) points of one patch side by side; items are points.
void BM_BezierPatchGradients(benchmark::State& state) {
  const std::vector<std::array<float, 64>>& patches = gradientBenchPatches();
  const std::vector<Vec3> points = randomPoints(2, 1 << 12);  // in [0, 1]^3
  const int count = int(state.range(0));
  double x[16], y[16], z[16], gx[16], gy[16], gz[16];
  std::size_t q = 0;
  double sink = 0;
  for (auto _ : state) {
    for (int i = 0; i < count; ++i) {
      const Vec3& p = points[(q + std::size_t(i)) & (points.size() - 1)];
      x[i] = p.x, y[i] = p.y, z[i] = p.z;
    }
    if (!bezierPatchGradients(patches[q & 63], count, x, y, z, gx, gy, gz)) {
      state.SkipWithError("no AVX-512");
      break;
    }
    sink += gx[0] + gz[count - 1];
    q = (q + std::size_t(count)) & (points.size() - 1);
  }
  benchmark::DoNotOptimize(sink);
  state.SetItemsProcessed(state.iterations() * count);
}
BENCHMARK(BM_BezierPatchGradients)->Arg(1)->Arg(8)->Arg(16);

// Prefilter of an N^3 float volume in place; range(0) = N, range(1) = threads.
void BM_Prefilter(benchmark::State& state) {
  const int64_t n = state.range(0);
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, std::size_t(state.range(1)));
  std::vector<float> original(std::size_t(n * n * n));
  std::mt19937 rng(2);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (float& v : original) v = u(rng);
  std::vector<float> data = original;
  for (auto _ : state) {
    state.PauseTiming();
    std::memcpy(data.data(), original.data(), data.size() * sizeof(float));  // repeated filtering would grow
    state.ResumeTiming();
    prefilterVolume(data.data(), {n, n, n}, Boundary::Mirror);
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * n * n * n);
  state.counters["threads"] = double(state.range(1));
}
BENCHMARK(BM_Prefilter)->Args({256, 1})->Args({256, 2})->Args({512, 1})->Args({512, 2})
    ->Unit(benchmark::kMillisecond)->UseRealTime();

// Per-cell Bezier bounds of an N^3 interpolation spline; range(0) = N.
void BM_CellBounds(benchmark::State& state) {
  const int64_t n = state.range(0);
  const auto volume = marschnerLobb(n);
  const SplineField field(volume, Reconstruction::BSplineInterp);
  for (auto _ : state) {
    CellBounds bounds(field);
    benchmark::DoNotOptimize(bounds.cellCount());
  }
  state.SetItemsProcessed(state.iterations() * (n - 1) * (n - 1) * (n - 1));
}
BENCHMARK(BM_CellBounds)->Arg(128)->Arg(256)->Unit(benchmark::kMillisecond)->UseRealTime();

// The exact per-cell bounds of the macrocells an isovalue reaches (CellBounds::computeMacrocell),
// which a first image pays for every candidate macrocell: a fresh CellBounds per iteration.
void BM_PerCellBounds(benchmark::State& state) {
  static const auto volume = marschnerLobb(128);
  static const SplineField field(volume, Reconstruction::BSplineInterp);
  uint64_t computed = 0;
  for (auto _ : state) {
    state.PauseTiming();
    auto bounds = std::make_unique<CellBounds>(field);
    state.ResumeTiming();
    CellSelectionStats stats;
    benchmark::DoNotOptimize(bounds->activeCells(0.5, &stats).size());
    computed = stats.computedMacrocells;
    state.PauseTiming();
    bounds.reset();
    state.ResumeTiming();
  }
  state.counters["macrocells"] = double(computed);
  state.SetItemsProcessed(state.iterations() * int64_t(computed) * CellBounds::kMacrocellCells *
                          CellBounds::kMacrocellCells * CellBounds::kMacrocellCells);
}
BENCHMARK(BM_PerCellBounds)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_ActiveCells(benchmark::State& state) {
  static const auto volume = marschnerLobb(256);
  static const SplineField field(volume, Reconstruction::BSplineInterp);
  static const CellBounds bounds(field);
  std::size_t active = 0;
  for (auto _ : state) active = bounds.activeCells(0.5).size();
  state.counters["active"] = double(active);
  state.SetItemsProcessed(state.iterations() * int64_t(bounds.cellCount()));
}
BENCHMARK(BM_ActiveCells)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
