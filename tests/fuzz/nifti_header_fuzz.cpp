// libFuzzer target: the NIfTI-1/2 header checks (parseNiftiHeader) and the geometry derived from
// them, on arbitrary bytes; what passes is what ITK's NIfTI-1 reader and our NIfTI-2 reader get.
#include <cmath>
#include <cstddef>
#include <cstdint>

#include "isospline/core/error.h"
#include "isospline/volume/nifti_header.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const isospline::NiftiHeader h = isospline::parseNiftiHeader(data, size, "fuzz.nii");
    if (h.dims[0] < 1 || h.dims[1] < 1 || h.dims[2] < 1 || h.voxOffset < 0) __builtin_trap();
    const isospline::NiftiGeometry g = isospline::niftiGeometry(h, "fuzz.nii");
    // An accepted header never yields a geometry that is not finite or has a zero spacing.
    for (int a = 0; a < 3; ++a)
      if (!(g.spacing[a] > 0) || !std::isfinite(g.spacing[a]) || !std::isfinite(g.origin[a])) __builtin_trap();
    if (!std::isfinite(g.direction.determinant())) __builtin_trap();
  } catch (const isospline::Error&) {
    // Refusing malformed input is the expected outcome.
  }
  return 0;
}
