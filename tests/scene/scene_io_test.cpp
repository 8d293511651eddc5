// Scene files: round trip of the effective scene, one clear error (file + JSON pointer) per bad
// scene, relative paths, the scenes/ folder. (The overrides of the render command, identical to
// their scene keys, are tested in tests/cmd/render_overrides_test.cpp.)
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>

#include "isospline/core/error.h"
#include "isospline/scene/json_format.h"
#include "isospline/scene/scene_checks.h"
#include "isospline/scene/scene_io.h"
#include "support/scene_test_util.h"

namespace fs = std::filesystem;
using Catch::Matchers::Contains;
using Catch::Matchers::StartsWith;

namespace isospline::test {

namespace {

// The error message parseScene gives for `text` (fails the test when it parses).
std::string parseError(const std::string& text, const std::string& file = "scene.json") {
  try {
    parseScene(text, file);
  } catch (const Error& e) {
    return e.what();
  }
  FAIL("parsed without error: " << text);
  return "";
}

}  // namespace

TEST_CASE("the built-in default is Marschner-Lobb 64^3, interpolation spline, analytic, iso 0.5", "[scene]") {
  SceneDesc s = defaultScene();
  REQUIRE(s.volume.generator);
  CHECK_FALSE(s.volume.path);
  CHECK(s.volume.generator->kind == "marschner-lobb");
  CHECK(s.volume.generator->size == 64);
  CHECK(s.volume.reconstruction == Reconstruction::BSplineInterp);
  CHECK(s.normals == NormalMode::Analytic);
  REQUIRE(s.surfaces.size() == 1);
  CHECK(s.surfaces[0].iso == 0.5);
  CHECK(s.camera.type == CameraType::Auto);
  CHECK(s.output.path == "out.png");
}

TEST_CASE("scenes/marschner_lobb.json is the built-in default", "[scene]") {
  SceneDesc fromFile = loadScene(std::string(ISOSPLINE_SOURCE_DIR) + "/scenes/marschner_lobb.json");
  SceneDesc builtIn = defaultScene();
  CHECK(sceneToJson(fromFile) == sceneToJson(builtIn));
}

TEST_CASE("the effective scene round-trips through JSON", "[scene]") {
  SECTION("the default") {
    SceneDesc s = defaultScene();
    CHECK(sameScene(parseScene(sceneToJson(s).dump(), ""), s));
  }
  SECTION("a scene that sets every key to a non-default value") {
    const std::string text = R"(
      // comments are allowed
      {
        "volume": {"path": "/data/ct.raw", "allow_nonfinite": true,
                   "raw": {"dims": [4, 5, 6], "type": "int16", "endian": "big", "spacing": [0.5, 0.5, 2],
                           "offset": 352}},
        "reconstruction": "trilinear", "boundary": "periodic",
        "surfaces": [{"iso": -500, "color": [0.9, 0.7, 0.6], "opacity": 0.3},
                     {"iso": 300, "geometry": "mesh"}],
        "mesh": {"refine": 4, "snap": true, "normals": "flat"},
        "clip": {"box": [[-1, -2, -3], [1, 2, 3]], "planes": [[0, 0, 1, 0.25]]},
        "normals": "icd", "accel": "dda", "bvh_quality": "low",
        "camera": {"type": "orthographic", "eye": [1, 2, 3], "look_at": [0, 0.5, 0], "up": [0, 1, 0],
                   "height": 3.5},
        "lights": [{"type": "directional", "direction": [1, 1, -1], "color": [1, 0.9, 0.8], "intensity": 2},
                   {"type": "headlight", "intensity": 0.3}],
        "shadows": true, "ambient_occlusion": {"samples": 8, "radius": 0.1},
        "background": [1, 1, 1],
        "image": {"width": 320, "height": 200, "samples_per_pixel": 4},
        "output": {"path": "ct.exr", "aovs": ["depth", "cell"]}
      })";
    SceneDesc s = parseScene(text, "/scenes/ct.json");
    CHECK(s.volume.load.raw->dims == Dims{4, 5, 6});
    CHECK(s.volume.load.raw->offset == 352);
    CHECK(s.volume.load.raw->bigEndian);
    CHECK(s.surfaces[1].geometry == SurfaceGeometry::Mesh);
    CHECK(s.surfaces[0].opacity == 0.3);
    CHECK(s.camera.height == 3.5);
    CHECK(s.lights[0].direction == Vec3{1, 1, -1});
    CHECK(s.image.samplesPerPixel == 4);
    CHECK(s.bvhQuality == BvhQuality::Low);
    CHECK(s.output.aovs == std::vector<std::string>{"depth", "cell"});
    SceneDesc again = parseScene(sceneToJson(s).dump(2), "/scenes/ct.json");
    CHECK(sameScene(again, s));
    // and the JSON differs from the default's, so the comparison above can fail
    CHECK(sceneToJson(s) != sceneToJson(defaultScene()));
  }
  SECTION("perspective camera and torus generator") {
    SceneDesc s = parseScene(sceneWith(R"("camera": {"type": "perspective", "eye": [0, -5, 1], "look_at": [0, 0, 0], "fov": 20})"), "a.json");
    CHECK(s.camera.fov == 20);
    CHECK(sameScene(parseScene(sceneToJson(s).dump(), "a.json"), s));
    SceneDesc t = parseScene(R"({"volume": {"generator": "torus", "ring": 0.5, "tube": 0.2, "noise": 0.01, "seed": 7},
                                 "surfaces": [{"iso": 0}]})",
                             "t.json");
    CHECK(t.volume.generator->tube == 0.2);
    CHECK(t.volume.generator->seed == 7);
    CHECK(sameScene(parseScene(sceneToJson(t).dump(), "t.json"), t));
  }
}

