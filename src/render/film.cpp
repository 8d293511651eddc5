#include "isospline/render/film.h"

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include <fmt/format.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <optional>
#include <ostream>

#include "isospline/core/atomic_file.h"
#include "isospline/core/error.h"
#include "isospline/volume/input_checks.h"

namespace isospline {

namespace {
std::string lowerExtension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return ext;
}

// The file's bytes, encoded in memory by OIIO for the formats that can write through an IOProxy
// (PNG, JPEG, TIFF, EXR in OIIO 2.4); nullopt for a format that cannot. `path` picks the format.
std::optional<std::vector<unsigned char>> encodeInMemory(const std::string& path, const OIIO::ImageSpec& spec,
                                                         OIIO::TypeDesc type, const void* pixels) {
  auto out = OIIO::ImageOutput::create(path);
  if (!out) throw Error(path, "cannot write this image format: " + OIIO::geterror());
  if (!out->supports("ioproxy")) return std::nullopt;
  std::vector<unsigned char> bytes;
  OIIO::Filesystem::IOVecOutput memory(bytes);
  if (!out->set_ioproxy(&memory) || !out->open(path, spec) || !out->write_image(type, pixels) || !out->close())
    throw Error(path, "write failed: " + out->geterror());
  return bytes;
}

// Encoded into memory, then written through a temporary file renamed over `path` when complete
// (core/atomic_file.h): OIIO's PNG writer ignores a full disk and reports success, so the bytes
// are written by us, where every error is seen. A format without in-memory output writes the
// temporary file itself (same extension, so OIIO picks the same format).
void writeWith(const std::string& path, const OIIO::ImageSpec& specIn, OIIO::TypeDesc type, const void* pixels) {
  OIIO::ImageSpec spec = specIn;
  spec.attribute("DateTime", "");  // OpenEXR output stamps the current time otherwise: same render, same bytes
  if (const auto bytes = encodeInMemory(path, spec, type, pixels)) {
    writeFileAtomically(path, [&](std::ostream& file) {
      file.write(reinterpret_cast<const char*>(bytes->data()), static_cast<std::streamsize>(bytes->size()));
    });
    return;
  }
  auto out = OIIO::ImageOutput::create(path);
  auto fail = [&] { return Error(path, "write failed: " + out->geterror()); };
  AtomicFile file(path);
  if (!out->open(file.path(), spec)) throw fail();
  if (!out->write_image(type, pixels)) throw fail();
  if (!out->close()) throw fail();
  file.commit();
}

// 8-bit formats carry the colour already composited over the background: RGB, sRGB-encoded.
// The one encoding of writeRenderImage's PNG/JPEG/TIFF files and of encodePng's bytes.
struct Srgb8 {
  OIIO::ImageSpec spec;
  std::vector<uint8_t> data;
};
Srgb8 toSrgb8(const RenderImage& image, const std::string& ext) {
  const std::size_t pixels = std::size_t(image.width) * std::size_t(image.height);
  Srgb8 out{OIIO::ImageSpec(image.width, image.height, 3, OIIO::TypeDesc::UINT8), std::vector<uint8_t>(pixels * 3)};
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, pixels, 4096), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t p = r.begin(); p != r.end(); ++p)
      for (int k = 0; k < 3; ++k) out.data[3 * p + k] = srgb8FromLinear(image.rgba[4 * p + k]);
  });
  out.spec.attribute("oiio:ColorSpace", "sRGB");
  out.spec.attribute("DateTime", "");
  if (ext == ".jpg" || ext == ".jpeg") out.spec.attribute("Compression", "jpeg:95");
  // PNG: zlib level 3 and no row filter instead of OIIO's level 6 with libpng's adaptive
  // filters. The encode is one thread and was most of write_s: on the large CT's 1024^2 skin
  // image 0.093 -> 0.024 s for a file 19% larger (bone: 0.032 -> 0.010 s and 11% smaller, the
  // flat background compresses as well unfiltered). docs/renderer.md, "Writing the image".
  constexpr int kPngFilterNone = 8;  // libpng's PNG_FILTER_NONE
  if (ext == ".png") out.spec.attribute("png:compressionLevel", 3), out.spec.attribute("png:filter", kPngFilterNone);
  return out;
}
}  // namespace

RenderImage RenderImage::blank(int width, int height) {
  RenderImage image;
  image.width = width;
  image.height = height;
  const std::size_t pixels = std::size_t(width) * std::size_t(height);
  try {
    image.rgba.assign(4 * pixels, 0.0f);
    image.depth.assign(pixels, std::numeric_limits<float>::infinity());
    image.normal.assign(3 * pixels, 0.0f);
    image.position.assign(3 * pixels, 0.0f);
    image.cell.assign(3 * pixels, -1);
  } catch (const std::bad_alloc&) {
    const std::size_t bytesPerPixel = (4 + 1 + 3 + 3) * sizeof(float) + 3 * sizeof(int32_t);  // the vectors above
    throw Error("image", fmt::format("out of memory allocating {} for the {}x{} film (RGBA and AOVs)",
                                     byteCountText(pixels * bytesPerPixel), width, height));
  }
  return image;
}

double srgbFromLinear(double linear) {
  const double c = std::clamp(linear, 0.0, 1.0);
  return c <= 0.0031308 ? 12.92 * c : 1.055 * std::pow(c, 1.0 / 2.4) - 0.055;
}

uint8_t srgb8FromLinearReference(float linear) {
  return uint8_t(std::lround(255.0 * srgbFromLinear(linear)));
}

