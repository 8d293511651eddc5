#include <catch2/catch.hpp>

#include "isospline/core/error.h"
#include "isospline/volume/volume.h"

namespace isospline::test {

TEST_CASE("world from index places samples by origin, direction and spacing", "[volume]") {
  Volume v;
  v.allocate({4, 5, 6});
  v.spacing = {0.5, 2.0, 3.0};
  v.origin = {10, 20, 30};
  // Flip x and swap y/z: columns are the world directions of the index axes.
  v.direction = Mat3::fromColumns({-1, 0, 0}, {0, 0, 1}, {0, 1, 0});
  const Vec3 p = v.worldFromIndex().point({2, 1, 1});
  CHECK(p.x == Approx(10 - 2 * 0.5));
  CHECK(p.y == Approx(20 + 1 * 3.0));
  CHECK(p.z == Approx(30 + 1 * 2.0));
  const Vec3 back = v.indexFromWorld().point(p);
  CHECK(back.x == Approx(2));
  CHECK(back.y == Approx(1));
  CHECK(back.z == Approx(1));
  // A gradient of f = x_index has world gradient (D diag s)^-T e_x, length 1/spacing_x.
  const Vec3 g = v.worldGradientFromIndexGradient() * Vec3{1, 0, 0};
  CHECK(length(g) == Approx(2.0));
  CHECK(g.x == Approx(-2.0));
}

TEST_CASE("absurd sizes are refused before allocation", "[volume][bad-input]") {
  // 2^60 voxels fit a 64-bit count but no memory limit; 2^40 * 2^40 overflows the count itself.
  CHECK_THROWS_WITH(checkedVoxelCount({1 << 20, 1 << 20, 1 << 20}, 4, "huge.nrrd"),
                    Catch::StartsWith("huge.nrrd: ") && Catch::Contains("MiB limit"));
  CHECK_THROWS_WITH(checkedVoxelCount({int64_t{1} << 40, int64_t{1} << 40, 1 << 20}, 4, "x"),
                    Catch::Contains("overflow a 64-bit voxel count"));
  CHECK_THROWS_WITH(checkedVoxelCount({0, 3, 3}, 4, "zero.nrrd"),
                    Catch::Contains("zero.nrrd: dimension 0 is 0, must be positive"));
  CHECK_THROWS_WITH(checkedVoxelCount({3, -1, 3}, 4, "neg.nrrd"),
                    Catch::Contains("neg.nrrd: dimension 1 is -1, must be positive"));
  CHECK(checkedVoxelCount({4, 5, 6}, 2, "ok") == 120);
}

}  // namespace isospline::test
