// Writing a RenderImage (film) through OpenImageIO: 8-bit sRGB for PNG/JPEG/TIFF, linear float
// EXR with the AOV channels other tools read by name. writeRenderImage itself is declared in
// render/renderer.h (the renderer's contract).
#pragma once

#include <string>
#include <vector>

#include "isospline/render/renderer.h"

namespace isospline {

// IEC 61966-2-1 sRGB transfer function of a linear value (clamped to [0, 1]).
double srgbFromLinear(double linear);

// The EXR channel names for the requested AOVs, in the fixed order
// R G B A depth normal.x normal.y normal.z position.x position.y position.z cell.i cell.j cell.k;
// an empty request means all AOVs. Throws Error("output.aovs", ...) for an unknown name.
std::vector<std::string> exrChannelNames(const std::vector<std::string>& aovs);

}  // namespace isospline