namespace {

// A float is ordered like its bits for non-negative values: bisection over them finds, for each
// 8-bit level, the first float that reaches it.
float firstFloatReaching(int level) {
  uint32_t lo = 0, hi = std::bit_cast<uint32_t>(1.0f);  // level(0) = 0 < level <= 255 = level(1)
  while (lo + 1 < hi) {
    const uint32_t mid = lo + (hi - lo) / 2;
    if (srgb8FromLinearReference(std::bit_cast<float>(mid)) >= level) hi = mid;
    else lo = mid;
  }
  return std::bit_cast<float>(hi);
}

}  // namespace

uint8_t srgb8FromLinear(float linear) {
  // The reference rounds pow's result for every pixel (most of a large PNG's write time); it is
  // monotone in `linear`, so the level is the number of per-level thresholds at or below it,
  // found once by bisection on the reference itself: the same byte for every float (tested over
  // all floats in [0, 1]). NaN keeps the reference's path.
  static const std::array<float, 255> thresholds = [] {
    std::array<float, 255> t{};
    for (int level = 1; level <= 255; ++level) t[std::size_t(level - 1)] = firstFloatReaching(level);
    return t;
  }();
  if (std::isnan(linear)) return srgb8FromLinearReference(linear);
  return uint8_t(std::upper_bound(thresholds.begin(), thresholds.end(), linear) - thresholds.begin());
}

std::vector<std::string> exrChannelNames(const std::vector<std::string>& aovs) {
  for (const auto& aov : aovs)
    if (std::find(kAovNames.begin(), kAovNames.end(), aov) == kAovNames.end())
      throw Error("output.aovs", "unknown AOV '" + aov + "' (known: depth, normal, position, cell)");
  auto wanted = [&](const std::string& name) {
    return aovs.empty() || std::find(aovs.begin(), aovs.end(), name) != aovs.end();
  };
  std::vector<std::string> names{"R", "G", "B", "A"};
  if (wanted("depth")) names.push_back("depth");
  for (const char* group : {"normal", "position"})
    if (wanted(group))
      for (const char* axis : {".x", ".y", ".z"}) names.push_back(std::string(group) + axis);
  if (wanted("cell"))
    for (const char* axis : {".i", ".j", ".k"}) names.push_back(std::string("cell") + axis);
  return names;
}

void writeRenderImage(const RenderImage& image, const OutputDesc& output) {
  const std::string& path = output.path;
  const std::string ext = lowerExtension(path);
  const std::size_t pixels = std::size_t(image.width) * std::size_t(image.height);
  if (image.width <= 0 || image.height <= 0 || image.rgba.size() != 4 * pixels)
    throw Error(path, "empty or inconsistent image");

  if (ext == ".exr") {
    const auto names = exrChannelNames(output.aovs);
    const std::size_t channels = names.size();
    // Where each channel's value comes from, resolved once from its name (not per pixel): a
    // float or int array with 1 or 3 values per pixel, and the value of a miss when it is empty.
    struct Source {
      const float* floats = nullptr;
      const int32_t* ints = nullptr;
      int stride = 1, offset = 0;
      float missing = 0;
    };
    std::vector<Source> sources(channels);
    for (std::size_t n = 0; n < channels; ++n) {
      const std::string& name = names[n];
      const char last = name.back();
      Source& src = sources[n];
      src.offset = last == 'x' || last == 'i' ? 0 : (last == 'y' || last == 'j' ? 1 : 2);
      src.stride = 3;
      auto floats = [](const std::vector<float>& v) { return v.empty() ? nullptr : v.data(); };
      if (n < 4) src = {image.rgba.data(), nullptr, 4, int(n), 0};
      else if (name == "depth") src = {floats(image.depth), nullptr, 1, 0, INFINITY};
      else if (name.starts_with("normal.")) src.floats = floats(image.normal);
      else if (name.starts_with("position.")) src.floats = floats(image.position);
      else src.ints = image.cell.empty() ? nullptr : image.cell.data(), src.missing = -1;
    }
    std::vector<float> data(pixels * channels);
    for (std::size_t p = 0; p < pixels; ++p)
      for (std::size_t n = 0; n < channels; ++n) {
        const Source& src = sources[n];
        const std::size_t at = p * src.stride + src.offset;
        data[p * channels + n] = src.floats ? src.floats[at] : src.ints ? float(src.ints[at]) : src.missing;
      }
    OIIO::ImageSpec spec(image.width, image.height, int(channels), OIIO::TypeDesc::FLOAT);
    spec.channelnames = names;
    spec.alpha_channel = 3;
    spec.attribute("compression", "zip");
    spec.attribute("oiio:ColorSpace", "Linear");
    writeWith(path, spec, OIIO::TypeDesc::FLOAT, data.data());
    return;
  }

  if (ext != ".png" && ext != ".jpg" && ext != ".jpeg" && ext != ".tif" && ext != ".tiff")
    throw Error(path, "unknown image extension '" + ext + "' (use .png, .jpg, .tif or .exr)");
  // The same rule checkSceneFiles applies to scenes, for library callers.
  if (!output.aovs.empty()) throw Error(path, "AOVs need an .exr output");
  const Srgb8 srgb = toSrgb8(image, ext);
  writeWith(path, srgb.spec, OIIO::TypeDesc::UINT8, srgb.data.data());
}

std::string encodePng(const RenderImage& image) {
  const std::size_t pixels = std::size_t(image.width) * std::size_t(image.height);
  if (image.width <= 0 || image.height <= 0 || image.rgba.size() != 4 * pixels)
    throw Error("png", "empty or inconsistent image");
  const Srgb8 srgb = toSrgb8(image, ".png");
  const auto bytes = encodeInMemory("memory.png", srgb.spec, OIIO::TypeDesc::UINT8, srgb.data.data());
  if (!bytes) throw Error("png", "this OpenImageIO cannot encode PNG in memory");
  return std::string(bytes->begin(), bytes->end());
}

}  // namespace isospline
