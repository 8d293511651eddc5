// libFuzzer target: the MetaImage header checks (parseMetaImageHeader) on arbitrary text; what
// passes is what ITK's MetaIO reader gets after our data-size checks.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "isospline/core/error.h"
#include "isospline/volume/metaimage_header.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const isospline::MetaImageHeader h = isospline::parseMetaImageHeader(text, "fuzz.mha");
    if (h.dims[0] < 1 || h.dims[1] < 1 || h.dims[2] < 1 || h.elementSize == 0 || h.dataFile.empty()) __builtin_trap();
    if (h.dataOffset > size) __builtin_trap();
  } catch (const isospline::Error&) {
    // Refusing malformed input is the expected outcome.
  }
  return 0;
}
