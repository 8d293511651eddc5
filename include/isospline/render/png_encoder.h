// PNG encoding of 8-bit sRGB images with libpng, without OpenImageIO: the PNG that every render,
// the viewer and the Python module write is the common case, and linking OpenImageIO into a
// program loads ~260 shared libraries at its start (0.18 s here, more than the whole render of a
// small volume). The other formats go through the image module (render/image_module.h).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace isospline {

// The PNG file's bytes for a width x height image of interleaved 8-bit RGB, rows top to bottom,
// tagged sRGB. Written for speed (zlib level 3, no row filter; docs/renderer.md, "Writing the
// image"). Throws Error naming `what` if libpng fails.
std::vector<unsigned char> encodePngRgb8(int width, int height, const uint8_t* rgb, const std::string& what);

}  // namespace isospline
