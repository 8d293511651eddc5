// The library API a front end holds (render/renderer.h): frames of any size, cancellation,
// progress, and setScene rebuilding only what a change needs, each checked against a fresh
// Renderer of the same scene (the reference the front ends' "same image as the command line"
// promise rests on).
#include <catch2/catch.hpp>

#include <algorithm>
#include <atomic>
#include <limits>
#include <string>
#include <vector>
#include <cstring>
#include <memory>
#include <thread>

#include "isospline/core/error.h"
#include "isospline/render/renderer.h"
#include "isospline/trace/embree_tracer.h"
#include "isospline/volume/generators.h"
#include "isospline/volume/nrrd.h"
#include "support/temp_dir.h"

namespace isospline::test {

namespace {

SceneDesc torusScene() {
  SceneDesc scene;
  GeneratorOptions g;
  g.kind = "torus";
  g.size = 24;
  scene.volume.generator = g;
  scene.surfaces = {SurfaceDesc{}};
  scene.surfaces[0].iso = 0.0;
  scene.image.width = 48;
  scene.image.height = 32;
  scene.threads = 2;
  return scene;
}

bool samePixels(const RenderImage& a, const RenderImage& b) {
  return a.width == b.width && a.height == b.height && a.rgba == b.rgba && a.cell == b.cell &&
         std::memcmp(a.depth.data(), b.depth.data(), a.depth.size() * sizeof(float)) == 0;
}

}  // namespace

TEST_CASE("a frame of another size equals a render of the scene at that size", "[renderer][api]") {
  SceneDesc scene = torusScene();
  const Renderer renderer(scene);
  FrameOptions frame;
  frame.width = 20;
  frame.height = 36;
  frame.samplesPerPixel = 2;
  const RenderImage resized = renderer.render(frame).image;
  scene.image.width = 20;
  scene.image.height = 36;
  scene.image.samplesPerPixel = 2;
  CHECK(samePixels(resized, Renderer(scene).render().image));
  // and the scene's own size is untouched by the frame
  CHECK(renderer.render().image.width == 48);
}

TEST_CASE("a bad frame size is an error", "[renderer][api]") {
  const Renderer renderer(torusScene());
  FrameOptions frame;
  frame.width = 16;  // height missing
  CHECK_THROWS_AS(renderer.render(frame), Error);
  frame.height = -2;
  CHECK_THROWS_AS(renderer.render(frame), Error);
}

TEST_CASE("a set cancel flag stops the frame", "[renderer][api]") {
  const Renderer renderer(torusScene());
  std::atomic<bool> cancel{true};
  int tilesReported = 0;
  FrameOptions frame;
  frame.cancel = &cancel;
  frame.progress = [&](int, int) { ++tilesReported; };
  CHECK_THROWS_AS(renderer.render(frame), RenderCancelled);
  CHECK(tilesReported == 0);  // set before the first tile: no tile ran
  // Cancelled from the progress callback after the first tile: the remaining tiles are skipped.
  cancel = false;
  int total = 0;
  tilesReported = 0;
  frame.progress = [&](int, int all) {
    ++tilesReported;
    total = all;
    cancel = true;
  };
  CHECK_THROWS_AS(renderer.render(frame), RenderCancelled);
  CHECK(tilesReported >= 1);
  CHECK(tilesReported < total);
  // An unset flag renders the whole frame, identical to a render without one.
  cancel = false;
  frame.progress = {};
  CHECK(samePixels(renderer.render(frame).image, renderer.render().image));
}

TEST_CASE("progress reports every tile once, ending at the total", "[renderer][api]") {
  const Renderer renderer(torusScene());
  int calls = 0, last = 0, total = 0;
  renderer.render([&](int done, int all) {
    ++calls;
    last = std::max(last, done);
    total = all;
  });
  CHECK(total == 3 * 2);  // 48 x 32 in 16 x 16 tiles
  CHECK(calls == total);
  CHECK(last == total);
}

TEST_CASE("concurrent renders of one Renderer give the same image", "[renderer][api]") {
  SceneDesc scene = torusScene();
  scene.threads = 1;
  const Renderer renderer(scene);
  RenderImage a, b;
  std::thread other([&] { a = renderer.render().image; });
  b = renderer.render().image;
  other.join();
  CHECK(samePixels(a, b));
}

TEST_CASE("setScene rebuilds what changed and matches a fresh Renderer", "[renderer][api]") {
  SceneDesc scene = torusScene();
  Renderer renderer(scene);

  SECTION("camera and colour: no rebuild") {
    const double buildBefore = renderer.render().stats.buildSeconds;
    scene.camera.azimuth = 75;
    scene.surfaces[0].color = {0.2, 0.5, 0.9};
    scene.lights[0].intensity = 0.7;
    renderer.setScene(scene);
    const RenderResult after = renderer.render();
    CHECK(after.stats.buildSeconds == buildBefore);  // the build's time is the old build's
    CHECK(samePixels(after.image, Renderer(scene).render().image));
  }
  SECTION("a new isovalue and a second surface") {
    scene.surfaces[0].iso = 0.05;
    SurfaceDesc second;
    second.iso = -0.05;
    second.opacity = 0.5;
    scene.surfaces.push_back(second);
    renderer.setScene(scene);
    const RenderResult after = renderer.render();
    const RenderResult fresh = Renderer(scene).render();
    CHECK(after.stats.activeCells == fresh.stats.activeCells);
    CHECK(samePixels(after.image, fresh.image));
  }
  SECTION("another reconstruction rebuilds the field") {
    scene.volume.reconstruction = Reconstruction::BSplineApprox;
    renderer.setScene(scene);
    CHECK(renderer.field().reconstruction() == Reconstruction::BSplineApprox);
    CHECK(samePixels(renderer.render().image, Renderer(scene).render().image));
  }
  SECTION("another accel swaps the tracer") {
    scene.accel = Accel::Dda;
    renderer.setScene(scene);
    CHECK(samePixels(renderer.render().image, Renderer(scene).render().image));
  }
  SECTION("the volume cannot change") {
    scene.volume.generator->size = 25;
    CHECK_THROWS_AS(renderer.setScene(scene), Error);
    scene = torusScene();
    scene.volume.path = "/elsewhere.nrrd";
    CHECK_THROWS_AS(renderer.setScene(scene), Error);
    // a refused scene leaves the current one in place
    CHECK(renderer.scene().volume.generator->size == 24);
    CHECK_FALSE(renderer.scene().volume.path.has_value());
  }
}

}  // namespace isospline::test

