// NIfTI-1 and NIfTI-2 headers, parsed and checked by our own code before any data is read and
// before ITK sees a NIfTI-1 file (a NaN sform aborts inside ITK/VNL). The parser does no IO, so
// the fuzz target tests/fuzz/nifti_header_fuzz.cpp reaches it directly.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "isospline/volume/nrrd.h"
#include "isospline/volume/volume.h"

namespace isospline {

struct NiftiHeader {
  int version = 1;         // 1 (348-byte header) or 2 (540 bytes)
  bool swapped = false;    // the header's byte order is not the host's
  bool twoFile = false;    // "ni1": data in the .img beside the .hdr
  int16_t datatype = 0;
  NrrdType type = NrrdType::UInt8;
  Dims dims{1, 1, 1};
  int64_t ndim = 3;
  double pixdim[8] = {};
  int64_t voxOffset = 0;   // bytes before the data (in the .img for two-file NIfTI-1)
  double sclSlope = 0, sclInter = 0;
  int32_t qformCode = 0, sformCode = 0;
  double quatern[3] = {}, qoffset[3] = {};
  double srow[3][4] = {};
};

constexpr std::size_t kNifti1HeaderSize = 348, kNifti2HeaderSize = 540;

// Parses `size` bytes (at least the whole header) of a NIfTI-1 or NIfTI-2 header; throws
// Error(file, ...) for anything we would not trust: a bad sizeof_hdr or magic (Analyze 7.5 is
// refused: it has no orientation), unsupported datatypes, dims out of range or more than 3-D,
// vox_offset inside the header, non-finite scaling, and a sform or qform (the ones whose codes
// are set) or pixdim that is not finite, zero or singular.
NiftiHeader parseNiftiHeader(const unsigned char* bytes, std::size_t size, const std::string& file);

// Geometry in LPS: the sform if sform_code > 0, else the qform (qfac = pixdim[0]), else pixdim
// with identity directions and origin 0; NIfTI's RAS converted by negating x and y.
struct NiftiGeometry {
  Vec3 spacing{1, 1, 1};
  Vec3 origin{0, 0, 0};
  Mat3 direction = Mat3::identity();
  bool fromXform = true;  // false: neither sform nor qform was set
};
NiftiGeometry niftiGeometry(const NiftiHeader& header, const std::string& file);

// Reads and checks the header of the NIfTI file `path` (.nii, .nii.gz, or a two-file .hdr whose
// data is the .img beside it), then checks that the data is all there: the file size for
// uncompressed data, a bounded streaming inflate (stopping at the declared size, checking the
// gzip checksum) for compressed data. Throws Error naming the file. Defined in nifti2.cpp.
NiftiHeader checkNiftiFile(const std::string& path);

// ITK's NIfTI-1 reader turns NaN voxels into 0 without a word: this rereads float/double data
// of `path` and puts every NaN/Inf back into `volume` (same index order), so loadVolume counts
// and refuses them as for every other format. No-op for integer types. Defined in nifti2.cpp.
void restoreNiftiNonfinite(const std::string& path, const NiftiHeader& header, Volume& volume);

}  // namespace isospline
