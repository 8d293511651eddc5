// MetaImage (.mhd/.mha) headers, parsed and checked by our own code before ITK's MetaIO reads the
// data: MetaIO only prints "data not read completely" for a short or corrupt file and returns
// success, leaving zeros or uninitialised memory in the volume. The parser does no IO, so the
// fuzz target tests/fuzz/metaimage_header_fuzz.cpp reaches it directly.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "isospline/volume/volume.h"

namespace isospline {

struct MetaImageHeader {
  int ndims = 0;
  Dims dims{1, 1, 1};
  uint64_t elementSize = 0;  // bytes of one component
  bool compressed = false;
  int64_t compressedSize = -1;  // CompressedDataSize, -1 when absent
  int64_t headerSize = 0;       // HeaderSize: bytes to skip in a data file; -1 = data ends the file
  std::string dataFile;         // "LOCAL", a name, "LIST" or a pattern (first word)
  std::vector<std::string> dataFileArgs;  // the remaining words of ElementDataFile
  std::vector<std::string> listFiles;     // the file names after "ElementDataFile = LIST"
  std::size_t dataOffset = 0;   // bytes through the ElementDataFile line (LOCAL data starts here)
};

// Parses the header `text` (the file's first bytes; everything after the ElementDataFile line
// is data, except the names of a LIST). Throws Error(file, ...) for: missing or malformed NDims,
// DimSize, ElementType or ElementDataFile; dims not positive or more than 3 non-trivial axes;
// several channels; an ElementSpacing/ElementSize, Offset/Origin/Position or TransformMatrix/
// Rotation/Orientation that is not finite, has a zero spacing or is singular.
MetaImageHeader parseMetaImageHeader(std::string_view text, const std::string& file);

// Reads and checks the header at `path`, then checks each data file it names: a regular file
// (a FIFO, device or directory is refused, never opened), holding the declared bytes (file size
// for raw data; a bounded streaming inflate that must deliver all of it, intact, for compressed
// data). Throws Error naming the file at fault.
MetaImageHeader checkMetaImageFile(const std::string& path);

}  // namespace isospline
