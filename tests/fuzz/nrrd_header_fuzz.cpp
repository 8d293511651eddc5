// libFuzzer target: the NRRD header parser and the geometry derived from it, on arbitrary bytes.
// No file IO and no sample allocation happen here (the parser allocates in proportion to its
// input; the geometry step only checks sizes).
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "isospline/core/error.h"
#include "isospline/volume/nrrd.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    isospline::NrrdHeader header = isospline::parseNrrdHeader(text, "fuzz.nrrd");
    const isospline::NrrdGeometry g = isospline::nrrdGeometry(header, "fuzz.nrrd");
    (void)isospline::nrrdDataFilePaths(header, "dir");
    // The geometry must describe a usable grid whenever it is accepted.
    if (g.dims[0] <= 0 || g.dims[1] <= 0 || g.dims[2] <= 0) __builtin_trap();
    if (!(g.spacing.x > 0 && g.spacing.y > 0 && g.spacing.z > 0)) __builtin_trap();
  } catch (const isospline::Error&) {
    // Refusing malformed input is the expected outcome.
  }
  return 0;
}
