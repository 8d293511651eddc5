// The element structure of a DICOM file, walked by our own code before GDCM reads it: Debian's
// GDCM 3.0 is built with assertions, and a file with an unknown VR in its meta header, a broken
// item delimiter or a length that points past its parent aborts or crashes inside GDCM
// (docs/reliability.md). The walker does no IO of its own, so the fuzz target
// tests/fuzz/dicom_structure_fuzz.cpp reaches it directly.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>

namespace isospline {

enum class DicomKind {
  NotDicom,   // neither "DICM" at byte 128 nor a plausible first element: not a DICOM file at all
  Part10,     // preamble, "DICM", file meta group (0002,xxxx), then the data set
  MetaOnly,   // no preamble: the file starts with the meta group
  AcrNema,    // no preamble, no meta group: implicit VR little endian from byte 0
};

struct DicomStructure {
  DicomKind kind = DicomKind::NotDicom;
  std::string transferSyntax;   // (0002,0010) without padding; "" for ACR-NEMA
  bool explicitVr = false, bigEndian = false;
  bool hasPixelData = false;    // a top-level (7FE0,0010)
  bool encapsulated = false;    // its value is a sequence of fragments (compressed)
  uint64_t pixelDataBytes = 0;  // defined length of native pixel data, or the fragments' sum
  int elements = 0;             // elements walked, at every depth
};

// Reads `n` bytes at `offset` into `dst`; returns false when fewer exist.
using DicomByteReader = std::function<bool(uint64_t offset, void* dst, std::size_t n)>;

// Walks every element of a file of `size` bytes read through `read`: VRs valid (explicit
// syntaxes), every value inside the file and inside its parent, sequences and items closed by
// their delimiters or tiling their defined lengths, nesting at most 32 deep, encapsulated pixel
// data a sequence of fragments ending with a sequence delimiter. Throws Error(file, ...) naming
// the offset and tag of the first element it would not trust. A file that is not DICOM at all
// returns kind NotDicom (directories skip such files); deflated data sets are refused (their
// structure cannot be walked without inflating them).
DicomStructure checkDicomStructure(uint64_t size, const DicomByteReader& read, const std::string& file);

// The same over bytes in memory (the fuzz target, tests).
DicomStructure checkDicomStructure(const unsigned char* bytes, std::size_t size, const std::string& file);

// The same over the regular file `path` (pread; values are skipped, never read).
DicomStructure checkDicomFile(const std::string& path);

}  // namespace isospline
