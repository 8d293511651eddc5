// The image module (include/isospline/render/image_module.h): OpenImageIO's writers, loaded by
// the library on first use. Errors come back as text; no exception leaves the module.
#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include <exception>

#include "isospline/render/image_module.h"

namespace {

OIIO::ImageSpec specOf(const isospline::ImageFileRequest& request) {
  OIIO::ImageSpec spec(request.width, request.height, request.channels,
                       request.floatPixels ? OIIO::TypeDesc::FLOAT : OIIO::TypeDesc::UINT8);
  if (!request.channelNames.empty()) spec.channelnames = request.channelNames;
  spec.alpha_channel = request.alphaChannel;
  if (!request.colorSpace.empty()) spec.attribute("oiio:ColorSpace", request.colorSpace);
  if (!request.compression.empty()) spec.attribute("compression", request.compression);
  spec.attribute("DateTime", "");  // OpenEXR stamps the current time otherwise: same render, same bytes
  return spec;
}

}  // namespace

extern "C" [[gnu::visibility("default")]] int isospline_encode_image_v1(const isospline::ImageFileRequest& request,
                                                                        std::vector<unsigned char>& memory,
                                                                        std::string& error) {
  try {
    const OIIO::ImageSpec spec = specOf(request);
    const OIIO::TypeDesc type = request.floatPixels ? OIIO::TypeDesc::FLOAT : OIIO::TypeDesc::UINT8;
    auto out = OIIO::ImageOutput::create(request.path);
    if (!out) {
      error = "cannot write this image format: " + OIIO::geterror();
      return -1;
    }
    // In memory where the format can (the library then writes the bytes, seeing every error:
    // OpenImageIO's PNG writer ignored a full disk), else straight to the temporary file.
    if (out->supports("ioproxy")) {
      OIIO::Filesystem::IOVecOutput proxy(memory);
      if (out->set_ioproxy(&proxy) && out->open(request.path, spec) && out->write_image(type, request.pixels) &&
          out->close())
        return 0;
    } else if (out->open(request.writePath, spec) && out->write_image(type, request.pixels) && out->close()) {
      return 1;
    }
    error = "write failed: " + out->geterror();
    return -1;
  } catch (const std::exception& e) {
    error = std::string("write failed: ") + e.what();
    return -1;
  }
}
