// The render command's overrides: each gives the scene its key would, with the key's rule and
// the option's name in errors; option value lists, sweeps and numbered outputs.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>

#include "cmd/render_overrides.h"
#include "isospline/core/error.h"
#include "isospline/scene/scene_io.h"
#include "support/scene_test_util.h"

namespace isospline::test {

using namespace isospline::cmd;
namespace fs = std::filesystem;
using Catch::Matchers::Contains;
using Catch::Matchers::StartsWith;

TEST_CASE("every override gives the scene its key would", "[scene]") {
  const std::string base = sceneWith("");
  auto overridden = [&](const RenderOverrides& o) {
    SceneDesc s = parseScene(base, "s.json");
    applyOverrides(s, o);
    return s;
  };
  auto keyed = [&](const std::string& extra) { return parseScene(sceneWith(extra), "s.json"); };
  RenderOverrides o;

  o = {}; o.output = "x.exr";
  CHECK(sameScene(overridden(o), keyed(R"("output": {"path": "x.exr"})")));
  o = {}; o.reconstruction = "bspline-approx";
  CHECK(sameScene(overridden(o), keyed(R"("reconstruction": "bspline-approx")")));
  o = {}; o.boundary = "periodic";
  CHECK(sameScene(overridden(o), keyed(R"("boundary": "periodic")")));
  o = {}; o.normals = "cd";
  CHECK(sameScene(overridden(o), keyed(R"("normals": "cd")")));
  o = {}; o.accel = "march";
  CHECK(sameScene(overridden(o), keyed(R"("accel": "march")")));
  o = {}; o.size = "320x200";
  CHECK(sameScene(overridden(o), keyed(R"("image": {"width": 320, "height": 200})")));
  o = {}; o.spp = 9;
  CHECK(sameScene(overridden(o), keyed(R"("image": {"samples_per_pixel": 9})")));
  o = {}; o.cameraAzimuth = -45; o.cameraElevation = 60; o.cameraZoom = 1.5;  // fov stays
  CHECK(sameScene(overridden(o), keyed(R"("camera": {"azimuth": -45, "elevation": 60, "zoom": 1.5})")));
  o = {}; o.threads = 1;
  CHECK(overridden(o).threads == 1);

  SECTION("--iso keeps colours in order and takes palette colours for extra surfaces") {
    SceneDesc two = parseScene(R"({"volume": {"generator": "sphere"},
        "surfaces": [{"iso": 1, "color": [1, 0, 0], "opacity": 0.5}, {"iso": 2, "color": [0, 1, 0], "geometry": "mesh"}]})",
                               "s.json");
    SceneDesc keyedTwo = parseScene(R"({"volume": {"generator": "sphere"},
        "surfaces": [{"iso": 0.25, "color": [1, 0, 0], "opacity": 0.5}, {"iso": 0.75, "color": [0, 1, 0], "geometry": "mesh"}]})",
                                    "s.json");
    o = {}; o.isoList = "0.25,0.75";
    SceneDesc a = two;
    applyOverrides(a, o);
    CHECK(sameScene(a, keyedTwo));
    o.isoList = "0.25,0.75,1.25";
    a = two;
    applyOverrides(a, o);
    REQUIRE(a.surfaces.size() == 3);
    CHECK(a.surfaces[2].iso == 1.25);
    CHECK(a.surfaces[2].color == surfacePalette(2));
    o.isoList = "3";
    a = two;
    applyOverrides(a, o);
    REQUIRE(a.surfaces.size() == 1);
    CHECK(a.surfaces[0].color == Vec3{1, 0, 0});
  }
  SECTION("--geometry sets every surface") {
    o = {}; o.geometry = "mesh";
    CHECK(sameScene(overridden(o), parseScene(R"({"volume": {"generator": "sphere", "size": 16},
                                                  "surfaces": [{"iso": 0.1, "geometry": "mesh"}]})", "s.json")));
  }
  SECTION("--volume replaces a generator; relative to the working folder") {
    fs::path file = fs::temp_directory_path() / "isospline_scene_io_test.nrrd";
    std::ofstream(file) << "NRRD0004\n";
    o = {}; o.volume = file.string();
    SceneDesc s = overridden(o);
    CHECK(sameScene(s, parseScene(R"({"volume": {"path": ")" + file.string() + R"("}, "surfaces": [{"iso": 0.1}]})", "s.json")));
    // --raw goes with the file as volume/raw would
    RawOptions raw;
    raw.dims = {2, 3, 4};
    raw.type = VoxelType::Int16;
    raw.offset = 8;
    o.volumeRaw = raw;
    o.allowNonfinite = true;
    CHECK(sameScene(overridden(o), parseScene(R"({"volume": {"path": ")" + file.string() +
                                                  R"(", "raw": {"dims": [2, 3, 4], "type": "int16", "offset": 8},
                                                  "allow_nonfinite": true}, "surfaces": [{"iso": 0.1}]})",
                                              "s.json")));
    fs::remove(file);
    CHECK_THROWS_WITH(overridden(o), Contains("no such file"));
    o = {}; o.volumeRaw = raw;
    CHECK_THROWS_WITH(overridden(o), StartsWith("--raw: applies to a volume file"));
  }
  SECTION("bad override values name the option, with the key's rule") {
    o = {}; o.spp = -1;
    CHECK_THROWS_WITH(overridden(o), StartsWith("--spp: must be a positive integer"));
    o = {}; o.size = "0x10";
    CHECK_THROWS_WITH(overridden(o), StartsWith("--size: must be a positive integer"));
    o = {}; o.size = "64";
    CHECK_THROWS_WITH(overridden(o), StartsWith("--size: must be WIDTHxHEIGHT"));
    o = {}; o.normals = "sobel";
    CHECK_THROWS_WITH(overridden(o), StartsWith("--normals: must be one of analytic, icd, cd"));
    o = {}; o.isoList = "1,,2";
    CHECK_THROWS_WITH(overridden(o), StartsWith("--iso: must be comma-separated numbers"));
    o = {}; o.cameraElevation = 95;
    CHECK_THROWS_WITH(overridden(o), StartsWith("--camera-elevation:"));
    SceneDesc persp = keyed(R"("camera": {"type": "perspective", "eye": [0, -4, 0], "look_at": [0, 0, 0]})");
    o = {}; o.cameraAzimuth = 10;
    CHECK_THROWS_WITH(applyOverrides(persp, o), StartsWith("--camera-azimuth: applies to an auto camera"));
  }
}

