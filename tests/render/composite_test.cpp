// The distributed frame without MPI: bricks rendered one after another in this process, each with
// its ghosts and the owned-box frame, composited front to back along the split and given the
// background once, against one renderer of the whole volume (the MPI front end does the same with
// one brick per rank; tests/mpi runs it).
#include <catch2/catch.hpp>

#include <cmath>
#include <memory>

#include "isospline/field/prefilter.h"
#include "isospline/render/composite.h"
#include "isospline/render/renderer.h"
#include "isospline/scene/scene_volume.h"
#include "isospline/volume/bricks.h"
#include "isospline/volume/volume_region.h"
#include "support/render_test_util.h"

namespace isospline::test {

namespace {

RenderImage renderInBricks(const SceneDesc& scene, const std::shared_ptr<Volume>& whole, int count) {
  const BrickLayout layout = splitIntoBricks(whole->dims, count);
  std::vector<RenderImage> layers;
  for (const CellBox& brick : layout.bricks) {
    const SampleBox box = ghostedSamples(brick, whole->dims, kBrickGhostSamples);
    const Renderer renderer(scene, std::make_shared<Volume>(cropVolume(*whole, box)));
    FrameOptions frame;
    frame.brick = brickFrame(*whole, brick, box);
    const RenderImage full = renderer.render(frame).image;
    // Only the pixels of the brick's window trace rays: the same layer, every covered pixel inside.
    const PixelWindow window = brickPixelWindow(scene, scene.image.width, scene.image.height, *whole, brick);
    frame.brick->window = window;
    layers.push_back(renderer.render(frame).image);
    CHECK(layers.back().rgba == full.rgba);
    CHECK(window.pixels() < int64_t(scene.image.width) * scene.image.height);
  }
  const IndexViewer viewer = indexViewer(scene, scene.image.width, scene.image.height, *whole);
  const std::vector<int> order = visibilityOrder(layout, viewer);
  RenderImage image = layers[std::size_t(order[0])];
  for (std::size_t i = 1; i < order.size(); ++i) compositeOver(image, layers[std::size_t(order[i])]);
  compositeBackground(image, scene.background);
  return image;
}

struct Difference {
  double maxColour = 0;   // largest |a - b| of a linear RGBA channel
  double bitIdentical = 0;  // fraction of pixels whose four channels are the same floats
  double depthMismatch = 0;  // fraction of pixels whose hit/miss differs
};

Difference compare(const RenderImage& a, const RenderImage& b) {
  Difference d;
  const std::size_t pixels = std::size_t(a.width) * a.height;
  std::size_t same = 0, mismatch = 0;
  for (std::size_t p = 0; p < pixels; ++p) {
    bool identical = true;
    for (int k = 0; k < 4; ++k) {
      d.maxColour = std::max(d.maxColour, double(std::abs(a.rgba[4 * p + k] - b.rgba[4 * p + k])));
      identical &= a.rgba[4 * p + k] == b.rgba[4 * p + k];
    }
    same += identical;
    mismatch += std::isinf(a.depth[p]) != std::isinf(b.depth[p]);
  }
  d.bitIdentical = double(same) / double(pixels);
  d.depthMismatch = double(mismatch) / double(pixels);
  return d;
}

}  // namespace

TEST_CASE("bricks composited front to back give the single-node image", "[composite][bricks]") {
  SECTION("an opaque sphere crossing every brick, perspective") {
    SceneDesc scene = sphereScene(48, 96);
    scene.camera.type = CameraType::Perspective;
    scene.camera.eye = {1.5, -3.5, 2.0};
    scene.camera.fov = 30;
    auto whole = loadSceneVolume(scene);
    const RenderImage single = Renderer(scene, whole).render().image;
    for (int count : {2, 4, 5, 8}) {
      const Difference d = compare(single, renderInBricks(scene, whole, count));
      INFO(count << " bricks: max " << d.maxColour << ", identical " << d.bitIdentical);
      CHECK(d.maxColour <= 1.0 / 255);
      CHECK(d.bitIdentical >= 0.97);
      CHECK(d.depthMismatch <= 0.002);
    }
  }
  SECTION("translucent shells over an opaque core, orthographic") {
    SceneDesc scene = sphereScene(40, 80);
    scene.surfaces = {SurfaceDesc{}, SurfaceDesc{}};
    scene.surfaces[0].iso = 0.0;  // radius 0.6
    scene.surfaces[0].opacity = 0.4;
    scene.surfaces[0].color = {0.9, 0.5, 0.3};
    scene.surfaces[1].iso = 0.3;  // radius 0.3, opaque
    auto whole = loadSceneVolume(scene);
    const RenderImage single = Renderer(scene, whole).render().image;
    for (int count : {2, 4}) {
      const Difference d = compare(single, renderInBricks(scene, whole, count));
      INFO(count << " bricks: max " << d.maxColour << ", identical " << d.bitIdentical);
      CHECK(d.maxColour <= 1.0 / 255);
    }
  }
}

TEST_CASE("over: premultiplied colour and the first opaque hit's AOVs", "[composite]") {
  RenderImage front = RenderImage::blank(3, 1), back = RenderImage::blank(3, 1);
  front.aovOpaque.assign(3, 0);
  back.aovOpaque.assign(3, 0);
  // Pixel 0: front translucent hit (a = 0.4), back opaque hit.
  for (int k = 0; k < 3; ++k) front.rgba[k] = 0.2f, back.rgba[k] = 0.5f;
  front.rgba[3] = 0.4f, back.rgba[3] = 1.0f;
  front.depth[0] = 1, front.cell[0] = 1, back.depth[0] = 2, back.cell[0] = 2, back.aovOpaque[0] = 1;
  // Pixel 1: front opaque, back something: front kept exactly.
  for (int k = 0; k < 4; ++k) front.rgba[4 + k] = 0.3f, back.rgba[4 + k] = 0.9f;
  front.rgba[7] = 1.0f;
  front.depth[1] = 3, front.cell[3] = 3, front.aovOpaque[1] = 1, back.depth[1] = 4, back.cell[3] = 4;
  // Pixel 2: front misses, back translucent hit.
  back.rgba[8] = 0.1f, back.rgba[11] = 0.5f, back.depth[2] = 5, back.cell[6] = 5;
  compositeOver(front, back);
  CHECK(front.rgba[0] == Approx(0.2 + 0.6 * 0.5));
  CHECK(front.rgba[3] == Approx(1.0));
  CHECK(front.depth[0] == 2);  // the first opaque hit
  CHECK(front.aovOpaque[0] == 1);
  CHECK(front.rgba[4] == 0.3f);
  CHECK(front.depth[1] == 3);
  CHECK(front.rgba[8] == 0.1f);
  CHECK(front.depth[2] == 5);
  CHECK(front.cell[6] == 5);
  compositeBackground(front, {1, 1, 1});
  CHECK(front.rgba[8] == Approx(0.1 + 0.5));
  CHECK(front.rgba[4] == 0.3f);
}

}  // namespace isospline::test
