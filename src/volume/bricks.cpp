#include "isospline/volume/bricks.h"

#include <algorithm>
#include <fmt/format.h>

#include "isospline/core/error.h"

namespace isospline {

namespace {

int buildNode(BrickLayout& layout, const CellBox& box, int firstBrick, int count) {
  const int index = static_cast<int>(layout.nodes.size());
  layout.nodes.push_back({});
  layout.nodes[index].box = box;
  layout.nodes[index].firstBrick = firstBrick;
  layout.nodes[index].brickCount = count;
  if (count == 1) {
    layout.bricks[static_cast<std::size_t>(firstBrick)] = box;
    return index;
  }
  // Ties go to the fastest axis: in a medical volume x is the patient's left-right, and cutting
  // across the body's symmetry gives the halves even shares of its surfaces (on the large CT at 4
  // ranks the largest rank held 73% of the bone's active cells when ties went to y, 45% now:
  // docs/mpi.md, "Memory"). Rows get shorter, but a brick is still read a row at a time.
  int axis = 0;
  for (int a = 1; a <= 2; ++a)
    if (box.hi[a] - box.lo[a] > box.hi[axis] - box.lo[axis]) axis = a;
  const int lowCount = count / 2;
  const int64_t extent = box.hi[axis] - box.lo[axis];
  // Cells in proportion to the bricks on each side (rounded to the nearest cell), each side at
  // least one cell per brick it gets along this axis.
  int64_t lowCells = (extent * lowCount + count / 2) / count;
  // Not std::clamp: an axis of one cell (extent - 1 < 1) would be an empty range; the high side
  // then gets no cells, which splitIntoBricks reports.
  lowCells = std::max<int64_t>(1, std::min<int64_t>(lowCells, extent - 1));
  CellBox low = box, high = box;
  low.hi[axis] = high.lo[axis] = box.lo[axis] + lowCells;
  layout.nodes[index].axis = axis;
  layout.nodes[index].split = low.hi[axis];
  const int lowNode = buildNode(layout, low, firstBrick, lowCount);
  const int highNode = buildNode(layout, high, firstBrick + lowCount, count - lowCount);
  layout.nodes[index].low = lowNode;
  layout.nodes[index].high = highNode;
  return index;
}

void collectOrder(const BrickLayout& layout, int node, const IndexViewer& viewer, std::vector<int>& order) {
  const BrickNode& n = layout.nodes[static_cast<std::size_t>(node)];
  if (n.axis < 0) {
    order.push_back(n.firstBrick);
    return;
  }
  const bool lowFirst = lowChildInFront(n, viewer);
  collectOrder(layout, lowFirst ? n.low : n.high, viewer, order);
  collectOrder(layout, lowFirst ? n.high : n.low, viewer, order);
}

}  // namespace

BrickLayout splitIntoBricks(const Dims& dims, int count) {
  if (count < 1) throw Error("ranks", fmt::format("need at least one brick (got {})", count));
  for (int a = 0; a < 3; ++a)
    if (dims[a] < 2) throw Error("ranks", "bricks need at least 2 samples per axis (cells between them)");
  const int64_t cells = (dims[0] - 1) * (dims[1] - 1) * (dims[2] - 1);
  BrickLayout layout;
  layout.dims = dims;
  layout.bricks.resize(static_cast<std::size_t>(count));
  buildNode(layout, CellBox{{0, 0, 0}, {dims[0] - 1, dims[1] - 1, dims[2] - 1}}, 0, count);
  for (const CellBox& b : layout.bricks)
    for (int a = 0; a < 3; ++a)
      if (b.hi[a] <= b.lo[a])
        throw Error("ranks", fmt::format("{} bricks do not fit in the {} cells of a {}x{}x{} volume (a brick needs a "
                                         "cell per axis)", count, cells, dims[0], dims[1], dims[2]));
  return layout;
}

SampleBox ghostedSamples(const CellBox& brick, const Dims& dims, int64_t ghost) {
  SampleBox box;
  for (int a = 0; a < 3; ++a) {
    box.lo[a] = std::max<int64_t>(0, brick.lo[a] - ghost);
    box.hi[a] = std::min<int64_t>(dims[a] - 1, brick.hi[a] + ghost);
  }
  return box;
}

bool lowChildInFront(const BrickNode& node, const IndexViewer& viewer) {
  if (viewer.orthographic) return viewer.direction[node.axis] >= 0;  // rays travel from low to high
  return viewer.eye[node.axis] <= double(node.split);
}

std::vector<int> visibilityOrder(const BrickLayout& layout, const IndexViewer& viewer) {
  std::vector<int> order;
  if (!layout.nodes.empty()) collectOrder(layout, 0, viewer, order);
  return order;
}

}  // namespace isospline
