#include <catch2/catch.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <limits>
#include <vector>

#include "isospline/core/error.h"
#include "isospline/volume/nrrd.h"
#include "isospline/volume/volume_io.h"
#include "isospline/volume/volume_region.h"
#include "support/spline_test_util.h"
#include "support/temp_dir.h"

namespace isospline::test {

namespace {

void requireSameRegion(const Volume& whole, const Volume& region, const SampleBox& box) {
  REQUIRE(region.dims == box.dims());
  for (int64_t k = 0; k < region.dims[2]; ++k)
    for (int64_t j = 0; j < region.dims[1]; ++j)
      for (int64_t i = 0; i < region.dims[0]; ++i)
        REQUIRE(region.at(i, j, k) == whole.at(box.lo[0] + i, box.lo[1] + j, box.lo[2] + k));
  // The region's index space sits where the box does in the whole volume's world.
  const Vec3 p = whole.worldFromIndex().point({double(box.lo[0]) + 1, double(box.lo[1]) + 2, double(box.lo[2]) + 3});
  const Vec3 q = region.worldFromIndex().point({1, 2, 3});
  for (int a = 0; a < 3; ++a) CHECK(q[a] == Approx(p[a]).margin(1e-9));
}

std::shared_ptr<Volume> integerVolume() {
  auto v = volumeFrom({13, 11, 9}, [](double i, double j, double k) { return i + 20 * j - 300 * k; });
  v->sourceType = VoxelType::Int16;
  v->spacing = {0.5, 0.7, 1.3};
  v->origin = {10, -20, 5};
  v->direction = Mat3::diagonal({-1, -1, 1});
  return v;
}

}  // namespace

TEST_CASE("a NRRD region read by offset equals the same box of the whole file", "[volume_region]") {
  TempDir dir;
  auto whole = integerVolume();
  const std::string attached = dir.file("v.nrrd"), detached = dir.file("v.nhdr");
  writeNrrd(*whole, attached, false);
  writeNrrd(*whole, detached, false);
  for (const std::string& path : {attached, detached}) {
    INFO(path);
    const auto layout = readVolumeLayout(path, {});
    REQUIRE(layout);
    CHECK(layout->header.dims == whole->dims);
    const Volume read = loadVolume(path);
    for (const SampleBox& box : {SampleBox{{0, 0, 0}, {12, 10, 8}}, SampleBox{{3, 2, 1}, {9, 10, 4}},
                                 SampleBox{{0, 4, 5}, {12, 6, 8}}, SampleBox{{7, 7, 7}, {7, 7, 7}}})
      requireSameRegion(read, readVolumeRegion(*layout, box), box);
  }
}

TEST_CASE("a raw region read by offset, and crops of a volume in memory", "[volume_region]") {
  TempDir dir;
  auto whole = integerVolume();
  std::vector<char> bytes(64, 'h');  // a 64-byte header to skip
  for (float s : whole->samples) {
    const int16_t v = int16_t(s);
    bytes.push_back(char(v & 0xff));
    bytes.push_back(char((v >> 8) & 0xff));
  }
  const std::string path = dir.write("v.raw", std::string(bytes.begin(), bytes.end()));
  LoadOptions options;
  options.raw = RawOptions{whole->dims, VoxelType::Int16, false, {1, 1, 1}, 64};
  const auto layout = readVolumeLayout(path, options);
  REQUIRE(layout);
  const Volume read = loadVolume(path, options);
  const SampleBox box{{2, 3, 4}, {11, 9, 8}};
  requireSameRegion(read, readVolumeRegion(*layout, box), box);
  requireSameRegion(*whole, cropVolume(*whole, box), box);
}

TEST_CASE("a truncated file fails at the layout, for any brick", "[volume_region]") {
  TempDir dir;
  auto whole = integerVolume();
  const std::string path = dir.file("v.nrrd");
  writeNrrd(*whole, path, false);
  std::filesystem::resize_file(path, std::filesystem::file_size(path) - 10);
  CHECK_THROWS_WITH(readVolumeLayout(path, {}), Catch::Contains("truncated"));
  // Gzip data cannot be read by offset: the caller reads it whole.
  const std::string gz = dir.file("g.nrrd");
  writeNrrd(*whole, gz, true);
  CHECK_FALSE(readVolumeLayout(gz, {}));
}

}  // namespace isospline::test

namespace isospline::test {

TEST_CASE("VolumeSliceReader: every z slice equals the whole read; NaN and Inf are counted", "[volume_region]") {
  TempDir dir;
  SECTION("int16 NRRD, attached and detached") {
    auto whole = integerVolume();
    for (const std::string& path : {dir.file("s.nrrd"), dir.file("s.nhdr")}) {
      INFO(path);
      writeNrrd(*whole, path, false);
      const auto layout = readVolumeLayout(path, {});
      REQUIRE(layout);
      const Volume read = loadVolume(path);
      const VolumeSliceReader reader(*layout);
      CHECK(reader.header().dims == whole->dims);
      std::vector<float> slice(std::size_t(whole->dims[0] * whole->dims[1]));
      for (int64_t k = whole->dims[2] - 1; k >= 0; --k) {  // any order
        reader.read(k, slice.data());
        for (int64_t j = 0; j < whole->dims[1]; ++j)
          for (int64_t i = 0; i < whole->dims[0]; ++i) REQUIRE(slice[std::size_t(i + whole->dims[0] * j)] == read.at(i, j, k));
      }
      // Runs of rows, as the prefilter reads them: each the same samples as the whole read.
      for (int64_t k = 0; k < whole->dims[2]; ++k)
        for (int64_t first = 0; first < whole->dims[1]; first += 2) {
          const int64_t rows = std::min<int64_t>(2, whole->dims[1] - first);
          reader.readRows(k, first, rows, slice.data());
          for (int64_t j = 0; j < rows; ++j)
            for (int64_t i = 0; i < whole->dims[0]; ++i)
              REQUIRE(slice[std::size_t(i + whole->dims[0] * j)] == read.at(i, first + j, k));
        }
      CHECK(reader.nonfiniteSamples() == 0);
      CHECK_THROWS_WITH(reader.read(whole->dims[2], slice.data()), Catch::Contains("slice"));
      CHECK_THROWS_WITH(reader.readRows(0, whole->dims[1] - 1, 2, slice.data()), Catch::Contains("do not exist"));
      CHECK_THROWS_WITH(reader.readRows(0, -1, 1, slice.data()), Catch::Contains("do not exist"));
    }
  }
  SECTION("float NRRD with two NaN and an Inf in different slices") {
    auto v = volumeFrom({5, 4, 6}, [](double i, double j, double k) { return i - j + 0.5 * k; });
    v->at(1, 1, 0) = std::numeric_limits<float>::quiet_NaN();
    v->at(2, 3, 4) = std::numeric_limits<float>::infinity();
    v->at(0, 0, 5) = std::numeric_limits<float>::quiet_NaN();
    const std::string path = dir.file("f.nrrd");
    writeNrrd(*v, path, false);
    const VolumeSliceReader reader(*readVolumeLayout(path, {}));
    std::vector<float> slice(20);
    for (int64_t k = 0; k < 6; ++k) reader.read(k, slice.data());
    CHECK(reader.nonfiniteSamples() == 3);
  }
}

}  // namespace isospline::test
