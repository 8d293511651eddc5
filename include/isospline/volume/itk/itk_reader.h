// Volume readers backed by ITK 5.2 + GDCM (library isospline_itk): NIfTI-1 (.nii, .nii.gz),
// MetaImage (.mhd + raw, .mha) and DICOM series (a directory, or one file). Only this header is
// visible to the rest of the project; ITK itself stays in src/volume/itk/itk_reader.cpp.
#pragma once

#include <string>

#include "isospline/volume/volume.h"

namespace isospline {

// Installs the readers above into loadVolume() (volume_io.h) for the formats "nifti",
// "metaimage" and "dicom". Idempotent. main() and the test binary call it: a static initializer
// inside a static library would be dropped by the linker.
void registerItkReaders();

// The readers themselves; world space is LPS (ITK's convention, NIfTI's RAS converted).
Volume readNiftiWithItk(const std::string& path);
Volume readMetaImageWithItk(const std::string& path);
// `path` a directory (the series with most slices; a warning names the others) or one file.
Volume readDicomWithItk(const std::string& path);

}  // namespace isospline

#include <cstdint>
#include <vector>

namespace isospline {

// Test support: writes one single-frame DICOM slice (int16 CT, no rescale) so tests can build
// series with several UIDs, mixed sizes, compressed transfer syntaxes or no preamble without
// compiling against ITK themselves. Not used by the program.
enum class DicomTestEncoding {
  Uncompressed,  // ITK's default: implicit VR little endian, with preamble and meta header
  JpegLossless,          // 1.2.840.10008.1.2.4.70 (JPEG lossless, process 14 SV1)
  Jpeg2000Lossless,      // 1.2.840.10008.1.2.4.90
  AcrNema,               // implicit VR little endian, no preamble, no "DICM", no group 0002
  JpegLsLossless,        // 1.2.840.10008.1.2.4.80 (rewritten by GDCM from the uncompressed file)
  RleLossless,           // 1.2.840.10008.1.2.5 (likewise)
};
struct DicomTestSlice {
  int nx = 0, ny = 0;
  std::vector<int16_t> pixels;  // nx * ny, x fastest
  std::string seriesUid;
  Vec3 position;                // ImagePositionPatient (mm, LPS); orientation is the identity
  double pixelSpacing = 1.0;
  int instanceNumber = 1;
};
void writeDicomSliceForTests(const std::string& file, const DicomTestSlice& slice, DicomTestEncoding encoding);
// The Transfer Syntax UID (0002,0010) of a DICOM file, "" when it has no meta header.
std::string dicomTransferSyntaxForTests(const std::string& file);

}  // namespace isospline
