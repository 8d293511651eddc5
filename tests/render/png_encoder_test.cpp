// The libpng encoder of the 8-bit outputs: pixels read back exactly by an independent decoder
// (OpenImageIO's), tagged sRGB, written with no row filter (the speed setting of
// docs/renderer.md), and a clear error for an empty image.
#include <catch2/catch.hpp>

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>
#include <zlib.h>

#include <cstdint>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "isospline/core/error.h"
#include "isospline/render/png_encoder.h"

namespace isospline::test {
namespace {

uint32_t bigEndian32(const unsigned char* p) { return uint32_t(p[0]) << 24 | uint32_t(p[1]) << 16 | uint32_t(p[2]) << 8 | p[3]; }

struct Chunk {
  std::string type;
  std::vector<unsigned char> data;
};

// The chunks of a PNG file (after its 8-byte signature), by the format's own layout.
std::vector<Chunk> chunksOf(const std::vector<unsigned char>& png) {
  std::vector<Chunk> chunks;
  REQUIRE(png.size() >= 8);
  REQUIRE(std::memcmp(png.data(), "\x89PNG\r\n\x1a\n", 8) == 0);
  std::size_t at = 8;
  while (at + 12 <= png.size()) {
    const uint32_t length = bigEndian32(&png[at]);
    REQUIRE(at + 12 + length <= png.size());
    chunks.push_back({std::string(reinterpret_cast<const char*>(&png[at + 4]), 4),
                      std::vector<unsigned char>(png.begin() + long(at + 8), png.begin() + long(at + 8 + length))});
    at += 12 + length;
  }
  REQUIRE(at == png.size());
  return chunks;
}

}  // namespace

TEST_CASE("PNG encoder: exact pixels, sRGB, unfiltered rows", "[film][png]") {
  const int width = 37, height = 23;  // odd sizes: no row padding assumed
  std::vector<uint8_t> rgb(std::size_t(width) * height * 3);
  std::mt19937 random(7);
  for (auto& v : rgb) v = uint8_t(random() & 0xff);
  const std::vector<unsigned char> png = encodePngRgb8(width, height, rgb.data(), "test.png");

  // Decoded by OpenImageIO from memory.
  std::vector<unsigned char> copy = png;
  OIIO::Filesystem::IOMemReader reader(copy.data(), copy.size());
  auto in = OIIO::ImageInput::open("memory.png", nullptr, &reader);
  REQUIRE(in);
  const OIIO::ImageSpec& spec = in->spec();
  CHECK(spec.width == width);
  CHECK(spec.height == height);
  CHECK(spec.nchannels == 3);
  CHECK(spec.format == OIIO::TypeDesc::UINT8);
  std::vector<uint8_t> decoded(rgb.size());
  REQUIRE(in->read_image(0, 0, 0, 3, OIIO::TypeDesc::UINT8, decoded.data()));
  CHECK(decoded == rgb);

  // The chunks: IHDR (8-bit RGB), sRGB, then the image data; each row starts with filter 0.
  const auto chunks = chunksOf(png);
  REQUIRE(chunks.front().type == "IHDR");
  CHECK(bigEndian32(&chunks.front().data[0]) == uint32_t(width));
  CHECK(chunks.front().data[8] == 8);  // bit depth
  CHECK(chunks.front().data[9] == 2);  // colour type RGB
  bool srgb = false;
  std::vector<unsigned char> compressed;
  for (const auto& c : chunks) {
    srgb = srgb || c.type == "sRGB";
    if (c.type == "IDAT") compressed.insert(compressed.end(), c.data.begin(), c.data.end());
  }
  CHECK(srgb);
  std::vector<unsigned char> raw(std::size_t(height) * (1 + 3 * width));
  uLongf rawSize = raw.size();
  REQUIRE(uncompress(raw.data(), &rawSize, compressed.data(), uLong(compressed.size())) == Z_OK);
  REQUIRE(rawSize == raw.size());
  for (int y = 0; y < height; ++y) CHECK(raw[std::size_t(y) * (1 + 3 * width)] == 0);
}

TEST_CASE("PNG encoder: an empty image is an error naming the output", "[film][png]") {
  const uint8_t pixel[3] = {1, 2, 3};
  CHECK_THROWS_WITH(encodePngRgb8(0, 4, pixel, "out.png"), Catch::Contains("out.png") && Catch::Contains("empty"));
  CHECK_THROWS_AS(encodePngRgb8(4, 4, nullptr, "out.png"), Error);
}

}  // namespace isospline::test
