// Volume readers backed by ITK 5.2 + GDCM (library isospline_itk): NIfTI-1 (.nii, .nii.gz),
// MetaImage (.mhd + raw, .mha) and DICOM series (a directory, or one file). Only this header is
// visible to the rest of the project; ITK itself stays in src/itk/itk_reader.cpp.
#pragma once

#include <string>

#include "isospline/volume.h"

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
