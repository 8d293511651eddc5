#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>

#include "isospline/error.h"
#include "isospline/generators.h"
#include "isospline/volume_io.h"
#include "temp_dir.h"

using namespace isospline;
using isospline::test::TempDir;

namespace {

std::string errorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

std::string be16(const std::vector<int>& values) {
  std::string out;
  for (int v : values) {
    const auto u = static_cast<uint16_t>(static_cast<int16_t>(v));
    out += static_cast<char>(u >> 8);
    out += static_cast<char>(u & 0xff);
  }
  return out;
}

}  // namespace

TEST_CASE("raw reader: dims, type, byte order, spacing and offset", "[volume_io][raw]") {
  TempDir dir;
  const std::vector<int> values = {-5, 0, 7, 300, -32768, 32767};
  const std::string path = dir.write("v.bin", "HEADER!" + be16(values));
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

TEST_CASE("raw options are validated, from the command line and from JSON", "[volume_io][raw][bad-input]") {
  CHECK_THROWS_WITH(makeRawOptions("3,3", "int16", "little", "", 0), Catch::Contains("--raw"));
  CHECK_THROWS_WITH(makeRawOptions("3,0,3", "int16", "little", "", 0), Catch::Contains("--raw"));
  CHECK_THROWS_WITH(makeRawOptions("3,2.5,3", "int16", "little", "", 0), Catch::Contains("--raw"));
  CHECK_THROWS_WITH(makeRawOptions("3,3,3", "int12", "little", "", 0), Catch::Contains("--type"));
  CHECK_THROWS_WITH(makeRawOptions("3,3,3", "int16", "middle", "", 0), Catch::Contains("--endian"));
  CHECK_THROWS_WITH(makeRawOptions("3,3,3", "int16", "little", "1,-1,1", 0), Catch::Contains("--spacing"));
  CHECK_THROWS_WITH(makeRawOptions("3,3,3", "int16", "little", "1,x,1", 0), Catch::Contains("--spacing"));
  const auto j = nlohmann::json::parse(R"({"dims": [256, 256, 28], "type": "int16", "endian": "little",
                                            "spacing": [1.225, 1.225, 10], "offset": 4})");
  const RawOptions r = rawOptionsFromJson(j, "scene.json: /volume/raw");
  CHECK(r.dims == Dims{256, 256, 28});
  CHECK(r.type == VoxelType::Int16);
  CHECK(r.spacing == Vec3{1.225, 1.225, 10});
  CHECK(r.offset == 4);
  CHECK_THROWS_WITH(rawOptionsFromJson(nlohmann::json::parse(R"({"type": "int16"})"), "s.json: /volume/raw"),
                    Catch::Contains("s.json: /volume/raw"));
  CHECK_THROWS_WITH(rawOptionsFromJson(nlohmann::json::parse(R"({"dims": [1, 2]})"), "w"), Catch::Contains("dims"));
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
