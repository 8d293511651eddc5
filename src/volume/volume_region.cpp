#include "isospline/volume/volume_region.h"

#include <fcntl.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <vector>

#include <fmt/format.h>

#include "isospline/core/error.h"
#include "isospline/volume/input_checks.h"
#include "isospline/volume/volume_io.h"
#include "sample_codec.h"

namespace isospline {

namespace fs = std::filesystem;

namespace {

void checkBoxInside(const SampleBox& box, const Dims& dims, const std::string& file) {
  for (int a = 0; a < 3; ++a)
    if (box.lo[a] < 0 || box.hi[a] < box.lo[a] || box.hi[a] >= dims[a])
      throw Error(file, fmt::format("region {}..{} of axis {} lies outside the {} samples there", box.lo[a], box.hi[a],
                                    a, dims[a]));
}

}  // namespace

Volume regionHeader(const Volume& whole, const SampleBox& box) {
  Volume v;
  v.dims = box.dims();
  v.spacing = whole.spacing;
  v.direction = whole.direction;
  v.origin = whole.worldFromIndex().point(Vec3{double(box.lo[0]), double(box.lo[1]), double(box.lo[2])});
  v.sourceType = whole.sourceType;
  v.format = whole.format;
  v.units = whole.units;
  v.source = whole.source;
  return v;
}

std::optional<VolumeLayout> readVolumeLayout(const std::string& path, const LoadOptions& options) {
  VolumeLayout layout;
  Volume& h = layout.header;
  bool dataAtEnd = false;
  h.source = path;
  if (options.raw) {
    const RawOptions& raw = *options.raw;
    checkedVoxelCount(raw.dims, voxelTypeSize(raw.type), path);
    h.dims = raw.dims;
    h.spacing = raw.spacing;
    h.sourceType = raw.type;
    h.format = "raw";
    layout.dataFile = path;
    layout.dataOffset = raw.offset;
    layout.type = detail::nrrdTypeOf(raw.type);
    layout.bigEndian = raw.bigEndian;
  } else {
    if (detectVolumeFormat(path) != "nrrd") return std::nullopt;
    NrrdHeader header = readNrrdHeaderFile(path);
    const NrrdGeometry geometry = nrrdGeometry(header, path);
    if (header.encoding != NrrdEncoding::Raw || header.dataFiles.size() > 1 || header.lineSkip != 0) return std::nullopt;
    for (const std::string& w : header.warnings) warn(path + ": " + w);  // as readNrrd gives them
    h.dims = geometry.dims;
    h.spacing = geometry.spacing;
    h.origin = geometry.origin;
    h.direction = geometry.direction;
    h.sourceType = voxelTypeOf(header.type);
    h.units = header.sampleUnits;
    h.format = "nrrd";
    layout.type = header.type;
    layout.bigEndian = header.bigEndian.value_or(false);
    if (header.dataFiles.empty()) {
      if (!header.sawBlankLine) throw Error(path, "no data: the header names no data file and has no blank line before data");
      layout.dataFile = path;
      layout.dataOffset = header.dataOffset;
    } else {
      layout.dataFile = nrrdDataFilePaths(header, fs::path(path).parent_path().string()).front();
    }
    dataAtEnd = header.byteSkip == -1;
    if (!dataAtEnd) layout.dataOffset += uint64_t(header.byteSkip);
  }
  const uint64_t need = uint64_t(h.voxelCount()) * nrrdTypeSize(layout.type);
  const uint64_t size = requireRegularFile(layout.dataFile, layout.dataFile == path ? std::string() : path);
  if (dataAtEnd) layout.dataOffset = size >= need ? size - need : 0;  // NRRD "byte skip: -1"
  if (layout.dataOffset > size || size - layout.dataOffset < need)
    throw Error(layout.dataFile,
                fmt::format("truncated: {} bytes of data after offset {}, the {}x{}x{} {} samples need {}",
                            size > layout.dataOffset ? size - layout.dataOffset : 0, layout.dataOffset, h.dims[0],
                            h.dims[1], h.dims[2], voxelTypeName(h.sourceType), need));
  h.checkGeometry(path);
  return layout;
}

Volume readVolumeRegion(const VolumeLayout& layout, const SampleBox& box) {
  const Volume& whole = layout.header;
  checkBoxInside(box, whole.dims, layout.dataFile);
  Volume volume = regionHeader(whole, box);
  volume.allocateUninitialized(box.dims(), layout.dataFile);  // every sample is read below
  const int fd = ::open(layout.dataFile.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw Error(layout.dataFile, std::string("cannot open: ") + std::strerror(errno));
  const std::size_t typeSize = nrrdTypeSize(layout.type);
  const Dims d = box.dims();
  // Whole rows of x are contiguous in the file: one read per (y, z) row of the box, or per z
  // slab when the box spans whole rows. Slabs in parallel, each first touching its own pages.
  const bool wholeRows = d[0] == whole.dims[0];
  const int64_t rowsPerRead = wholeRows ? d[1] : 1;
  const std::size_t readBytes = static_cast<std::size_t>(d[0] * rowsPerRead) * typeSize;
  try {
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, d[2]), [&](const tbb::blocked_range<int64_t>& r) {
      std::vector<unsigned char> bytes(readBytes);
      for (int64_t k = r.begin(); k != r.end(); ++k)
        for (int64_t j = 0; j < d[1]; j += rowsPerRead) {
          const int64_t gi = box.lo[0], gj = box.lo[1] + j, gk = box.lo[2] + k;
          const uint64_t first = uint64_t(gi + whole.dims[0] * (gj + whole.dims[1] * gk));
          detail::preadFully(fd, bytes.data(), bytes.size(), layout.dataOffset + first * typeSize, layout.dataFile);
          detail::decodeSamples(bytes.data(), bytes.size() / typeSize, layout.type, layout.bigEndian,
                                volume.samples.data() + volume.linearIndex(0, j, k));
        }
    });
  } catch (...) {
    ::close(fd);
    throw;
  }
  ::close(fd);
  return volume;
}

