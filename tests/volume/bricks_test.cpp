#include <catch2/catch.hpp>

#include <algorithm>
#include <set>

#include "isospline/core/error.h"
#include "isospline/volume/bricks.h"

namespace isospline::test {

TEST_CASE("the k-d split covers every cell exactly once with balanced bricks", "[bricks]") {
  for (int count : {1, 2, 3, 4, 5, 7, 8, 16}) {
    const Dims dims{65, 40, 97};
    const BrickLayout layout = splitIntoBricks(dims, count);
    INFO(count << " bricks");
    REQUIRE(int(layout.bricks.size()) == count);
    int64_t cells = 0, largest = 0, smallest = INT64_MAX;
    for (const CellBox& b : layout.bricks) {
      cells += b.cellCount();
      largest = std::max(largest, b.cellCount());
      smallest = std::min(smallest, b.cellCount());
    }
    CHECK(cells == 64 * 39 * 96);
    CHECK(double(largest) / double(smallest) < 1.35);
    // Disjoint: no two bricks share a cell (boxes overlap only on faces).
    for (std::size_t a = 0; a < layout.bricks.size(); ++a)
      for (std::size_t b = a + 1; b < layout.bricks.size(); ++b) {
        bool overlap = true;
        for (int k = 0; k < 3; ++k)
          overlap &= layout.bricks[a].lo[k] < layout.bricks[b].hi[k] && layout.bricks[b].lo[k] < layout.bricks[a].hi[k];
        CHECK_FALSE(overlap);
      }
  }
}

TEST_CASE("the first cuts go across the longest axis, ties to the fastest", "[bricks]") {
  const BrickLayout z = splitIntoBricks({33, 33, 65}, 2);
  CHECK(z.nodes[0].axis == 2);
  CHECK(z.bricks[0] == CellBox{{0, 0, 0}, {32, 32, 32}});
  CHECK(z.bricks[1] == CellBox{{0, 0, 32}, {32, 32, 64}});
  CHECK(splitIntoBricks({33, 33, 33}, 2).nodes[0].axis == 0);
  CHECK(splitIntoBricks({65, 33, 33}, 2).nodes[0].axis == 0);
  CHECK(splitIntoBricks({33, 65, 33}, 2).nodes[0].axis == 1);
  // Four bricks of a cube: x, then the longest of the halves (y and z tie: y).
  const BrickLayout four = splitIntoBricks({33, 33, 33}, 4);
  CHECK(four.nodes[four.nodes[0].low].axis == 1);
}

TEST_CASE("too many bricks for the cells is an error", "[bricks]") {
  CHECK_THROWS_AS(splitIntoBricks({3, 3, 3}, 9), Error);
  CHECK_THROWS_AS(splitIntoBricks({10, 10, 1}, 2), Error);
  CHECK_NOTHROW(splitIntoBricks({3, 3, 3}, 8));
}

TEST_CASE("ghosts widen a brick and stop at the volume's faces", "[bricks]") {
  const Dims dims{65, 40, 97};
  const CellBox brick{{0, 10, 50}, {32, 39, 96}};
  const SampleBox box = ghostedSamples(brick, dims, 18);
  CHECK(box.lo == Dims{0, 0, 32});
  CHECK(box.hi == Dims{50, 39, 96});
  CHECK(box.dims() == Dims{51, 40, 65});
}

TEST_CASE("visibility order: the brick nearer the eye along every split comes first", "[bricks]") {
  const BrickLayout layout = splitIntoBricks({65, 65, 65}, 8);
  for (const Vec3 eye : {Vec3{-50, -50, -50}, Vec3{200, 10, -40}, Vec3{30, 100, 30}, Vec3{10, 20, 300}}) {
    IndexViewer viewer;
    viewer.eye = eye;
    const std::vector<int> order = visibilityOrder(layout, viewer);
    REQUIRE(order.size() == 8);
    CHECK(std::set<int>(order.begin(), order.end()).size() == 8);
    // A brick that blocks another from the eye comes before it: check with the brick centres'
    // distances along rays, which for a regular 2x2x2 split orders by the eye's side per axis.
    for (std::size_t a = 0; a < order.size(); ++a)
      for (std::size_t b = a + 1; b < order.size(); ++b) {
        const CellBox& front = layout.bricks[std::size_t(order[a])];
        const CellBox& back = layout.bricks[std::size_t(order[b])];
        // If the two differ along one axis only, the front one is on the eye's side.
        int differing = 0, axis = 0;
        for (int k = 0; k < 3; ++k)
          if (front.lo[k] != back.lo[k]) ++differing, axis = k;
        if (differing != 1) continue;
        const bool frontLow = front.lo[axis] < back.lo[axis];
        CHECK(frontLow == (eye[axis] <= double(std::max(front.lo[axis], back.lo[axis]))));
      }
  }
  IndexViewer ortho;
  ortho.orthographic = true;
  ortho.direction = {0, 0, -1};  // looking down: high z first
  const BrickLayout two = splitIntoBricks({9, 9, 17}, 2);
  CHECK(visibilityOrder(two, ortho) == std::vector<int>{1, 0});
  ortho.direction = {0, 0, 1};
  CHECK(visibilityOrder(two, ortho) == std::vector<int>{0, 1});
}

}  // namespace isospline::test
