#include "isospline/render/film.h"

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
#include "isospline/render/image_module.h"
#include "isospline/render/png_encoder.h"
#include "isospline/volume/input_checks.h"

namespace isospline {

namespace {
std::string lowerExtension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return ext;
}

// The file's bytes written through a temporary file renamed over its target when complete
// (core/atomic_file.h), so that a failed write never leaves a half-written image.
void writeBytes(AtomicFile& file, const std::vector<unsigned char>& bytes) {
  writeFileAtomically(file, [&](std::ostream& out) {
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  });
}

// A format other than PNG, through the image module (render/image_module.h). It encodes in
// memory where the format can, and the bytes are written here, where every error is seen
// (OpenImageIO's PNG writer ignored a full disk and reported success); a format without
// in-memory output writes the temporary file itself (same extension, so the same format).
void writeWithModule(ImageFileRequest request) {
  EncodeImageFunction& encode = imageModuleEncoder(request.path);
  AtomicFile file(request.path);
  request.writePath = file.path();
  std::vector<unsigned char> memory;
  std::string error;
  const int status = encode(request, memory, error);
  if (status < 0) throw Error(request.path, error);
  if (status == 0) writeBytes(file, memory);  // the bytes, into the temporary the module did not use
  else file.commit();  // the module wrote the temporary itself
}

// 8-bit formats carry the colour already composited over the background: RGB, sRGB-encoded.
// The one conversion of writeRenderImage's PNG/JPEG/TIFF files and of encodePng's bytes.
std::vector<uint8_t> toSrgb8(const RenderImage& image) {
  const std::size_t pixels = std::size_t(image.width) * std::size_t(image.height);
  std::vector<uint8_t> out(pixels * 3);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, pixels, 4096), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t p = r.begin(); p != r.end(); ++p)
      for (int k = 0; k < 3; ++k) out[3 * p + k] = srgb8FromLinear(image.rgba[4 * p + k]);
  });
  return out;
}
}  // namespace

RenderImage RenderImage::blank(int width, int height, bool aovs) {
  RenderImage image;
  image.width = width;
  image.height = height;
  const std::size_t pixels = std::size_t(width) * std::size_t(height);
  try {
    image.rgba.assign(4 * pixels, 0.0f);
    if (aovs) {
      image.depth.assign(pixels, std::numeric_limits<float>::infinity());
      image.normal.assign(3 * pixels, 0.0f);
      image.position.assign(3 * pixels, 0.0f);
      image.cell.assign(3 * pixels, -1);
    }
  } catch (const std::bad_alloc&) {
    // The vectors above, per pixel.
    const std::size_t bytesPerPixel = 4 * sizeof(float) + (aovs ? (1 + 3 + 3) * sizeof(float) + 3 * sizeof(int32_t) : 0);
    throw Error("image", fmt::format("out of memory allocating {} for the {}x{} film ({})",
                                     byteCountText(pixels * bytesPerPixel), width, height,
                                     aovs ? "RGBA and AOVs" : "RGBA"));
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
  // all floats in [0, 1] near every level change). NaN keeps the reference's path.
  static const std::array<float, 255> thresholds = [] {
    std::array<float, 255> t{};
    for (int level = 1; level <= 255; ++level) t[std::size_t(level - 1)] = firstFloatReaching(level);
    return t;
  }();
  // And instead of a search per channel, a table by the float's bits: the level at the first
  // float of each run of 2^14 consecutive floats of [0, 1], and the next threshold decides the
  // rest. That needs at most one threshold inside a run, which holds with a wide margin (runs are
  // 2^-10 wide at most, levels at least 3e-4 apart in the linear part, 8e-3 near 1) and is checked
  // here; if it did not hold, the search would be used.
  constexpr int kRunBits = 14;
  struct RunTable {
    std::vector<uint8_t> level;
    bool usable = true;
  };
  static const RunTable runs = [] {
    RunTable table;
    const uint32_t lastRun = std::bit_cast<uint32_t>(1.0f) >> kRunBits;
    table.level.resize(lastRun + 1);
    std::size_t next = 0;  // thresholds[0 .. next) are at or below the run's first float
    for (uint32_t run = 0; run <= lastRun; ++run) {
      const float first = std::bit_cast<float>(run << kRunBits);
      while (next < thresholds.size() && thresholds[next] <= first) ++next;
      table.level[run] = uint8_t(next);
      const float last = std::bit_cast<float>((run << kRunBits) | ((1u << kRunBits) - 1));
      if (next + 1 < thresholds.size() && thresholds[next + 1] <= last) table.usable = false;
    }
    return table;
  }();
  if (std::isnan(linear)) return srgb8FromLinearReference(linear);
  if (!(linear > 0.0f)) return 0;      // -0, negatives: clamped to 0
  if (linear >= 1.0f) return 255;      // clamped to 1
  if (!runs.usable) return uint8_t(std::upper_bound(thresholds.begin(), thresholds.end(), linear) - thresholds.begin());
  const std::size_t level = runs.level[std::bit_cast<uint32_t>(linear) >> kRunBits];
  return uint8_t(level + (level < thresholds.size() && linear >= thresholds[level]));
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

bool outputNeedsAovs(const OutputDesc& output) { return lowerExtension(output.path) == ".exr"; }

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
    ImageFileRequest request;
    request.path = path;
    request.width = image.width;
    request.height = image.height;
    request.channels = int(channels);
    request.floatPixels = true;
    request.pixels = data.data();
    request.channelNames = names;
    request.alphaChannel = 3;
    request.colorSpace = "Linear";
    request.compression = "zip";
    writeWithModule(std::move(request));
    return;
  }

  if (ext != ".png" && ext != ".jpg" && ext != ".jpeg" && ext != ".tif" && ext != ".tiff")
    throw Error(path, "unknown image extension '" + ext + "' (use .png, .jpg, .tif or .exr)");
  // The same rule checkSceneFiles applies to scenes, for library callers.
  if (!output.aovs.empty()) throw Error(path, "AOVs need an .exr output");
  const std::vector<uint8_t> srgb = toSrgb8(image);
  if (ext == ".png") {
    AtomicFile file(path);
    writeBytes(file, encodePngRgb8(image.width, image.height, srgb.data(), path));
    return;
  }
  ImageFileRequest request;
  request.path = path;
  request.width = image.width;
  request.height = image.height;
  request.channels = 3;
  request.pixels = srgb.data();
  request.colorSpace = "sRGB";
  if (ext == ".jpg" || ext == ".jpeg") request.compression = "jpeg:95";
  writeWithModule(std::move(request));
}

std::string encodePng(const RenderImage& image) {
  const std::size_t pixels = std::size_t(image.width) * std::size_t(image.height);
  if (image.width <= 0 || image.height <= 0 || image.rgba.size() != 4 * pixels)
    throw Error("png", "empty or inconsistent image");
  const std::vector<unsigned char> bytes = encodePngRgb8(image.width, image.height, toSrgb8(image).data(), "png");
  return std::string(bytes.begin(), bytes.end());
}

}  // namespace isospline