VolumeSliceReader::VolumeSliceReader(const VolumeLayout& layout) : layout_(layout) {
  fd_ = ::open(layout_.dataFile.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd_ < 0) throw Error(layout_.dataFile, std::string("cannot open: ") + std::strerror(errno));
}

VolumeSliceReader::~VolumeSliceReader() {
  if (fd_ >= 0) ::close(fd_);
}

void VolumeSliceReader::read(int64_t k, float* out) const { readRows(k, 0, layout_.header.dims[1], out); }

void VolumeSliceReader::readRows(int64_t k, int64_t firstRow, int64_t rows, float* out) const {
  const Dims& d = layout_.header.dims;
  if (k < 0 || k >= d[2]) throw Error(layout_.dataFile, fmt::format("slice {} of {} does not exist", k, d[2]));
  if (firstRow < 0 || rows < 0 || firstRow + rows > d[1])
    throw Error(layout_.dataFile, fmt::format("rows {} .. {} of a slice of {} do not exist", firstRow, firstRow + rows - 1, d[1]));
  const std::size_t count = static_cast<std::size_t>(d[0] * rows);
  const std::size_t typeSize = nrrdTypeSize(layout_.type);
  // The rows' file bytes in a per-thread buffer (32 KiB for 32 rows of 512 int16): they stay in
  // cache between the read and the decode.
  thread_local std::vector<unsigned char> bytes;
  bytes.resize(count * typeSize);
  const uint64_t first = uint64_t(k) * uint64_t(d[0] * d[1]) + uint64_t(firstRow * d[0]);
  detail::preadFully(fd_, bytes.data(), bytes.size(), layout_.dataOffset + first * typeSize, layout_.dataFile);
  detail::decodeSamples(bytes.data(), count, layout_.type, layout_.bigEndian, out);
  if (layout_.type == NrrdType::Float || layout_.type == NrrdType::Double) {
    int64_t bad = 0;
    for (std::size_t i = 0; i < count; ++i) bad += !std::isfinite(out[i]);
    if (bad) nonfinite_ += bad;
  }
}

int64_t VolumeSliceReader::nonfiniteSamples() const { return nonfinite_.load(); }

std::optional<VolumeSlices> openVolumeSlices(const std::string& path, const LoadOptions& options) {
  if (options.allowNonfinite) return std::nullopt;
  std::optional<VolumeLayout> layout = readVolumeLayout(path, options);
  if (!layout) return std::nullopt;
  VolumeSlices opened;
  opened.header = std::make_shared<Volume>(layout->header);
  opened.header->releaseSamples();
  opened.header->validate();
  opened.reader = std::make_unique<VolumeSliceReader>(*layout);
  return opened;
}

Volume cropVolume(const Volume& whole, const SampleBox& box) {
  checkBoxInside(box, whole.dims, whole.source);
  Volume volume = regionHeader(whole, box);
  volume.allocate(box.dims(), whole.source);
  const Dims d = box.dims();
  for (int64_t k = 0; k < d[2]; ++k)
    for (int64_t j = 0; j < d[1]; ++j) {
      const float* row = whole.data() + whole.linearIndex(box.lo[0], box.lo[1] + j, box.lo[2] + k);
      std::copy(row, row + d[0], volume.samples.data() + volume.linearIndex(0, j, k));
    }
  return volume;
}

}  // namespace isospline
