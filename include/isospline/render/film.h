// The film: the image a render fills (linear RGBA plus the AOVs of each pixel's first opaque hit),
// and its writing through OpenImageIO: 8-bit sRGB for PNG/JPEG/TIFF, linear float EXR with the AOV
// channels other tools read by name. The film sits below the renderer (pbrt-v4's order).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "isospline/scene/scene_desc.h"

namespace isospline {

// A rectangle of pixels [x0, x1) x [y0, y1); empty when x1 <= x0 or y1 <= y0.
struct PixelWindow {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  bool empty() const { return x1 <= x0 || y1 <= y0; }
  int64_t pixels() const { return empty() ? 0 : int64_t(x1 - x0) * (y1 - y0); }
};

// Linear RGBA plus the AOVs of the first opaque hit of each pixel-centre ray.
struct RenderImage {
  int width = 0, height = 0;
  std::vector<float> rgba;      // 4 per pixel, linear, A = coverage
  std::vector<float> depth;     // world distance, +inf on a miss
  std::vector<float> normal;    // 3 per pixel, world, unit, facing the camera; 0 on a miss
  std::vector<float> position;  // 3 per pixel, world
  std::vector<int32_t> cell;    // 3 per pixel, -1 on a miss
  // Per pixel, 1 when the AOVs are of an opaque hit: filled by brick frames only
  // (FrameOptions::brick), whose layers the compositor merges (render/composite.h); else empty.
  std::vector<uint8_t> aovOpaque;

  // An image of `width` x `height` pixels, every pixel a miss (transparent, depth +inf); without
  // `aovs`, the RGBA only (the AOV arrays empty): a colour-only frame (FrameOptions::aovs).
  static RenderImage blank(int width, int height, bool aovs = true);
};

// Writes PNG/JPEG/TIFF (sRGB 8-bit) or EXR (linear float, with the requested AOV channels named
// `depth normal.x normal.y normal.z position.x position.y position.z cell.i cell.j cell.k`).
void writeRenderImage(const RenderImage& image, const OutputDesc& output);

// Whether writeRenderImage reads the image's AOVs for this output: only EXR stores them.
bool outputNeedsAovs(const OutputDesc& output);

// The PNG file writeRenderImage writes for a `.png` output (8-bit sRGB RGB), as bytes in memory:
// for a front end that serves images (the viewer) instead of writing files.
std::string encodePng(const RenderImage& image);

// IEC 61966-2-1 sRGB transfer function of a linear value (clamped to [0, 1]).
double srgbFromLinear(double linear);
// The 8-bit sRGB code of a linear value, round(255 srgbFromLinear(v)): what PNG/JPEG/TIFF store.
// The reference evaluates it; srgb8FromLinear gives the same byte for every float (tested) by a
// search over per-level thresholds, without a pow per channel.
uint8_t srgb8FromLinearReference(float linear);
uint8_t srgb8FromLinear(float linear);

// The EXR channel names for the requested AOVs, in the fixed order
// R G B A depth normal.x normal.y normal.z position.x position.y position.z cell.i cell.j cell.k;
// an empty request means all AOVs. Throws Error("output.aovs", ...) for an unknown name.
std::vector<std::string> exrChannelNames(const std::vector<std::string>& aovs);

}  // namespace isospline