namespace isospline::test {

TEST_CASE("releaseSamples frees the samples and changes no pixel", "[renderer][api]") {
  SceneDesc scene = torusScene();
  RendererOptions release;
  release.releaseSamples = true;
  Renderer keeping(scene);
  Renderer releasing(scene, nullptr, {}, release);
  CHECK(keeping.volume().hasSamples());
  CHECK_FALSE(releasing.volume().hasSamples());
  CHECK(releasing.volume().data() == nullptr);
  CHECK(releasing.volume().dims == keeping.volume().dims);  // the header stays
  CHECK(samePixels(releasing.render(FrameOptions{}).image, keeping.render(FrameOptions{}).image));

  // New isovalues, cameras and colours need only the coefficients.
  scene.surfaces[0].iso = 0.1;
  scene.camera.azimuth += 20;
  keeping.setScene(scene);
  releasing.setScene(scene);
  CHECK(samePixels(releasing.render(FrameOptions{}).image, keeping.render(FrameOptions{}).image));

  // What reads the samples again is refused, and the renderer keeps its scene.
  SceneDesc cd = scene;
  cd.normals = NormalMode::Cd;
  CHECK_THROWS_WITH(releasing.setScene(cd), Catch::Contains("samples") && Catch::Contains("cd"));
  SceneDesc approx = scene;
  approx.volume.reconstruction = Reconstruction::BSplineApprox;
  CHECK_THROWS_WITH(releasing.setScene(approx), Catch::Contains("samples") && Catch::Contains("reconstruction"));
  CHECK(samePixels(releasing.render(FrameOptions{}).image, keeping.render(FrameOptions{}).image));
}

TEST_CASE("releaseSamples keeps the samples where they are still needed", "[renderer][api]") {
  RendererOptions release;
  release.releaseSamples = true;
  SECTION("normals cd read them") {
    SceneDesc scene = torusScene();
    scene.normals = NormalMode::Cd;
    const Renderer renderer(scene, nullptr, {}, release);
    CHECK(renderer.volume().hasSamples());
  }
  SECTION("a volume the caller holds is the caller's") {
    const SceneDesc scene = torusScene();
    const auto volume = std::make_shared<const Volume>(generateVolume(*scene.volume.generator));
    const Renderer renderer(scene, volume, {}, release);
    CHECK(volume->hasSamples());
    CHECK(volume->sampleCount() == std::size_t(volume->voxelCount()));
  }
}

}  // namespace isospline::test

