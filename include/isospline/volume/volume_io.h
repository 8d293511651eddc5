// Reading every volume format into a Volume, and writing NRRD. Errors name the file.
//
// NRRD and raw are read natively in the core. NIfTI, MetaImage and DICOM go through ITK, which
// lives in isospline_itk (it links the core, not the other way round): that library installs its
// readers with registerItkReaders() (itk_reader.h), which main() and the test binary call.
#pragma once

#include <functional>
#include <optional>
#include <string>

#include "isospline/volume/load_options.h"
#include "isospline/core/error.h"
#include "isospline/volume/volume.h"

namespace isospline {

// From the command line's text: dims "nx,ny,nz", type "int16", endian "little"|"big", spacing
// "sx,sy,sz" (empty: 1,1,1). Throws Error naming the option at fault.
RawOptions makeRawOptions(const std::string& dims, const std::string& type, const std::string& endian,
                          const std::string& spacing, uint64_t offset);

// Chooses the reader by content and extension: .nrrd/.nhdr (native), .nii/.nii.gz, .mhd/.mha,
// a directory of DICOM files, raw with options. Throws Error("<file>", "<problem>").
Volume loadVolume(const std::string& path, const LoadOptions& options = {});

// The format loadVolume would use for `path` without raw options: "nrrd", "nifti" (NIfTI-1),
// "nifti2", "metaimage", "dicom", or "" when neither content nor extension tells.
std::string detectVolumeFormat(const std::string& path);

// NIfTI-2 single-file (.nii, .nii.gz), read natively (ITK 5.2 has NIfTI-1 only): sform, else
// qform, converted from RAS to LPS; scl_slope/scl_inter applied.
Volume readNifti2(const std::string& path);

// Reads headerless samples, x fastest, starting `offset` bytes into the file.
Volume readRawVolume(const std::string& path, const RawOptions& options);

// Counts NaN and Inf samples.
int64_t countNonfinite(const Volume& volume);
// The error loadVolume (and a reader by slices) gives for `count` NaN/Inf samples in `path`
// without allowNonfinite.
Error nonfiniteSamplesError(const std::string& path, int64_t count);
// Replaces every non-finite sample by the value of the nearest finite one (breadth-first over
// the 6-neighbourhood, so "nearest" in city-block distance); returns how many were replaced.
// Throws Error when no sample is finite.
int64_t replaceNonfinite(Volume& volume);

// Readers for formats the core does not implement, installed by another library (ITK).
using VolumeReader = std::function<Volume(const std::string& path)>;
void registerVolumeReader(const std::string& format, VolumeReader reader);

}  // namespace isospline
