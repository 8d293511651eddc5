// A volume's cells split into bricks for distributed rendering (docs/mpi.md): a k-d split along
// the longest axis, each brick a box of cells, the split tree kept so that the bricks can be
// ordered front to back for any camera and their images composited along the same tree. Index
// space throughout (docs/conventions.md, "Coordinates"): brick boxes are boxes there, and an
// affine worldFromIndex keeps planes planes, so the order found in index space holds in world space.
#pragma once

#include <cstdint>
#include <vector>

#include "isospline/core/math.h"
#include "isospline/volume/volume.h"

namespace isospline {

// Cells [lo, hi) per axis; the brick's own samples are lo .. hi (both included: a face's samples
// belong to both bricks beside it, the cells to one).
struct CellBox {
  Dims lo{0, 0, 0}, hi{0, 0, 0};
  int64_t cellCount() const { return (hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]); }
  bool operator==(const CellBox&) const = default;
};

// Samples lo .. hi per axis, both included.
struct SampleBox {
  Dims lo{0, 0, 0}, hi{0, 0, 0};
  Dims dims() const { return {hi[0] - lo[0] + 1, hi[1] - lo[1] + 1, hi[2] - lo[2] + 1}; }
  int64_t voxelCount() const { const Dims d = dims(); return d[0] * d[1] * d[2]; }
  bool operator==(const SampleBox&) const = default;
};

// A node of the split: a leaf holds one brick (= one rank); an inner node cuts its box at cell
// plane `split` of `axis` into `low` (cells below) and `high`. Leaves are numbered in order, so a
// node's bricks are firstBrick .. firstBrick + brickCount - 1.
struct BrickNode {
  int axis = -1;  // -1: a leaf
  int64_t split = 0;
  int low = -1, high = -1;  // child node indices
  int firstBrick = 0, brickCount = 1;
  CellBox box;
};

struct BrickLayout {
  Dims dims{0, 0, 0};            // the whole volume's samples
  std::vector<CellBox> bricks;   // brick b is rank b's
  std::vector<BrickNode> nodes;  // nodes[0] is the root
};

// Splits the cells of a volume of `dims` samples into `count` bricks: each node cuts its longest
// cell axis (ties: the fastest, x, which in medical volumes cuts across the body's left-right
// symmetry), giving the low side
// floor(count/2) of the bricks and a share of the cells in proportion. Throws Error("ranks", ...)
// when the volume has too few cells for `count` bricks of at least one cell per axis.
BrickLayout splitIntoBricks(const Dims& dims, int count);

// The samples a brick needs: its own, widened by `ghost` samples on each side, clamped to the
// volume. At the volume's faces the brick then ends where the volume does, so the boundary rule
// there is the single-node one.
SampleBox ghostedSamples(const CellBox& brick, const Dims& dims, int64_t ghost);

// The viewer, in the volume's index space: the eye of a perspective camera, or the direction of
// an orthographic one.
struct IndexViewer {
  Vec3 eye{0, 0, 0};
  Vec3 direction{0, 0, 1};
  bool orthographic = false;
};

// Whether node's low child is in front of its high child for `viewer`: every ray crosses the
// split plane at most once, so the side holding the eye (perspective) or facing the incoming
// direction (orthographic) comes first along every ray.
bool lowChildInFront(const BrickNode& node, const IndexViewer& viewer);

// The bricks front to back for `viewer` (an in-order walk of the split, nearer child first).
std::vector<int> visibilityOrder(const BrickLayout& layout, const IndexViewer& viewer);

}  // namespace isospline
