// libFuzzer target: the DICOM element walker (checkDicomStructure) on arbitrary bytes; what it
// accepts is what GDCM is given, so it must never crash, loop or accept a value outside the file.
#include <cstddef>
#include <cstdint>

#include "isospline/core/error.h"
#include "isospline/volume/dicom_structure.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const isospline::DicomStructure s = isospline::checkDicomStructure(data, size, "fuzz.dcm");
    if (s.pixelDataBytes > size) __builtin_trap();
  } catch (const isospline::Error&) {
    // Refusing malformed input is the expected outcome.
  }
  return 0;
}