namespace isospline::test {

TEST_CASE("every BVH quality gives the same image", "[renderer][api]") {
  SceneDesc scene = torusScene();
  const RenderImage medium = Renderer(scene).render(FrameOptions{}).image;
  for (BvhQuality q : {BvhQuality::Low, BvhQuality::High}) {
    scene.bvhQuality = q;
    CHECK(samePixels(Renderer(scene).render(FrameOptions{}).image, medium));
  }
}

TEST_CASE("cell box clip rounds: 3 from 16 primary rays per candidate cell, 2 from 8, else 1", "[renderer][api]") {
  CHECK(cellBoxClipRounds(1000, 0) == 1);  // rays unknown
  CHECK(cellBoxClipRounds(1000, 7999) == 1);
  CHECK(cellBoxClipRounds(1000, 8000) == 2);
  CHECK(cellBoxClipRounds(1000, 15999) == 2);
  CHECK(cellBoxClipRounds(1000, 16000) == 3);
  CHECK(cellBoxClipRounds(0, 10) == 2);  // no candidates: counted as one, no division by zero
}

TEST_CASE("auto BVH quality: low from one candidate cell per primary ray, else medium", "[renderer][api]") {
  CHECK(resolveBvhQuality(BvhQuality::Auto, 1000, 1000) == BvhQuality::Low);
  CHECK(resolveBvhQuality(BvhQuality::Auto, 999, 1000) == BvhQuality::Medium);
  CHECK(resolveBvhQuality(BvhQuality::Auto, 0, 0) == BvhQuality::Low);
  for (BvhQuality q : {BvhQuality::Low, BvhQuality::Medium, BvhQuality::High})
    CHECK(resolveBvhQuality(q, 10, 1'000'000) == q);
  // Through the renderer, as the command line asks for it: the torus's candidates against a
  // large and a tiny image; the stats say what was built, the pixels do not change.
  RendererOptions options;
  options.autoBvhQuality = BvhQuality::Auto;
  SceneDesc scene = torusScene();
  scene.image.width = 192;  // 24 k rays against a few thousand candidates
  scene.image.height = 128;
  const RenderResult large = Renderer(scene, nullptr, {}, options).render(FrameOptions{});
  CHECK(large.stats.bvhQuality == BvhQuality::Medium);
  CHECK(large.stats.clippedCellBoxes);
  CHECK(samePixels(large.image, Renderer(scene).render(FrameOptions{}).image));
  // A tiny image: low, and the candidates unclipped (whole cells as boxes): more callbacks, the
  // same pixels, depths and cells as the clipped boxes of an explicit low and of medium.
  scene.image.width = scene.image.height = 12;
  scene.image.samplesPerPixel = 1;
  const RenderResult tiny = Renderer(scene, nullptr, {}, options).render(FrameOptions{});
  CHECK(tiny.stats.bvhQuality == BvhQuality::Low);
  CHECK_FALSE(tiny.stats.clippedCellBoxes);
  for (BvhQuality q : {BvhQuality::Low, BvhQuality::Medium}) {
    SceneDesc explicitScene = scene;
    explicitScene.bvhQuality = q;
    const RenderResult clipped = Renderer(explicitScene, nullptr, {}, options).render(FrameOptions{});
    CHECK(clipped.stats.clippedCellBoxes);  // only auto drops the clip
    CHECK(samePixels(tiny.image, clipped.image));
    CHECK(tiny.image.depth == clipped.image.depth);
    CHECK(tiny.image.cell == clipped.image.cell);
    CHECK(tiny.stats.activeCells >= clipped.stats.activeCells);  // every candidate is kept
    CHECK(tiny.stats.callbacks >= clipped.stats.callbacks);
  }
  scene.bvhQuality = BvhQuality::High;  // the scene's own choice wins
  CHECK(Renderer(scene, nullptr, {}, options).render(FrameOptions{}).stats.bvhQuality == BvhQuality::High);
}

}  // namespace isospline::test

namespace isospline::test {

TEST_CASE("one sample at a time: the samples' mean is the full frame", "[renderer][api]") {
  SceneDesc scene = torusScene();
  scene.image.samplesPerPixel = 3;
  scene.ambientOcclusion.samples = 2;  // the per-sample random numbers must be the same too
  scene.ambientOcclusion.radius = 0.3;
  const Renderer renderer(scene);
  const RenderImage full = renderer.render().image;
  std::vector<double> sum(full.rgba.size(), 0.0);
  RenderImage first;
  for (int s = 0; s < 3; ++s) {
    FrameOptions frame;
    frame.onlySample = s;
    RenderImage one = renderer.render(frame).image;
    for (std::size_t i = 0; i < sum.size(); ++i) sum[i] += one.rgba[i];
    if (s == 0) first = std::move(one);
  }
  for (std::size_t i = 0; i < sum.size(); ++i) REQUIRE(sum[i] / 3 == Approx(full.rgba[i]).margin(1e-6));
  CHECK(first.depth == full.depth);  // sample 0 carries the pixel-centre AOVs
  CHECK(first.cell == full.cell);
  FrameOptions bad;
  bad.onlySample = 3;
  CHECK_THROWS_AS(renderer.render(bad), Error);
}

}  // namespace isospline::test

