// How to read a volume file: the raw layout of headerless data and the non-finite policy. Plain
// data, apart from the readers (volume_io.h), so that scene descriptions can hold it.
#pragma once

#include <cstdint>
#include <optional>

#include "isospline/core/math.h"
#include "isospline/volume/volume.h"

namespace isospline {

// Headerless data: `--raw nx,ny,nz --type int16 --endian little --spacing sx,sy,sz --offset B`.
struct RawOptions {
  Dims dims{0, 0, 0};
  VoxelType type = VoxelType::UInt8;
  bool bigEndian = false;
  Vec3 spacing{1, 1, 1};
  uint64_t offset = 0;

  bool operator==(const RawOptions&) const = default;
};

struct LoadOptions {
  std::optional<RawOptions> raw;  // set: read `path` as raw with these options
  bool allowNonfinite = false;    // replace NaN/Inf by the nearest finite neighbour, with a warning

  bool operator==(const LoadOptions&) const = default;
};

}  // namespace isospline