TEST_CASE("option value lists, sweeps and numbered outputs", "[scene]") {
  CHECK(parseNumberList("500,1150", "--iso") == std::vector<double>{500, 1150});
  CHECK(parseNumberList("-0.5", "--iso") == std::vector<double>{-0.5});
  CHECK_THROWS_AS(parseNumberList("", "--iso"), Error);
  CHECK_THROWS_AS(parseNumberList("1;2", "--iso"), Error);
  CHECK_THROWS_AS(parseNumberList("nan", "--iso"), Error);

  IsoSweep sweep = parseIsoSweep("0.3:0.7:5");
  std::vector<double> v = sweep.values();
  REQUIRE(v.size() == 5);
  CHECK(v[0] == 0.3);
  CHECK(v[2] == Approx(0.5));
  CHECK(v[4] == 0.7);
  CHECK(parseIsoSweep("2:9:1").values() == std::vector<double>{2});
  CHECK_THROWS_WITH(parseIsoSweep("0:1:0"), StartsWith("--iso-sweep COUNT: must be a positive integer"));
  CHECK_THROWS_WITH(parseIsoSweep("0:1"), StartsWith("--iso-sweep: must be FROM:TO:COUNT"));

  CHECK(numberedPath("out.png", 3, 12) == "out_003.png");
  CHECK(numberedPath("renders/a.b.exr", 0, 5) == "renders/a.b_000.exr");
  CHECK(numberedPath("x.png", 42, 20000) == "x_00042.png");
}

}  // namespace isospline::test