namespace isospline::test {

TEST_CASE("a handed-over volume's samples are released only when the renderer holds the only reference",
          "[renderer][api]") {
  RendererOptions release;
  release.releaseSamples = true;
  const SceneDesc scene = torusScene();
  const RenderImage reference = Renderer(scene).render(FrameOptions{}).image;
  {
    auto volume = std::make_shared<Volume>(generateVolume(*scene.volume.generator));
    const auto renderer = Renderer::overHandedVolume(scene, std::move(volume), release);
    CHECK_FALSE(renderer->volume().hasSamples());
    CHECK(samePixels(renderer->render(FrameOptions{}).image, reference));
  }
  {
    auto volume = std::make_shared<Volume>(generateVolume(*scene.volume.generator));
    const auto renderer = Renderer::overHandedVolume(scene, volume, release);  // the caller keeps a reference
    CHECK(volume->hasSamples());
  }
}

}  // namespace isospline::test

namespace isospline::test {

TEST_CASE("bvh_quality auto is the front end's choice, and low builds a smaller BVH", "[renderer][api]") {
  SceneDesc scene = torusScene();
  scene.volume.generator->size = 48;
  REQUIRE(scene.bvhQuality == BvhQuality::Auto);
  RendererOptions low;
  low.autoBvhQuality = BvhQuality::Low;
  const Renderer asLow(scene, nullptr, {}, low);
  const Renderer asDefault(scene);  // auto: medium
  scene.bvhQuality = BvhQuality::Medium;
  const Renderer medium(scene, nullptr, {}, low);  // an explicit quality wins over the front end's
  const RenderResult a = asLow.render(FrameOptions{}), b = asDefault.render(FrameOptions{}), c = medium.render(FrameOptions{});
  CHECK(samePixels(a.image, b.image));
  CHECK(b.stats.bvhBytes == c.stats.bvhBytes);
  CHECK(a.stats.bvhBytes < b.stats.bvhBytes);
}

}  // namespace isospline::test

namespace isospline::test {

TEST_CASE("a raw-readable file is read and prefiltered in one pass: same pixels, NaN refused", "[renderer][api]") {
  TempDir dir;
  SceneDesc scene = torusScene();
  Volume torus = generateVolume(*scene.volume.generator);
  torus.sourceType = VoxelType::Float32;
  const std::string path = dir.file("torus.nrrd");
  writeNrrd(torus, path, false);  // raw encoding: readable by offset
  scene.volume.generator.reset();
  scene.volume.path = path;
  RendererOptions release;
  release.releaseSamples = true;
  std::vector<std::string> stages;
  const Renderer fused(scene, nullptr, [&](const std::string& stage) { stages.push_back(stage); }, release);
  const Renderer whole(scene);  // keeps its samples: the ordinary read
  CHECK(std::find(stages.begin(), stages.end(), "reading and prefiltering") != stages.end());
  CHECK(std::find(stages.begin(), stages.end(), "loading the volume") == stages.end());
  CHECK_FALSE(fused.volume().hasSamples());
  CHECK(whole.volume().hasSamples());
  CHECK(fused.volume().dims == whole.volume().dims);
  CHECK(samePixels(fused.render(FrameOptions{}).image, whole.render(FrameOptions{}).image));
  const auto a = fused.field().paddedCoefficients(), b = whole.field().paddedCoefficients();
  REQUIRE(a.size() == b.size());
  CHECK(std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0);

  // A NaN sample is the same error as the whole-volume read's, naming the file and the count.
  torus.at(3, 4, 5) = std::numeric_limits<float>::quiet_NaN();
  torus.at(7, 1, 20) = std::numeric_limits<float>::quiet_NaN();
  writeNrrd(torus, path, false);
  CHECK_THROWS_WITH(Renderer(scene, nullptr, {}, release),
                    Catch::Contains(path) && Catch::Contains("2 samples are NaN or Inf"));
  CHECK_THROWS_WITH(Renderer(scene), Catch::Contains(path) && Catch::Contains("2 samples are NaN or Inf"));
  // allow_nonfinite needs the whole volume: the ordinary read, which replaces them.
  scene.volume.load.allowNonfinite = true;
  const Renderer replaced(scene, nullptr, {}, release);
  CHECK_FALSE(replaced.volume().hasSamples());
}

}  // namespace isospline::test
