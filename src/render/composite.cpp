#include "isospline/render/composite.h"

#include <algorithm>
#include <cmath>

#include "isospline/core/check.h"
#include "isospline/render/camera.h"

namespace isospline {

namespace {

// out = front over back for pixel p; `out` is front or back.
inline void overPixel(const RenderImage& front, const RenderImage& back, RenderImage& out, std::size_t p, bool aovs) {
  // Double for the sum, as the renderer does, then one rounding: a pixel one layer covers fully
  // (a_f = 1) or not at all (rgb_f = a_f = 0) keeps that layer's exact value.
  const double transmitted = 1.0 - double(front.rgba[4 * p + 3]);
  for (int k = 0; k < 4; ++k)
    out.rgba[4 * p + k] = float(double(front.rgba[4 * p + k]) + transmitted * double(back.rgba[4 * p + k]));
  if (!aovs) return;
  const bool frontHit = front.cell[3 * p] >= 0, backHit = back.cell[3 * p] >= 0;
  const bool takeBack = !front.aovOpaque[p] && (back.aovOpaque[p] || (!frontHit && backHit));
  const RenderImage& from = takeBack ? back : front;
  if (&from == &out) return;
  out.aovOpaque[p] = from.aovOpaque[p];
  out.depth[p] = from.depth[p];
  for (int k = 0; k < 3; ++k) {
    out.normal[3 * p + k] = from.normal[3 * p + k];
    out.position[3 * p + k] = from.position[3 * p + k];
    out.cell[3 * p + k] = from.cell[3 * p + k];
  }
}

bool compositesAovs(const RenderImage& a, const RenderImage& b) {
  CHECK(a.width == b.width && a.height == b.height);
  const bool aovs = !a.depth.empty() && !b.depth.empty();
  CHECK(!aovs || (a.aovOpaque.size() == a.depth.size() && b.aovOpaque.size() == b.depth.size()));
  return aovs;
}

}  // namespace

void compositeUnder(RenderImage& back, const RenderImage& front, std::size_t begin, std::size_t end) {
  const bool aovs = compositesAovs(front, back);
  for (std::size_t p = begin; p < end; ++p) overPixel(front, back, back, p, aovs);
}

PixelWindow unionOf(const PixelWindow& a, const PixelWindow& b) {
  if (a.empty()) return b;
  if (b.empty()) return a;
  return {std::min(a.x0, b.x0), std::min(a.y0, b.y0), std::max(a.x1, b.x1), std::max(a.y1, b.y1)};
}

PixelWindow brickPixelWindow(const SceneDesc& scene, int width, int height, const Volume& whole, const CellBox& brick) {
  const Camera camera(scene.camera, width, height, whole.worldBounds());
  const Affine worldFromIndex = whole.worldFromIndex();
  const PixelWindow frame{0, 0, width, height};
  double lo[2] = {1e300, 1e300}, hi[2] = {-1e300, -1e300};
  for (int c = 0; c < 8; ++c) {
    const Vec3 corner{double((c & 1) ? brick.hi[0] : brick.lo[0]), double((c & 2) ? brick.hi[1] : brick.lo[1]),
                      double((c & 4) ? brick.hi[2] : brick.lo[2])};
    const auto at = camera.project(worldFromIndex.point(corner));
    if (!at) return frame;  // the eye is level with or inside the brick: every pixel may see it
    lo[0] = std::min(lo[0], at->first), hi[0] = std::max(hi[0], at->first);
    lo[1] = std::min(lo[1], at->second), hi[1] = std::max(hi[1], at->second);
  }
  // A pixel x holds samples in [x, x + 1); one more pixel each side absorbs rounding.
  auto clampTo = [](double v, int n) { return int(std::clamp(v, 0.0, double(n))); };
  PixelWindow w{clampTo(std::floor(lo[0]) - 1, width), clampTo(std::floor(lo[1]) - 1, height),
                clampTo(std::ceil(hi[0]) + 1, width), clampTo(std::ceil(hi[1]) + 1, height)};
  if (w.empty()) w = PixelWindow{};  // off screen: nothing to trace
  return w;
}

void compositeOver(RenderImage& front, const RenderImage& back, std::size_t begin, std::size_t end) {
  const bool aovs = compositesAovs(front, back);
  for (std::size_t p = begin; p < end; ++p) overPixel(front, back, front, p, aovs);
}

void compositeOver(RenderImage& front, const RenderImage& back) {
  compositeOver(front, back, 0, std::size_t(front.width) * std::size_t(front.height));
}

void compositeBackground(RenderImage& image, const Vec3& background) {
  const std::size_t pixels = std::size_t(image.width) * std::size_t(image.height);
  for (std::size_t p = 0; p < pixels; ++p) {
    const double transmitted = 1.0 - double(image.rgba[4 * p + 3]);
    for (int k = 0; k < 3; ++k)
      image.rgba[4 * p + k] = float(double(image.rgba[4 * p + k]) + background[k] * transmitted);
  }
}

BrickFrame brickFrame(const Volume& whole, const CellBox& brick, const SampleBox& samples) {
  BrickFrame frame;
  for (int a = 0; a < 3; ++a) {
    frame.ownedIndexBox[0][a] = double(brick.lo[a] - samples.lo[a]);
    frame.ownedIndexBox[1][a] = double(brick.hi[a] - samples.lo[a]);
    frame.cellOffset[static_cast<std::size_t>(a)] = samples.lo[a];
  }
  frame.cameraWorldBox = whole.worldBounds();
  return frame;
}

IndexViewer indexViewer(const SceneDesc& scene, int width, int height, const Volume& whole) {
  const Camera camera(scene.camera, width, height, whole.worldBounds());
  const Affine indexFromWorld = whole.indexFromWorld();
  IndexViewer viewer;
  viewer.orthographic = camera.orthographic();
  viewer.eye = indexFromWorld.point(camera.eye());
  viewer.direction = indexFromWorld.vector(camera.forward());
  return viewer;
}

}  // namespace isospline
