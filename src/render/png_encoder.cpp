#include "isospline/render/png_encoder.h"

#include <png.h>

#include <memory>
#include <new>

#include "isospline/core/error.h"

namespace isospline {

std::vector<unsigned char> encodePngRgb8(int width, int height, const uint8_t* rgb, const std::string& what) {
  if (width <= 0 || height <= 0 || !rgb) throw Error(what, "empty image");
  // libpng's simplified API reports errors through the png_image instead of longjmp, so no C++
  // frame is jumped over. PNG_IMAGE_FLAG_FAST selects zlib level 3 and no row filter
  // (pngwrite.c, png_image_write_main): the settings this encoder had through OpenImageIO.
  png_image image{};
  image.version = PNG_IMAGE_VERSION;
  image.width = static_cast<png_uint_32>(width);
  image.height = static_cast<png_uint_32>(height);
  image.format = PNG_FORMAT_RGB;  // 8-bit, not linear: libpng writes an sRGB chunk
  image.flags = PNG_IMAGE_FLAG_FAST;
  const png_int_32 rowStride = 3 * width;
  // The bound on the encoded size, so one call encodes (a null buffer would only measure).
  png_alloc_size_t capacity = PNG_IMAGE_PNG_SIZE_MAX(image);
  std::unique_ptr<unsigned char[]> buffer;
  try {
    buffer.reset(new unsigned char[capacity]);  // uninitialised: libpng writes what it uses
  } catch (const std::bad_alloc&) {
    throw Error(what, "out of memory for the PNG encoder");
  }
  png_alloc_size_t size = capacity;
  if (!png_image_write_to_memory(&image, buffer.get(), &size, 0, rgb, rowStride, nullptr) || size > capacity) {
    const std::string message = image.message[0] ? image.message : "unknown libpng error";
    png_image_free(&image);
    throw Error(what, "PNG encoding failed: " + message);
  }
  return std::vector<unsigned char>(buffer.get(), buffer.get() + size);
}

}  // namespace isospline