TEST_CASE("a bad scene gives one error naming the file and the JSON pointer", "[scene]") {
  SECTION("unknown key, top level and nested") {
    CHECK_THAT(parseError(sceneWith(R"("colour": [1, 0, 0])")), StartsWith("scene.json: /colour: unknown key"));
    CHECK_THAT(parseError(sceneWith(R"("image": {"widht": 64})")), StartsWith("scene.json: /image/widht: unknown key"));
    CHECK_THAT(parseError(sceneWith(R"("image": {"widht": 64})")), Contains("width"));  // suggests the keys
    // a key of another camera type is unknown for this one
    CHECK_THAT(parseError(sceneWith(R"("camera": {"type": "auto", "height": 3})")), StartsWith("scene.json: /camera/height: unknown key"));
    CHECK_THAT(parseError(sceneWith(R"("camera": {"type": "perspective", "eye": [0, -4, 0], "look_at": [0, 0, 0], "zoom": 2})")),
               StartsWith("scene.json: /camera/zoom: unknown key"));
    CHECK_THAT(parseError(R"({"volume": {"generator": "sphere", "alpha": 1}, "surfaces": [{"iso": 0}]})"),
               StartsWith("scene.json: /volume/alpha: unknown key"));
  }
  SECTION("a number too large for a double (found by the scene fuzzer)") {
    CHECK_THAT(parseError(sceneWith(R"("background": [1e999, 0, 0])")),
               StartsWith("scene.json: a number is out of range"));
  }
  SECTION("wrong type") {
    CHECK(parseError(sceneWith(R"("image": {"width": "64"})")) ==
          "scene.json: /image/width: must be a positive integer (at most 32768), not a string");
    CHECK_THAT(parseError(sceneWith(R"("image": {"width": 64.5})")), StartsWith("scene.json: /image/width: must be a positive integer"));
    CHECK_THAT(parseError(sceneWith(R"("shadows": 1)")), StartsWith("scene.json: /shadows: must be true or false"));
    CHECK_THAT(parseError(sceneWith(R"("background": [1, 1])")), StartsWith("scene.json: /background: must be an array of 3"));
    CHECK_THAT(parseError(sceneWith(R"("normals": "sobel")")), StartsWith("scene.json: /normals: must be one of analytic, icd, cd"));
    CHECK_THAT(parseError(R"({"volume": {"generator": "sphere"}, "surfaces": [{"iso": "0.5"}]})"),
               StartsWith("scene.json: /surfaces/0/iso: must be a number"));
    CHECK_THAT(parseError("[1, 2]"), StartsWith("scene.json: /: must be an object"));
  }
  SECTION("out of range") {
    CHECK_THAT(parseError(R"({"volume": {"generator": "sphere"}, "surfaces": []})"),
               StartsWith("scene.json: /surfaces: must list at least one surface"));
    CHECK_THAT(parseError(R"({"volume": {"generator": "sphere", "size": 0}, "surfaces": [{"iso": 0}]})"),
               StartsWith("scene.json: /volume/size: must be an integer >= 2"));
    CHECK_THAT(parseError(sceneWith(R"("image": {"samples_per_pixel": -4})")),
               StartsWith("scene.json: /image/samples_per_pixel: must be a positive integer"));
    CHECK_THAT(parseError(sceneWith(R"("image": {"width": 0})")), StartsWith("scene.json: /image/width: must be a positive integer"));
    CHECK_THAT(parseError(R"({"volume": {"generator": "sphere"}, "surfaces": [{"iso": 0, "opacity": 1.5}]})"),
               StartsWith("scene.json: /surfaces/0/opacity: must be a number in (0, 1]"));
    // 0 would draw nothing and composite nothing: the renderer refuses it, so the parser does too.
    CHECK_THAT(parseError(R"({"volume": {"generator": "sphere"}, "surfaces": [{"iso": 0, "opacity": 0}]})"),
               StartsWith("scene.json: /surfaces/0/opacity: must be a number in (0, 1], got 0"));
    CHECK_THAT(parseError(R"({"volume": {"generator": "sphere"}, "surfaces": [{"iso": 0}, {"iso": 1, "color": [0, 2, 0]}]})"),
               StartsWith("scene.json: /surfaces/1/color/1: must be a number from 0 to 1"));
    CHECK_THAT(parseError(sceneWith(R"("camera": {"elevation": 90})")), StartsWith("scene.json: /camera/elevation:"));
    CHECK_THAT(parseError(sceneWith(R"("camera": {"type": "perspective", "eye": [0, 0, 1], "look_at": [0, 0, 0]})")),
               Contains("parallel to up"));
    CHECK_THAT(parseError(sceneWith(R"("clip": {"box": [[1, 0, 0], [0, 1, 1]]})")), StartsWith("scene.json: /clip/box:"));
    CHECK_THAT(parseError(sceneWith(R"("output": {"aovs": ["depth", "depth"]})")), StartsWith("scene.json: /output/aovs/1:"));
  }
  SECTION("missing or contradictory keys") {
    CHECK_THAT(parseError(R"({"surfaces": [{"iso": 0}]})"), StartsWith("scene.json: /volume: missing required key"));
    CHECK_THAT(parseError(R"({"volume": {"generator": "sphere"}})"), StartsWith("scene.json: /surfaces: missing required key"));
    CHECK_THAT(parseError(R"({"volume": {"generator": "sphere"}, "surfaces": [{"color": [1, 1, 1]}]})"),
               StartsWith("scene.json: /surfaces/0/iso: missing required key"));
    CHECK_THAT(parseError(R"({"volume": {"path": "a.nrrd", "generator": "sphere"}, "surfaces": [{"iso": 0}]})"),
               StartsWith("scene.json: /volume: give either"));
    CHECK_THAT(parseError(sceneWith(R"("lights": [{"type": "directional"}])")),
               StartsWith("scene.json: /lights/0/direction: missing required key"));
  }
  SECTION("syntax errors give line and column") {
    // '}' after the trailing comma is byte 25 of line 2 (counted by hand).
    const std::string text = "{\n  \"image\": {\"width\": 64,}\n}";
    CHECK_THAT(parseError(text, "bad.json"), StartsWith("bad.json:2:25: syntax error"));
    CHECK_THAT(parseError("{\"volume\": {}", "cut.json"), StartsWith("cut.json:1:14:"));
  }
  SECTION("bad paths") {
    SceneDesc s = parseScene(R"({"volume": {"path": "no/such/volume.nrrd"}, "surfaces": [{"iso": 0}]})", "/tmp/x/scene.json");
    try {
      checkSceneFiles(s);
      FAIL("missing volume accepted");
    } catch (const Error& e) {
      CHECK(e.subject() == "/tmp/x/scene.json: /volume/path");
      CHECK_THAT(e.reason(), Contains("/tmp/x/no/such/volume.nrrd"));
    }
    CHECK_THROWS_WITH(loadScene("/no/such/scene.json"), StartsWith("/no/such/scene.json: cannot open scene file"));
    SceneDesc aov = parseScene(sceneWith(R"("output": {"path": "a.png", "aovs": ["depth"]})"), "s.json");
    CHECK_THROWS_WITH(checkSceneFiles(aov), StartsWith("s.json: /output/aovs: AOVs need an .exr output"));
  }
}

