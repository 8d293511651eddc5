// Compositing the layers of a distributed frame (docs/mpi.md): each brick renders premultiplied
// RGBA over nothing plus its AOVs (FrameOptions::brick); bricks are disjoint boxes, so along every
// ray they come in one order, and "front over back" in that order gives what one renderer walking
// the whole ray gives (renderer.cpp composites its layers the same way). The background goes
// under the result once, at the end.
#pragma once

#include <cstddef>

#include "isospline/core/math.h"
#include "isospline/render/film.h"
#include "isospline/render/renderer.h"
#include "isospline/scene/scene_desc.h"
#include "isospline/volume/bricks.h"
#include "isospline/volume/volume.h"

namespace isospline {

// front = front over back, per pixel in [begin, end) (both images the same size):
//   rgb = rgb_f + (1 - a_f) rgb_b,  a = a_f + (1 - a_f) a_b.
// The AOVs are those single-node keeps: the first opaque hit along the ray, else the first hit:
// front's when it is opaque, else back's when that is opaque, else front's when it has a hit,
// else back's. Images without AOVs (empty depth: colour-only layers) composite colour only.
void compositeOver(RenderImage& front, const RenderImage& back, std::size_t begin, std::size_t end);
void compositeOver(RenderImage& front, const RenderImage& back);
// back = front over back, in place in `back` (the same rule as compositeOver).
void compositeUnder(RenderImage& back, const RenderImage& front, std::size_t begin, std::size_t end);

// The bounding rectangle of two windows (film.h).
PixelWindow unionOf(const PixelWindow& a, const PixelWindow& b);

// The pixels whose rays (any sample of the pixel) can meet `brick` (cells of `whole`): the
// bounding rectangle of its eight corners projected by the scene's camera, widened by a pixel,
// or the whole frame when a corner is not in front of a perspective eye.
PixelWindow brickPixelWindow(const SceneDesc& scene, int width, int height, const Volume& whole, const CellBox& brick);

// The background under the composited image: rgb += background (1 - a), what the single-node
// renderer adds per sample (linear, so the same for the pixel's mean).
void compositeBackground(RenderImage& image, const Vec3& background);

// The frame settings of `brick` (cells of the whole volume), rendered by a Renderer that holds
// the samples `samples` (the brick and its ghosts) of the volume `whole` (its header suffices:
// dims and geometry).
BrickFrame brickFrame(const Volume& whole, const CellBox& brick, const SampleBox& samples);

// The scene's camera for a width x height frame of `whole`, in whole's index space: what
// visibilityOrder and lowChildInFront need.
IndexViewer indexViewer(const SceneDesc& scene, int width, int height, const Volume& whole);

}  // namespace isospline
