#include "isospline/film.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "isospline/error.h"

namespace isospline {

namespace {
std::string lowerExtension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return ext;
}

const std::vector<std::string> kAovNames{"depth", "normal", "position", "cell"};

void writeWith(const std::string& path, const OIIO::ImageSpec& spec, OIIO::TypeDesc type, const void* pixels) {
  auto out = OIIO::ImageOutput::create(path);
  if (!out) throw Error(path, "cannot write this image format: " + OIIO::geterror());
  if (!out->open(path, spec)) throw Error(path, out->geterror());
  if (!out->write_image(type, pixels)) throw Error(path, out->geterror());
  if (!out->close()) throw Error(path, out->geterror());
}
}  // namespace

double srgbFromLinear(double linear) {
  const double c = std::clamp(linear, 0.0, 1.0);
  return c <= 0.0031308 ? 12.92 * c : 1.055 * std::pow(c, 1.0 / 2.4) - 0.055;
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
    std::vector<float> data(pixels * channels);
    for (std::size_t p = 0; p < pixels; ++p) {
      float* out = &data[p * channels];
      std::size_t c = 0;
      for (int k = 0; k < 4; ++k) out[c++] = image.rgba[4 * p + k];
      for (std::size_t n = 4; n < channels; ++n) {
        const std::string& name = names[n];
        const int axis = name.back() == 'x' || name.back() == 'i' ? 0 : (name.back() == 'y' || name.back() == 'j' ? 1 : 2);
        if (name == "depth") out[c++] = image.depth.empty() ? INFINITY : image.depth[p];
        else if (name.rfind("normal.", 0) == 0) out[c++] = image.normal.empty() ? 0.f : image.normal[3 * p + axis];
        else if (name.rfind("position.", 0) == 0) out[c++] = image.position.empty() ? 0.f : image.position[3 * p + axis];
        else out[c++] = image.cell.empty() ? -1.f : float(image.cell[3 * p + axis]);
      }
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
  if (!output.aovs.empty()) warn(path + ": AOVs are written only to EXR files; ignoring them");
  // 8-bit formats carry the colour already composited over the background: RGB, sRGB-encoded.
  std::vector<uint8_t> data(pixels * 3);
  for (std::size_t p = 0; p < pixels; ++p)
    for (int k = 0; k < 3; ++k)
      data[3 * p + k] = uint8_t(std::lround(255.0 * srgbFromLinear(image.rgba[4 * p + k])));
  OIIO::ImageSpec spec(image.width, image.height, 3, OIIO::TypeDesc::UINT8);
  spec.attribute("oiio:ColorSpace", "sRGB");
  if (ext == ".jpg" || ext == ".jpeg") spec.attribute("Compression", "jpeg:95");
  writeWith(path, spec, OIIO::TypeDesc::UINT8, data.data());
}

}  // namespace isospline