TEST_CASE("relative volume paths resolve against the scene file's folder", "[scene]") {
  SceneDesc s = parseScene(R"({"volume": {"path": "../../shared/data/head.nhdr"}, "surfaces": [{"iso": 500}]})",
                           "/work/main/scenes/ct/head.json");
  CHECK(*s.volume.path == "/work/main/shared/data/head.nhdr");
  SceneDesc abs = parseScene(R"({"volume": {"path": "/data/x.nrrd"}, "surfaces": [{"iso": 500}]})", "/a/b.json");
  CHECK(*abs.volume.path == "/data/x.nrrd");
  // A relative scene file name resolves against the working folder first.
  SceneDesc rel = parseScene(R"({"volume": {"path": "v.nrrd"}, "surfaces": [{"iso": 500}]})", "sub/s.json");
  CHECK(fs::path(*rel.volume.path) == (fs::current_path() / "sub/v.nrrd").lexically_normal());
  // The output path is relative to the working folder, like -o, and stays as written.
  SceneDesc out = parseScene(sceneWith(R"("output": {"path": "renders/x.png"})"), "/a/b.json");
  CHECK(out.output.path == "renders/x.png");
}

TEST_CASE("every scene in scenes/ parses", "[scene]") {
  fs::path dir = fs::path(ISOSPLINE_SOURCE_DIR) / "scenes";
  int parsed = 0;
  for (const auto& entry : fs::recursive_directory_iterator(dir)) {
    if (entry.path().extension() != ".json") continue;
    INFO(entry.path().string());
    SceneDesc s = loadScene(entry.path().string());
    CHECK(sameScene(parseScene(sceneToJson(s).dump(), s.file), s));
    // Volume files are the shared CT data: check they are where the scene says when it is here.
    if (s.volume.path && !fs::exists(ISOSPLINE_SHARED_DATA)) {
      WARN("no shared data at " ISOSPLINE_SHARED_DATA ": not checking " << *s.volume.path);
    } else if (s.volume.path) {
      CHECK_NOTHROW(checkSceneFiles(s));
    }
    ++parsed;
  }
  CHECK(parsed >= 10);
}

TEST_CASE("formatJson keeps short arrays on one line and parses back to the same JSON", "[scene]") {
  nlohmann::json scene = sceneToJson(defaultScene());
  std::string text = formatJson(scene);
  CHECK(nlohmann::json::parse(text) == scene);
  CHECK_THAT(text, Contains("\"background\": [0.08, 0.08, 0.1]"));
  CHECK_THAT(text, StartsWith("{\n  \"accel\": \"embree\",\n"));
  CHECK(formatJson(nlohmann::json::array()) == "[]");
}

}  // namespace isospline::test
