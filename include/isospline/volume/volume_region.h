// Reading one box of a volume file without reading the rest (a rank of the MPI front end reads
// only its brick and ghosts, docs/mpi.md): raw files and NRRD files with raw encoding in one data
// file are read by offset, row by row. Other formats (gzip NRRD, NIfTI, MetaImage, DICOM) can only
// be read whole; cropVolume then cuts a brick out of the whole volume.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "isospline/volume/bricks.h"
#include "isospline/volume/load_options.h"
#include "isospline/volume/nrrd.h"
#include "isospline/volume/volume.h"

namespace isospline {

// Where a file's samples lie, from its header alone.
struct VolumeLayout {
  Volume header;            // dims and geometry (no samples), source type, format, units, source
  std::string dataFile;     // the file holding the samples, x fastest
  uint64_t dataOffset = 0;  // bytes before the first sample
  NrrdType type = NrrdType::UInt8;
  bool bigEndian = false;
};

// The layout of `path` when its samples can be read by offset (raw options given, or a NRRD with
// raw encoding, one data file and no line skip); std::nullopt for a format that must be read
// whole. Checks, as the whole-file readers do, that the data file is a regular file holding every
// sample: a truncated file is an Error here on every rank, whichever brick it reads.
std::optional<VolumeLayout> readVolumeLayout(const std::string& path, const LoadOptions& options);

// The samples of `box` (inside layout.header.dims), as a Volume whose origin places its index
// space where the box sits in the whole volume's world.
Volume readVolumeRegion(const VolumeLayout& layout, const SampleBox& box);

// Whole z slices of a volume file read by offset, one at a time and from any thread (pread): what
// a pass that needs one slice of samples at a time reads instead of the whole volume (the
// renderer's fused read and prefilter, SplineField's slice constructor).
class VolumeSliceReader {
 public:
  explicit VolumeSliceReader(const VolumeLayout& layout);
  ~VolumeSliceReader();
  VolumeSliceReader(const VolumeSliceReader&) = delete;
  VolumeSliceReader& operator=(const VolumeSliceReader&) = delete;

  const Volume& header() const { return layout_.header; }
  // Slice k's nx * ny samples as float, x fastest, into `out`. Non-finite samples (float data) are
  // counted (nonfiniteSamples), not refused here: the caller decides, after the pass.
  void read(int64_t k, float* out) const;
  // Rows firstRow .. firstRow + rows - 1 of slice k (rows * nx samples), the same way.
  void readRows(int64_t k, int64_t firstRow, int64_t rows, float* out) const;
  int64_t nonfiniteSamples() const;

 private:
  VolumeLayout layout_;
  int fd_ = -1;
  mutable std::atomic<int64_t> nonfinite_{0};
};

// A volume file opened to be read one z slice at a time: its header (dims and geometry, no
// samples, validated) and the reader.
struct VolumeSlices {
  std::shared_ptr<Volume> header;
  std::unique_ptr<VolumeSliceReader> reader;
};
// Set when `path` can be read by offset (readVolumeLayout) and needs no pass over the whole
// volume (not options.allowNonfinite, whose replacement looks at a bad sample's neighbours);
// std::nullopt otherwise: then load it whole. The header's errors (a truncated file, bad
// geometry) are thrown here, as loadVolume throws them.
std::optional<VolumeSlices> openVolumeSlices(const std::string& path, const LoadOptions& options);

// The same box cut out of a volume in memory.
Volume cropVolume(const Volume& volume, const SampleBox& box);

// A volume's header for `box`: dims, the shifted origin, the rest unchanged; no samples.
Volume regionHeader(const Volume& whole, const SampleBox& box);

}  // namespace isospline
