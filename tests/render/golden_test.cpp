// Golden-image regression tests: the tiny scenes of tests/golden/scenes/ (64x64) are rendered and
// compared with the reference EXRs in tests/golden/ (linear RGBA) through OpenImageIO. They guard
// against unintended changes of the renderer's output; correctness is tested analytically
// elsewhere. After a reviewed change, scripts/regen_golden.sh rewrites the references.
#include <catch2/catch.hpp>

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "isospline/render/renderer.h"
#include "isospline/scene/scene_io.h"

namespace fs = std::filesystem;

namespace isospline::test {

namespace {

const fs::path kGoldenDir = fs::path(ISOSPLINE_SOURCE_DIR) / "tests" / "golden";

struct Reference {
  int width = 0, height = 0;
  std::vector<float> rgba;
};

// The R, G, B, A channels of an EXR, found by name (AOV channels may follow).
Reference readReference(const fs::path& path) {
  auto in = OIIO::ImageInput::open(path.string());
  REQUIRE(in);
  const OIIO::ImageSpec& spec = in->spec();
  std::vector<float> all(std::size_t(spec.width) * spec.height * spec.nchannels);
  REQUIRE(in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, all.data()));
  Reference ref{spec.width, spec.height, {}};
  int index[4];
  const char* names[4] = {"R", "G", "B", "A"};
  for (int c = 0; c < 4; ++c) {
    index[c] = spec.channelindex(names[c]);
    REQUIRE(index[c] >= 0);
  }
  ref.rgba.resize(std::size_t(spec.width) * spec.height * 4);
  for (std::size_t p = 0; p < std::size_t(spec.width) * spec.height; ++p)
    for (int c = 0; c < 4; ++c) ref.rgba[p * 4 + c] = all[p * spec.nchannels + index[c]];
  return ref;
}

// Tolerances: the mean absolute difference catches overall shifts (shading, exposure), the
// outlier fraction catches local changes, while a few silhouette pixels whose coverage moves by
// a root-finding tolerance are allowed.
constexpr double kMaxMeanAbsDiff = 2e-3;
constexpr double kOutlierDiff = 0.05;
constexpr double kMaxOutlierFraction = 0.005;

struct Difference {
  double meanAbs = 0, maxAbs = 0, outlierFraction = 0;
  bool within() const { return meanAbs <= kMaxMeanAbsDiff && outlierFraction <= kMaxOutlierFraction; }
};

Difference compare(const std::vector<float>& a, const std::vector<float>& b) {
  Difference d;
  std::size_t pixels = a.size() / 4, outliers = 0;
  for (std::size_t p = 0; p < pixels; ++p) {
    double worst = 0;
    for (int c = 0; c < 4; ++c) {
      double diff = std::abs(double(a[p * 4 + c]) - double(b[p * 4 + c]));
      if (!std::isfinite(diff)) diff = 1;  // a NaN in either image is a full difference
      d.meanAbs += diff;
      worst = std::max(worst, diff);
    }
    d.maxAbs = std::max(d.maxAbs, worst);
    if (worst > kOutlierDiff) ++outliers;
  }
  d.meanAbs /= double(a.size());
  d.outlierFraction = double(outliers) / double(pixels);
  return d;
}

RenderImage renderScene(const SceneDesc& scene) {
  Renderer renderer(scene);
  return renderer.render().image;
}

}  // namespace

