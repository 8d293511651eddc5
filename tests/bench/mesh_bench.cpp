// Marching cubes on the raw samples of Marschner-Lobb 256^3 (iso 0.5) on 1 and 2 threads
// (the target is <= 0.25 s on 2 threads, the speed of VTK's Flying Edges here: 75-214 ms).
#include <benchmark/benchmark.h>
#include <tbb/task_arena.h>

#include "isospline/volume/generators.h"
#include "isospline/mesh/marching_cubes.h"

namespace {

const isospline::Volume& marschnerLobb256() {
  static const isospline::Volume volume = [] {
    isospline::GeneratorOptions options;
    options.kind = "marschner-lobb";
    options.size = 256;
    return isospline::generateVolume(options);
  }();
  return volume;
}

void BM_MarchingCubesSamples256(benchmark::State& state) {
  const isospline::Volume& volume = marschnerLobb256();
  tbb::task_arena arena(int(state.range(0)));
  std::size_t triangles = 0, vertices = 0;
  for (auto _ : state) {
    arena.execute([&] {
      const isospline::TriangleMesh mesh = isospline::marchingCubesSamples(volume, 0.5);
      triangles = mesh.triangles.size();
      vertices = mesh.vertices.size();
      benchmark::DoNotOptimize(mesh.triangles.data());
    });
  }
  state.counters["triangles"] = double(triangles);
  state.counters["vertices"] = double(vertices);
  state.counters["triangles/s"] = benchmark::Counter(double(triangles), benchmark::Counter::kIsIterationInvariantRate);
  state.counters["vertices/s"] = benchmark::Counter(double(vertices), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_MarchingCubesSamples256)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
