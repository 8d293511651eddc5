// The film: sRGB encoding, the EXR channel list, and images written through OpenImageIO read
// back by channel name.
#include <catch2/catch.hpp>

#include <algorithm>
#include <bit>
#include <cstdint>
#include <limits>

#include <OpenImageIO/imageio.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "isospline/core/error.h"
#include "isospline/render/film.h"
#include "isospline/render/renderer.h"
#include "support/render_test_util.h"
#include "support/temp_dir.h"

namespace isospline::test {

TEST_CASE("sRGB encoding (IEC 61966-2-1)", "[film]") {
  CHECK(srgbFromLinear(0.0) == 0.0);
  CHECK(srgbFromLinear(1.0) == Approx(1.0));
  CHECK(srgbFromLinear(0.002) == Approx(12.92 * 0.002));
  CHECK(srgbFromLinear(0.5) == Approx(0.735357).margin(1e-6));
  CHECK(srgbFromLinear(2.0) == Approx(1.0));
}

TEST_CASE("8-bit sRGB by thresholds: the reference's byte for every float tried", "[film]") {
  // Every 997th float of [0, 1], and every float within 300 ulp of each level change (where a
  // wrong threshold would show), plus the values outside [0, 1].
  const uint32_t one = std::bit_cast<uint32_t>(1.0f);
  uint64_t tried = 0, changes = 0;
  for (uint32_t bits = 0; bits <= one; bits += 997, ++tried) {
    const float v = std::bit_cast<float>(bits);
    REQUIRE(int(srgb8FromLinear(v)) == int(srgb8FromLinearReference(v)));
  }
  uint8_t previous = 0;
  for (uint32_t bits = 0; bits <= one; bits += 4096) {
    const uint8_t level = srgb8FromLinearReference(std::bit_cast<float>(bits));
    if (level == previous) continue;
    previous = level;
    ++changes;
    for (uint32_t b = bits > 4096 + 300 ? bits - 4096 - 300 : 0; b <= std::min(one, bits + 300); ++b, ++tried) {
      const float v = std::bit_cast<float>(b);
      REQUIRE(int(srgb8FromLinear(v)) == int(srgb8FromLinearReference(v)));
    }
  }
  CHECK(changes >= 250);  // the walk saw (nearly) every level's change
  for (float v : {-0.0f, -1.0f, -1e30f, 1.5f, 1e30f, std::numeric_limits<float>::infinity(),
                  -std::numeric_limits<float>::infinity(), std::numeric_limits<float>::quiet_NaN(),
                  std::numeric_limits<float>::denorm_min()})
    CHECK(int(srgb8FromLinear(v)) == int(srgb8FromLinearReference(v)));
  CHECK(srgb8FromLinear(0.0f) == 0);
  CHECK(srgb8FromLinear(1.0f) == 255);
  CHECK(srgb8FromLinear(0.5f) == 188);  // round(255 * 0.735357)
  CHECK(tried > 1000000);
}

TEST_CASE("EXR channel names: fixed order, all AOVs when none are requested", "[film]") {
  const std::vector<std::string> all{"R", "G", "B", "A", "depth", "normal.x", "normal.y", "normal.z",
                                     "position.x", "position.y", "position.z", "cell.i", "cell.j", "cell.k"};
  CHECK(exrChannelNames({}) == all);
  CHECK(exrChannelNames({"cell", "depth"}) ==
        std::vector<std::string>{"R", "G", "B", "A", "depth", "cell.i", "cell.j", "cell.k"});
  CHECK_THROWS_AS(exrChannelNames({"albedo"}), Error);
}

TEST_CASE("EXR AOV channels are readable by name", "[render][film]") {
  SceneDesc scene = sphereScene(17, 16);
  const RenderImage im = Renderer(scene).render().image;
  const auto dir = std::filesystem::temp_directory_path() / "isospline_render_test";
  std::filesystem::create_directories(dir);
  OutputDesc out;
  out.path = (dir / "aov.exr").string();
  writeRenderImage(im, out);
  auto in = OIIO::ImageInput::open(out.path);
  REQUIRE(in);
  const OIIO::ImageSpec& spec = in->spec();
  const std::vector<std::string> expected{"R", "G", "B", "A", "depth", "normal.x", "normal.y", "normal.z",
                                          "position.x", "position.y", "position.z", "cell.i", "cell.j", "cell.k"};
  REQUIRE(spec.nchannels == int(expected.size()));
  std::vector<float> pixels(std::size_t(spec.width) * spec.height * spec.nchannels);
  REQUIRE(in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, pixels.data()));
  const int depth = spec.channelindex("depth"), ny = spec.channelindex("normal.y"), ck = spec.channelindex("cell.k");
  REQUIRE(depth >= 0);
  REQUIRE(ny >= 0);
  REQUIRE(ck >= 0);
  for (std::size_t p = 0; p < 16 * 16; ++p) {
    CHECK(pixels[p * spec.nchannels + depth] == im.depth[p]);
    CHECK(pixels[p * spec.nchannels + ny] == im.normal[3 * p + 1]);
    CHECK(pixels[p * spec.nchannels + ck] == float(im.cell[3 * p + 2]));
  }
  in->close();
  // Only the requested AOVs.
  out.aovs = {"depth"};
  writeRenderImage(im, out);
  auto again = OIIO::ImageInput::open(out.path);
  REQUIRE(again);
  CHECK(again->spec().nchannels == 5);
  CHECK(again->spec().channelnames.back() == "depth");
  again->close();
  // PNG: 8-bit sRGB.
  out.path = (dir / "image.png").string();
  out.aovs.clear();
  writeRenderImage(im, out);
  auto png = OIIO::ImageInput::open(out.path);
  REQUIRE(png);
  CHECK(png->spec().format == OIIO::TypeDesc::UINT8);
  png->close();
  std::filesystem::remove_all(dir);
}

TEST_CASE("encodePng gives the bytes of the PNG file writeRenderImage writes", "[render][film]") {
  const RenderImage im = Renderer(sphereScene(17, 16)).render().image;
  TempDir dir;
  OutputDesc out;
  out.path = dir.file("sphere.png");
  writeRenderImage(im, out);
  std::ifstream file(out.path, std::ios::binary);
  const std::string written{std::istreambuf_iterator<char>(file), std::istreambuf_iterator<char>()};
  const std::string encoded = encodePng(im);
  CHECK(encoded.substr(0, 8) == "\x89PNG\r\n\x1a\n");
  CHECK(encoded == written);
  CHECK_THROWS_AS(encodePng(RenderImage{}), Error);
}

}  // namespace isospline::test
