#include <catch2/catch.hpp>

#include <zlib.h>

#include <algorithm>
#include <cstring>
#include <fstream>

#include <cmath>
#include <filesystem>
#include <limits>
#include <string>

#include "isospline/core/error.h"
#include "isospline/volume/generators.h"
#include "isospline/volume/nrrd.h"
#include "isospline/volume/volume_io.h"
#include "support/io_test_util.h"
#include "support/temp_dir.h"

namespace isospline::test {

TEST_CASE("raw reader: dims, type, byte order, spacing and offset", "[volume_io][raw]") {
  TempDir dir;
  const std::vector<int> values = {-5, 0, 7, 300, -32768, 32767};
  const std::string path = dir.write("v.bin", "HEADER!" + int16Bytes(values, true));
  LoadOptions options;
  options.raw = makeRawOptions("3,1,2", "int16", "big", "0.5,1,2.5", 7);
  const Volume v = loadVolume(path, options);
  CHECK(v.format == "raw");
  CHECK(v.dims == Dims{3, 1, 2});
  CHECK(v.spacing == Vec3{0.5, 1, 2.5});
  CHECK(v.sourceType == VoxelType::Int16);
  for (std::size_t i = 0; i < values.size(); ++i) CHECK(v.samples[i] == float(values[i]));
  // The same bytes as little-endian are different numbers: 0xFFFB -> 0xFBFF.
  options.raw->bigEndian = false;
  CHECK(loadVolume(path, options).samples[0] == float(int16_t(0xFBFF)));

  options.raw = makeRawOptions("3,1,3", "int16", "big", "", 7);  // one slice too many
  const std::string truncated = errorOf([&] { loadVolume(path, options); });
  CHECK(truncated.find("v.bin") != std::string::npos);
  CHECK(truncated.find("truncated") != std::string::npos);
  options.raw = makeRawOptions("100000,100000,100000", "float64", "little", "", 0);
  CHECK(errorOf([&] { loadVolume(path, options); }).find("limit") != std::string::npos);
}

TEST_CASE("raw options from the command line are validated", "[volume_io][raw][bad-input]") {
  CHECK_THROWS_WITH(makeRawOptions("3,3", "int16", "little", "", 0), Catch::Contains("--raw"));
  CHECK_THROWS_WITH(makeRawOptions("3,0,3", "int16", "little", "", 0), Catch::Contains("--raw"));
  CHECK_THROWS_WITH(makeRawOptions("3,2.5,3", "int16", "little", "", 0), Catch::Contains("--raw"));
  CHECK_THROWS_WITH(makeRawOptions("3,3,3", "int12", "little", "", 0), Catch::Contains("--type"));
  CHECK_THROWS_WITH(makeRawOptions("3,3,3", "int16", "middle", "", 0), Catch::Contains("--endian"));
  CHECK_THROWS_WITH(makeRawOptions("3,3,3", "int16", "little", "1,-1,1", 0), Catch::Contains("--spacing"));
  CHECK_THROWS_WITH(makeRawOptions("3,3,3", "int16", "little", "1,x,1", 0), Catch::Contains("--spacing"));
}

TEST_CASE("NaN and Inf samples are counted and refused, or replaced on request", "[volume_io][bad-input]") {
  TempDir dir;
  Volume v;
  v.allocate({4, 3, 2});
  for (std::size_t i = 0; i < v.samples.size(); ++i) v.samples[i] = float(i);
  v.at(1, 1, 0) = std::numeric_limits<float>::quiet_NaN();
  v.at(2, 1, 1) = std::numeric_limits<float>::infinity();
  v.at(3, 1, 1) = -std::numeric_limits<float>::infinity();
  writeNrrd(v, dir.file("nan.nrrd"), false);
  const std::string refused = errorOf([&] { loadVolume(dir.file("nan.nrrd")); });
  CHECK(refused.find("nan.nrrd") != std::string::npos);
  CHECK(refused.find("3 samples") != std::string::npos);
  LoadOptions allow;
  allow.allowNonfinite = true;
  const Volume fixed = loadVolume(dir.file("nan.nrrd"), allow);
  CHECK(countNonfinite(fixed) == 0);
  // Each replacement is one of its 6-neighbours' finite values (nearest in city-block distance).
  auto isNeighbourValue = [&](int i, int j, int k) {
    const float got = fixed.at(i, j, k);
    for (const auto& d : {std::array<int, 3>{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}}) {
      const int a = i + d[0], b = j + d[1], c = k + d[2];
      if (a < 0 || b < 0 || c < 0 || a >= 4 || b >= 3 || c >= 2) continue;
      if (std::isfinite(v.at(a, b, c)) && got == v.at(a, b, c)) return true;
    }
    return false;
  };
  CHECK(isNeighbourValue(1, 1, 0));
  CHECK(isNeighbourValue(2, 1, 1));
  CHECK(isNeighbourValue(3, 1, 1));

  Volume line;
  line.allocate({5, 1, 1});
  line.samples = {1, NAN, NAN, NAN, 5};
  CHECK(replaceNonfinite(line) == 3);
  CHECK(line.samples[1] == 1);
  CHECK(line.samples[3] == 5);
  CHECK((line.samples[2] == 1 || line.samples[2] == 5));
  Volume allBad;
  allBad.allocate({2, 1, 1});
  allBad.samples = {NAN, INFINITY};
  CHECK_THROWS_AS(replaceNonfinite(allBad), Error);
}

TEST_CASE("format detection by content before extension; unknown files are errors", "[volume_io]") {
  TempDir dir;
  GeneratorOptions g;
  g.kind = "sphere";
  g.size = 4;
  writeNrrd(generateVolume(g), dir.file("a.nrrd"), true);
  std::filesystem::copy_file(dir.file("a.nrrd"), dir.file("a.dat"));
  CHECK(detectVolumeFormat(dir.file("a.dat")) == "nrrd");
  CHECK(loadVolume(dir.file("a.dat")).dims == Dims{4, 4, 4});
  CHECK(detectVolumeFormat(dir.path().string()) == "dicom");
  CHECK(detectVolumeFormat(dir.write("x.mhd", "garbage")) == "metaimage");
  CHECK(detectVolumeFormat(dir.write("x.bin", "garbage")).empty());
  CHECK(errorOf([&] { loadVolume(dir.file("x.bin")); }).find("--raw") != std::string::npos);
  CHECK(errorOf([&] { loadVolume(dir.file("nothing.nrrd")); }).find("nothing.nrrd") != std::string::npos);
  CHECK(errorOf([&] { loadVolume(dir.write("empty.nrrd", "")); }).find("empty.nrrd") != std::string::npos);
}

TEST_CASE("Pinnacle CT (no header reader) loads through raw options as the catalog says", "[volume_io][raw][data]") {
  const std::string path = std::string(ISOSPLINE_SHARED_DATA) + "/egsnrc-pinnacle-ct/image_001.img";
  if (!std::filesystem::exists(path)) {
    WARN("shared data absent: " << path);
    return;
  }
  LoadOptions options;
  options.raw = makeRawOptions("256,256,28", "int16", "little", "1.225,1.225,10", 0);
  const Volume v = loadVolume(path, options);
  CHECK(v.dims == Dims{256, 256, 28});
  CHECK(v.spacing == Vec3{1.225, 1.225, 10});
  const auto [lo, hi] = v.valueRange();
  CHECK(lo == 1.0f);
  CHECK(hi == 3669.0f);
}

namespace {

// A single-file NIfTI-2 image (int16) with the header fields at nifti2.h's offsets; `swap`
// writes header and data big-endian (on this little-endian host).
std::string nifti2(const std::vector<int16_t>& samples, const int64_t dims[3], const double pixdim[4],
                   double slope, double inter, int32_t qformCode, int32_t sformCode, const double quatern[6],
                   const double srow[12], bool swap) {
  std::string b(544, '\0');
  auto put = [&](std::size_t offset, auto value) {
    unsigned char bytes[sizeof value];
    std::memcpy(bytes, &value, sizeof value);
    if (swap) std::reverse(bytes, bytes + sizeof value);
    std::memcpy(b.data() + offset, bytes, sizeof value);
  };
  put(0, int32_t{540});
  std::memcpy(b.data() + 4, "n+2\0\r\n\032\n", 8);
  put(12, int16_t{4});   // DT_INT16
  put(14, int16_t{16});  // bitpix
  const int64_t dim[8] = {3, dims[0], dims[1], dims[2], 1, 1, 1, 1};
  for (int i = 0; i < 8; ++i) put(16 + 8 * i, dim[i]);
  for (int i = 0; i < 4; ++i) put(104 + 8 * i, pixdim[i]);
  put(168, int64_t{544});
  put(176, slope);
  put(184, inter);
  put(344, qformCode);
  put(348, sformCode);
  for (int i = 0; i < 6; ++i) put(352 + 8 * i, quatern[i]);
  for (int i = 0; i < 12; ++i) put(400 + 8 * i, srow[i]);
  for (int16_t s : samples) {
    const std::size_t at = b.size();
    b.resize(at + 2);
    put(at, s);
  }
  return b;
}

}  // namespace

TEST_CASE("NIfTI-2 (native): sform and rotated, flipped qform into LPS; scaling; both byte orders", "[volume_io][nifti]") {
  TempDir dir;
  std::vector<int16_t> samples(24);
  for (int i = 0; i < 24; ++i) samples[i] = static_cast<int16_t>(i * 10 - 50);
  const int64_t dims[3] = {2, 3, 4};
  const double pixdim[4] = {1, 1.5, 2, 3};
  const double noQuatern[6] = {};
  // sform (RAS): x = -2 j + 10, y = 1.5 i + 20, z = 3 k + 30.
  const double srow[12] = {0, -2, 0, 10, 1.5, 0, 0, 20, 0, 0, 3, 30};
  for (bool swap : {false, true})
    for (bool gz : {false, true}) {
      std::string bytes = nifti2(samples, dims, pixdim, 2.0, -5.0, 0, 1, noQuatern, srow, swap);
      if (gz) bytes = gzipped(bytes, dir);
      const std::string path = dir.write(gz ? "s.nii.gz" : "s.nii", bytes);
      INFO("swap " << swap << " gzip " << gz);
      CHECK(detectVolumeFormat(path) == "nifti2");
      const Volume v = loadVolume(path);
      REQUIRE(v.dims == Dims{2, 3, 4});
      for (int i = 0; i < 24; ++i) CHECK(v.samples[i] == Approx(2.0 * (i * 10 - 50) - 5.0));
      const Affine w = v.worldFromIndex();
      for (const Vec3& idx : {Vec3{0, 0, 0}, Vec3{1, 2, 3}, Vec3{1, 0, 2}}) {
        const Vec3 p = w.point(idx);  // LPS = (-x, -y, z)
        CHECK(p.x == Approx(2 * idx.y - 10));
        CHECK(p.y == Approx(-1.5 * idx.x - 20));
        CHECK(p.z == Approx(3 * idx.z + 30));
      }
    }
  // qform: 90 degrees about z (a = cos 45, d = sin 45), qfac -1, pixdim (1, 1, 2), offset (1, 2, 3).
  // RAS columns: i -> +y, j -> -x, k -> -2 z; in LPS i -> -y, j -> +x, k -> -2 z, origin (-1, -2, 3).
  const double qPixdim[4] = {-1, 1, 1, 2};
  const double quatern[6] = {0, 0, std::sqrt(0.5), 1, 2, 3};
  const double noSrow[12] = {};
  const Volume q = loadVolume(dir.write("q.nii", nifti2(samples, dims, qPixdim, 0, 0, 1, 0, quatern, noSrow, false)));
  const Vec3 p = q.worldFromIndex().point({1, 1, 1});
  CHECK(p.x == Approx(0).margin(1e-12));
  CHECK(p.y == Approx(-3));
  CHECK(p.z == Approx(1));
  CHECK(q.spacing.z == Approx(2));
  CHECK(q.samples[7] == float(samples[7]));  // scl_slope 0: no scaling
  CHECK(q.sourceType == VoxelType::Int16);

  const std::string full = nifti2(samples, dims, pixdim, 1, 0, 0, 1, noQuatern, srow, false);
  const std::string cut = dir.write("cut.nii", full.substr(0, full.size() - 3));
  CHECK_THROWS_WITH(loadVolume(cut), Catch::Contains("cut.nii") && Catch::Contains("truncated"));
  CHECK_THROWS_WITH(loadVolume(dir.write("hdr.nii", full.substr(0, 300))), Catch::Contains("hdr.nii"));
}

}  // namespace isospline::test
