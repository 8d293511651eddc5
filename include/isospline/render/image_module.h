// The OpenImageIO writer of the image formats other than PNG (EXR with AOVs, JPEG, TIFF), in a
// module loaded on first use (dlopen) instead of linked into every program: Debian's
// OpenImageIO pulls in ~260 shared libraries, 0.18 s at each start of the command line (most of
// `isospline info`, or of a small render), and most runs write PNG (render/png_encoder.h).
// docs/renderer.md, "Writing the image".
#pragma once

#include <string>
#include <vector>

namespace isospline {

// One image of interleaved pixels, for the module. Plain data: the module shares no code (and
// no exception types) with the library.
struct ImageFileRequest {
  std::string path;         // picks the format by its extension
  std::string writePath;    // where a format that cannot encode in memory writes its file
  int width = 0, height = 0, channels = 0;
  bool floatPixels = false;  // float, else 8-bit unsigned
  const void* pixels = nullptr;
  std::vector<std::string> channelNames;  // empty: the format's defaults
  int alphaChannel = -1;
  std::string colorSpace;   // OpenImageIO's "oiio:ColorSpace": "sRGB" or "Linear"
  std::string compression;  // "zip", "jpeg:95", or empty
};

// The module's entry point, exported as kImageModuleEntry. Returns 0 with the file's bytes in
// `memory`, 1 after writing the file at request.writePath itself, or -1 with `error` set.
using EncodeImageFunction = int(const ImageFileRequest& request, std::vector<unsigned char>& memory,
                                std::string& error);
inline constexpr const char* kImageModuleEntry = "isospline_encode_image_v1";
inline constexpr const char* kImageModuleFile = "isospline_image_oiio.so";

// The module's encoder, loaded once (thread-safe): from $ISOSPLINE_IMAGE_MODULE alone when it is
// set (a path), else the first that loads of: beside the program or shared object holding this
// library, the build tree's copy, then by name on the loader's path. Throws Error naming `path` (the image asked for) and
// each place tried when none loads.
EncodeImageFunction& imageModuleEncoder(const std::string& path);

}  // namespace isospline
