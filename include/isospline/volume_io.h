// Reading every volume format into a Volume, and writing NRRD (issue 3). Errors name the file.
#pragma once

#include <optional>
#include <string>

#include "isospline/volume.h"

namespace isospline {

// Headerless data: `--raw nx,ny,nz --type int16 --endian little --spacing sx,sy,sz --offset B`.
struct RawOptions {
  Dims dims{0, 0, 0};
  VoxelType type = VoxelType::UInt8;
  bool bigEndian = false;
  Vec3 spacing{1, 1, 1};
  uint64_t offset = 0;
};

struct LoadOptions {
  std::optional<RawOptions> raw;  // set: read `path` as raw with these options
  bool allowNonfinite = false;    // replace NaN/Inf by the nearest finite neighbour, with a warning
};

// Chooses the reader by content and extension: .nrrd/.nhdr (native), .nii/.nii.gz, .mhd/.mha,
// a directory of DICOM files, raw with options. Throws Error("<file>", "<problem>").
Volume loadVolume(const std::string& path, const LoadOptions& options = {});

void writeNrrd(const Volume& volume, const std::string& path, bool gzip = true);

}  // namespace isospline