TEST_CASE("golden images: tiny scenes render as their stored references", "[golden]") {
  int compared = 0;
  for (const auto& entry : fs::directory_iterator(kGoldenDir / "scenes")) {
    if (entry.path().extension() != ".json") continue;
    const std::string name = entry.path().stem().string();
    const fs::path reference = kGoldenDir / (name + ".exr");
    INFO("scene " << entry.path().string() << ", reference " << reference.string()
                  << " (scripts/regen_golden.sh rewrites references after a reviewed change)");
    REQUIRE(fs::exists(reference));
    SceneDesc scene = loadScene(entry.path().string());
    RenderImage image = renderScene(scene);
    Reference ref = readReference(reference);
    REQUIRE(image.width == ref.width);
    REQUIRE(image.height == ref.height);
    Difference d = compare(image.rgba, ref.rgba);
    INFO("mean |diff| " << d.meanAbs << ", max |diff| " << d.maxAbs << ", outlier pixels " << d.outlierFraction);
    CHECK(d.within());
    // The references are not empty frames: something covers a good part of the image.
    double coverage = 0;
    for (std::size_t p = 0; p < ref.rgba.size() / 4; ++p) coverage += ref.rgba[p * 4 + 3];
    CHECK(coverage / double(ref.rgba.size() / 4) > 0.05);
    ++compared;
  }
  CHECK(compared >= 4);
}

TEST_CASE("golden scenes: packets of primary rays give the single-ray image bit for bit", "[golden][packet]") {
  int compared = 0;
  for (const auto& entry : fs::directory_iterator(kGoldenDir / "scenes")) {
    if (entry.path().extension() != ".json") continue;
    INFO("scene " << entry.path().string());
    const SceneDesc scene = loadScene(entry.path().string());
    // 61x37 (not a multiple of the 4x4 blocks or 16x16 tiles): partial blocks at the edges.
    for (const auto& [width, height] : {std::pair{scene.image.width, scene.image.height}, std::pair{61, 37}}) {
      INFO(width << "x" << height);
      Renderer renderer(scene);
      FrameOptions packets, single;
      packets.width = single.width = width;
      packets.height = single.height = height;
      single.packets = false;
      const RenderResult a = renderer.render(packets), b = renderer.render(single);
      CHECK(a.image.rgba == b.image.rgba);
      CHECK(a.image.depth == b.image.depth);
      CHECK(a.image.normal == b.image.normal);
      CHECK(a.image.cell == b.image.cell);
      // Roots accepted on the way may differ: packet traversal visits cells in another order.
      CHECK(a.stats.rays == b.stats.rays);
    }
    ++compared;
  }
  CHECK(compared >= 4);
}

TEST_CASE("golden scenes: a colour-only frame has the full frame's colours and no AOV arrays", "[golden]") {
  int compared = 0;
  for (const auto& entry : fs::directory_iterator(kGoldenDir / "scenes")) {
    if (entry.path().extension() != ".json") continue;
    INFO("scene " << entry.path().string());
    Renderer renderer(loadScene(entry.path().string()));
    FrameOptions colourOnly;
    colourOnly.aovs = false;
    const RenderResult full = renderer.render(), colour = renderer.render(colourOnly);
    CHECK(colour.image.rgba == full.image.rgba);
    CHECK(colour.image.depth.empty());
    CHECK(colour.image.normal.empty());
    CHECK(colour.image.position.empty());
    CHECK(colour.image.cell.empty());
    CHECK_FALSE(full.image.depth.empty());
    ++compared;
  }
  CHECK(compared >= 4);
  OutputDesc png, exr;
  png.path = "a.PNG", exr.path = "a.exr";
  CHECK_FALSE(outputNeedsAovs(png));
  CHECK(outputNeedsAovs(exr));
}

TEST_CASE("golden comparison fails for a visibly different render", "[golden]") {
  // The same scene at a shifted isovalue must not pass as the reference: the tolerance is tight
  // enough to see a change of the surface.
  const fs::path scenePath = kGoldenDir / "scenes" / "sphere_shadow.json";
  SceneDesc scene = loadScene(scenePath.string());
  Reference ref = readReference(kGoldenDir / "sphere_shadow.exr");
  scene.surfaces[0].iso = 0.1;  // radius 0.6 -> 0.5
  CHECK_FALSE(compare(renderScene(scene).rgba, ref.rgba).within());
  scene = loadScene(scenePath.string());
  scene.lights[0].intensity = 0.8;  // a 10% dimmer key light
  CHECK_FALSE(compare(renderScene(scene).rgba, ref.rgba).within());
}

}  // namespace isospline::test
