// Value statistics of a volume for `isospline info` and automatic isovalues.
#pragma once

#include "isospline/volume/volume.h"

namespace isospline {

struct VolumeStatistics {
  double min = 0, max = 0;
  double p1 = 0, p50 = 0, p99 = 0;  // percentiles
  bool hounsfield = false;          // the values look like CT Hounsfield units
};

// Percentiles interpolate linearly between order statistics (numpy's default): the p-th
// percentile of n values sits at rank p/100 (n-1). Exact for every size (a parallel radix select
// over the samples, no copy). The samples must be finite (loadVolume guarantees it). Hounsfield:
// units "HU", or a minimum in [-3100, -900] (air, padding) with a maximum of at least 200 (bone).
VolumeStatistics computeStatistics(const Volume& volume);

class VolumeSliceReader;
// The same statistics, bit for bit, of a volume file read slice by slice (volume_region.h): two
// passes over the file, one slice per worker in memory at a time, so `isospline info` on a CT of
// gigabytes costs about two reads of it and no whole copy. Non-finite samples are refused after
// the first pass with loadVolume's error (naming the file and their count).
VolumeStatistics computeStatistics(const VolumeSliceReader& reader);

// Suggested CT isovalues in HU (air/skin boundary, bone).
constexpr double kHounsfieldSkin = -500.0;
constexpr double kHounsfieldBone = 300.0;

}  // namespace isospline
