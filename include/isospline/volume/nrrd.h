// NRRD (Teem's "nearly raw raster data", http://teem.sourceforge.net/nrrd/format.html): the
// header parser is separate from data reading so a fuzzer can reach it without files.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "isospline/core/math.h"
#include "isospline/volume/volume.h"

namespace isospline {

// Every NRRD scalar type: wider than VoxelType (int64/uint64 read as float64 source type).
enum class NrrdType { Int8, UInt8, Int16, UInt16, Int32, UInt32, Int64, UInt64, Float, Double };
std::size_t nrrdTypeSize(NrrdType type);
std::optional<NrrdType> parseNrrdType(std::string_view name);  // "short", "unsigned char", ...
VoxelType voxelTypeOf(NrrdType type);

enum class NrrdEncoding { Raw, Gzip, Ascii };

// Space axes as the file names them; worldFromSpace maps them into our LPS world.
struct NrrdHeader {
  int version = 0;  // NRRD000<version>
  int dimension = 0;
  std::vector<int64_t> sizes;
  NrrdType type = NrrdType::UInt8;
  NrrdEncoding encoding = NrrdEncoding::Raw;
  std::optional<bool> bigEndian;
  std::string space;                                  // canonical long name, empty when absent
  int spaceDimension = 0;                             // from `space` or `space dimension`
  std::vector<double> spacings;                       // empty when absent; NaN entries allowed
  std::vector<std::optional<Vec3>> spaceDirections;   // per axis; nullopt for "none"
  std::optional<Vec3> spaceOrigin;
  std::vector<std::string> dataFiles;                 // as written, empty: data attached
  std::optional<int> dataFileSubdim;
  int64_t lineSkip = 0;
  int64_t byteSkip = 0;                               // -1: data ends the file (raw only)
  std::string sampleUnits;
  std::map<std::string, std::string> keyValues;       // `key:=value` lines
  std::size_t dataOffset = 0;     // bytes up to and including the blank line ending the header
  bool sawBlankLine = false;      // false: the text was all header (a detached .nhdr)
  std::vector<std::string> warnings;  // lenient readings of spec deviations, for the caller
};

// Parses header text (the whole of a .nhdr, or the start of a .nrrd through its blank line; bytes
// after the blank line are ignored). Throws Error(file, ...) for a malformed or unsupported
// header. Does no IO and allocates only in proportion to `text`.
NrrdHeader parseNrrdHeader(std::string_view text, const std::string& file);

struct NrrdGeometry {
  Dims dims{1, 1, 1};
  Vec3 spacing{1, 1, 1};
  Vec3 origin{0, 0, 0};
  Mat3 direction = Mat3::identity();
};

// Geometry in our LPS world (space directions converted by the `space` field: RAS negates x and
// y, LAS y, 3D-left-handed z). Without space directions D is the identity and the origin the
// `space origin` or 0, and a warning is added. Checks the voxel count against memory.
NrrdGeometry nrrdGeometry(NrrdHeader& header, const std::string& file);

// The data files a header names, expanded (`LIST`, `fmt first last step`), relative to `dir`.
std::vector<std::string> nrrdDataFilePaths(const NrrdHeader& header, const std::string& dir);

// Reads and parses the header of a .nrrd or .nhdr file (no data).
NrrdHeader readNrrdHeaderFile(const std::string& path);

// Reads a .nrrd (attached) or .nhdr (detached) file. Warnings go through warn().
Volume readNrrd(const std::string& path);

// Writes `volume` as NRRD0004 with space LPS, space directions and space origin: attached for
// .nrrd, detached (data beside it in NAME.raw or NAME.raw.gz) for .nhdr; any other extension is
// an Error. `gzip` selects the gzip encoding. Samples are written in the source voxel type when
// every sample is exactly representable in it, else as float.
void writeNrrd(const Volume& volume, const std::string& path, bool gzip = true);

// File-name patterns with one integer conversion (%d, %0Nd, %i, %u), formatted by our own code
// (never printf): shared by NRRD `data file:` and MetaImage `ElementDataFile` patterns.
bool patternHasOneIntConversion(std::string_view fmt);
std::string formatPattern(std::string_view fmt, int64_t n);

}  // namespace isospline
