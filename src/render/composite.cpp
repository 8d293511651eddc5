#include "isospline/render/composite.h"

#include "isospline/core/check.h"
#include "isospline/render/camera.h"

namespace isospline {

void compositeOver(RenderImage& front, const RenderImage& back, std::size_t begin, std::size_t end) {
  CHECK(front.width == back.width && front.height == back.height);
  const bool aovs = !front.depth.empty() && !back.depth.empty();
  CHECK(!aovs || (front.aovOpaque.size() == front.depth.size() && back.aovOpaque.size() == back.depth.size()));
  for (std::size_t p = begin; p < end; ++p) {
    // Double for the sum, as the renderer does, then one rounding: a pixel one layer covers fully
    // (a_f = 1) or not at all (rgb_f = a_f = 0) keeps that layer's exact value.
    const double transmitted = 1.0 - double(front.rgba[4 * p + 3]);
    for (int k = 0; k < 4; ++k)
      front.rgba[4 * p + k] = float(double(front.rgba[4 * p + k]) + transmitted * double(back.rgba[4 * p + k]));
    if (!aovs) continue;
    const bool frontHit = front.cell[3 * p] >= 0, backHit = back.cell[3 * p] >= 0;
    const bool takeBack = !front.aovOpaque[p] && (back.aovOpaque[p] || (!frontHit && backHit));
    if (!takeBack) continue;
    front.aovOpaque[p] = back.aovOpaque[p];
    front.depth[p] = back.depth[p];
    for (int k = 0; k < 3; ++k) {
      front.normal[3 * p + k] = back.normal[3 * p + k];
      front.position[3 * p + k] = back.position[3 * p + k];
      front.cell[3 * p + k] = back.cell[3 * p + k];
    }
  }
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
