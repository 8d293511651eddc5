// Renderer throughput: Marschner-Lobb 256^3 (iso 0.5) and the engine CT
// (iso 90), 1024x1024, primary rays with Blinn-Phong shading and a headlight, on 1 and 2 threads;
// a sphere for callbacks per ray. Counters: rays/s, callbacks/ray, roots/ray, root iterations per
// callback, build seconds, active cells, BVH bytes per active cell.
//   build/tests/isospline_bench --benchmark_filter=Render --benchmark_min_time=0.1
#include <benchmark/benchmark.h>

#include <sys/resource.h>

#include <filesystem>
#include <memory>
#include <string>

#include "isospline/volume/itk/itk_reader.h"
#include "isospline/render/renderer.h"

using namespace isospline;

namespace {

enum SceneId { kMarschnerLobb256 = 0, kEngine = 1, kSphere = 2 };

std::optional<SceneDesc> benchScene(int id, int threads) {
  SceneDesc scene;
  scene.surfaces = {SurfaceDesc{}};
  scene.camera.type = CameraType::Auto;
  scene.camera.azimuth = 30;
  scene.camera.elevation = 25;
  scene.image.width = scene.image.height = 1024;
  scene.threads = threads;
  GeneratorOptions g;
  switch (id) {
    case kMarschnerLobb256:
      g.kind = "marschner-lobb";
      g.size = 256;
      scene.volume.generator = g;
      scene.surfaces[0].iso = 0.5;
      scene.camera.zoom = 1.5;  // the surface fills most of the view
      break;
    case kEngine: {
      registerItkReaders();  // NIfTI goes through ITK (isospline_itk)
      const std::string path = std::string(ISOSPLINE_SHARED_DATA) + "/scivis-engine/engine.nii.gz";
      if (!std::filesystem::exists(path)) return std::nullopt;
      scene.volume.path = path;
      scene.surfaces[0].iso = 90;
      scene.camera.zoom = 1.3;
      break;
    }
    default:
      g.kind = "sphere";
      g.size = 128;
      scene.volume.generator = g;
      scene.surfaces[0].iso = 0.0;
      scene.camera.zoom = 2.5;  // the sphere (R 0.6 in [-1,1]^3) fills the view: most rays hit
      break;
  }
  return scene;
}

// User + system CPU seconds of the whole process (all threads): the machine is shared, so wall
// time overstates the cost; rays per CPU second x threads is what an idle machine would give.
double processCpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return double(u.ru_utime.tv_sec + u.ru_stime.tv_sec) + 1e-6 * double(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

void BM_Render(benchmark::State& state) {
  const int id = int(state.range(0)), threads = int(state.range(1));
  const auto scene = benchScene(id, threads);
  if (!scene) {
    state.SkipWithError("engine CT not found under ISOSPLINE_SHARED_DATA");
    return;
  }
  Renderer renderer(*scene);
  RenderStats last;
  uint64_t rays = 0;
  double seconds = 0, cpu = 0;
  for (auto _ : state) {
    const double cpu0 = processCpuSeconds();
    const RenderResult result = renderer.render();
    cpu += processCpuSeconds() - cpu0;
    benchmark::DoNotOptimize(result.image.rgba.data());
    last = result.stats;
    rays += result.stats.rays;
    seconds += result.stats.renderSeconds;
  }
  state.counters["Mrays/s"] = seconds > 0 ? double(rays) / seconds * 1e-6 : 0;
  state.counters["Mrays/cpu_s"] = cpu > 0 ? double(rays) / cpu * 1e-6 : 0;
  state.counters["callbacks/hit"] = double(last.callbacks) / double(std::max<uint64_t>(last.roots, 1));
  state.counters["callbacks/ray"] = double(last.callbacks) / double(std::max<uint64_t>(last.rays, 1));
  state.counters["roots/ray"] = double(last.roots) / double(std::max<uint64_t>(last.rays, 1));
  state.counters["iters/callback"] = double(last.rootIterations) / double(std::max<uint64_t>(last.callbacks, 1));
  state.counters["build_s"] = last.buildSeconds;
  state.counters["active_cells"] = double(last.activeCells);
  state.counters["BVH_B/cell"] = double(last.bvhBytes) / double(std::max<uint64_t>(last.activeCells, 1));
  state.counters["peak_RSS_MB"] = double(last.peakRssBytes) / (1 << 20);
}

// (scene, threads); names: 0 Marschner-Lobb 256^3, 1 engine CT, 2 sphere 128^3.
BENCHMARK(BM_Render)
    ->ArgNames({"scene", "threads"})
    ->Args({kMarschnerLobb256, 1})
    ->Args({kMarschnerLobb256, 2})
    ->Args({kEngine, 1})
    ->Args({kEngine, 2})
    ->Args({kSphere, 2})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(1);

}  // namespace
