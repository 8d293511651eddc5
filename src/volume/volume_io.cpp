#include "isospline/volume/volume_io.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

#include <fcntl.h>
#include <unistd.h>

#include <zlib.h>

#include <algorithm>
#include <functional>
#include <limits>
#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>

#include "isospline/core/check.h"
#include "isospline/core/error.h"
#include "isospline/core/parse.h"
#include "isospline/volume/input_checks.h"
#include "isospline/volume/nrrd.h"
#include "sample_codec.h"

namespace isospline {

namespace fs = std::filesystem;

namespace {

std::map<std::string, VolumeReader>& readers() {
  static std::map<std::string, VolumeReader> r;
  return r;
}
std::mutex& readersMutex() {
  static std::mutex m;
  return m;
}

// The file name (without directories), lower-cased, so ".NII.GZ" matches like ".nii.gz".
std::string lowerFileName(const std::string& path) {
  std::string name = fs::path(path).filename().string();
  for (char& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return name;
}

// The first `n` bytes of the file, gunzipped when it is gzip.
std::string leadingBytes(const std::string& path, std::size_t n) {
  std::ifstream in(path, std::ios::binary);
  std::string head(n, '\0');
  in.read(head.data(), static_cast<std::streamsize>(n));
  head.resize(static_cast<std::size_t>(in.gcount()));
  if (head.size() >= 2 && static_cast<unsigned char>(head[0]) == 0x1f && static_cast<unsigned char>(head[1]) == 0x8b) {
    gzFile gz = gzopen(path.c_str(), "rb");
    if (!gz) return {};
    std::string out(n, '\0');
    const int got = gzread(gz, out.data(), static_cast<unsigned>(n));
    gzclose(gz);
    out.resize(got > 0 ? static_cast<std::size_t>(got) : 0);
    return out;
  }
  return head;
}

// NIfTI-1: magic "n+1\0" or "ni1\0" at byte 344; NIfTI-2: "n+2\0" / "ni2\0" at byte 4.
bool looksLikeNifti1(const std::string& head) {
  return head.size() >= 348 && (head.compare(344, 4, std::string("n+1\0", 4)) == 0 ||
                                head.compare(344, 4, std::string("ni1\0", 4)) == 0);
}
// An ACR-NEMA era file has no preamble or "DICM": it starts straight with its data set, implicit
// VR little endian, at the lowest group present, in practice 0008 (Identifying). Two elements of
// that group in ascending order with a short first value are required, so headerless raw data
// (which needs --raw anyway) is not taken for DICOM by one chance 08 00.
bool looksLikeAcrNema(const std::string& head) {
  auto u16 = [&](std::size_t at) { return unsigned(uint8_t(head[at])) | unsigned(uint8_t(head[at + 1])) << 8; };
  auto u32 = [&](std::size_t at) { return uint32_t(u16(at)) | uint32_t(u16(at + 2)) << 16; };
  if (head.size() < 16 || u16(0) != 0x0008) return false;
  const uint32_t firstLength = u32(4);
  if (firstLength > 256 || 8 + firstLength + 8 > head.size()) return false;
  const std::size_t next = 8 + firstLength;
  return u16(next) == 0x0008 && u16(next + 2) > u16(2);
}
bool looksLikeNifti2(const std::string& head) {
  return head.size() >= 8 && (head.compare(4, 4, std::string("n+2\0", 4)) == 0 ||
                              head.compare(4, 4, std::string("ni2\0", 4)) == 0);
}

}  // namespace

namespace {

// Three comma-separated numbers ("nx,ny,nz", "sx,sy,sz"), read by core/parse.h's parser.
std::vector<double> parseTriple(const std::string& text, const std::string& option) {
  const auto values = parseNumbers(text);
  if (!values) throw Error(option, "'" + text + "' is not a comma-separated list of 3 numbers");
  if (values->size() != 3) throw Error(option, "needs 3 comma-separated values, got '" + text + "'");
  return *values;
}

}  // namespace

RawOptions makeRawOptions(const std::string& dims, const std::string& type, const std::string& endian,
                          const std::string& spacing, uint64_t offset) {
  RawOptions raw;
  const auto d = parseTriple(dims, "--raw");
  for (int a = 0; a < 3; ++a) {
    if (d[a] < 1 || d[a] != std::floor(d[a]) || d[a] > 9.0e15)
      throw Error("--raw", "dimensions must be positive integers, got '" + dims + "'");
    raw.dims[a] = static_cast<int64_t>(d[a]);
  }
  const auto t = parseVoxelType(type);
  if (!t) throw Error("--type", "unknown voxel type '" + type + "' (uint8 int8 uint16 int16 uint32 int32 float32 float64)");
  raw.type = *t;
  if (endian == "little") raw.bigEndian = false;
  else if (endian == "big") raw.bigEndian = true;
  else throw Error("--endian", "must be little or big, got '" + endian + "'");
  if (!spacing.empty()) {
    const auto s = parseTriple(spacing, "--spacing");
    for (int a = 0; a < 3; ++a) {
      if (!(s[a] > 0)) throw Error("--spacing", "spacings must be positive, got '" + spacing + "'");
      raw.spacing[a] = s[a];
    }
  }
  raw.offset = offset;
  return raw;
}

void registerVolumeReader(const std::string& format, VolumeReader reader) {
  std::lock_guard lock(readersMutex());
  readers()[format] = std::move(reader);
}

std::string detectVolumeFormat(const std::string& path) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) return "dicom";
  requireRegularFile(path);  // never open a FIFO (it would block) or read a device
  const std::string head = leadingBytes(path, 548);
  if (head.rfind("NRRD000", 0) == 0) return "nrrd";
  if (looksLikeNifti2(head)) return "nifti2";
  if (looksLikeNifti1(head)) return "nifti";
  if (head.size() >= 132 && head.compare(128, 4, "DICM") == 0) return "dicom";
  if (looksLikeAcrNema(head)) return "dicom";
  for (const char* key : {"ObjectType", "NDims"})
    if (head.rfind(key, 0) == 0) return "metaimage";
  const std::string name = lowerFileName(path);
  if (name.ends_with(".nrrd") || name.ends_with(".nhdr")) return "nrrd";
  if (name.ends_with(".nii") || name.ends_with(".nii.gz")) return "nifti";
  if (name.ends_with(".mhd") || name.ends_with(".mha")) return "metaimage";
  if (name.ends_with(".dcm") || name.ends_with(".ima")) return "dicom";
  return "";
}

Volume readRawVolume(const std::string& path, const RawOptions& options) {
  const std::size_t typeSize = voxelTypeSize(options.type);
  const int64_t count = checkedVoxelCount(options.dims, typeSize, path);
  for (int a = 0; a < 3; ++a)
    if (!std::isfinite(options.spacing[a]) || options.spacing[a] <= 0)
      throw Error("--spacing", "must be three positive numbers");
  const uint64_t size = requireRegularFile(path);
  const uint64_t need = static_cast<uint64_t>(count) * typeSize;
  if (options.offset > size || size - options.offset < need)
    throw Error(path, "truncated: " + std::to_string(size > options.offset ? size - options.offset : 0) +
                          " bytes after offset " + std::to_string(options.offset) + ", " +
                          std::to_string(options.dims[0]) + "x" + std::to_string(options.dims[1]) + "x" +
                          std::to_string(options.dims[2]) + " " + std::string(voxelTypeName(options.type)) +
                          " needs " + std::to_string(need));
  if (size - options.offset > need)
    warn(path + ": " + std::to_string(size - options.offset - need) + " bytes after the raw data are ignored");
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw Error(path, std::string("cannot open: ") + std::strerror(errno));
  Volume volume;
  volume.format = "raw";
  volume.source = path;
  volume.sourceType = options.type;
  volume.spacing = options.spacing;
  try {
    volume.allocateUninitialized(options.dims, path);  // every sample is decoded below
    // Parallel blocks of large reads, decoded as they arrive: no second full-size buffer.
    detail::readSamplesParallel(fd, options.offset, static_cast<std::size_t>(count), detail::nrrdTypeOf(options.type),
                                options.bigEndian, volume.samples.data(), path);
  } catch (...) {
    ::close(fd);
    throw;
  }
  ::close(fd);
  return volume;
}

Error nonfiniteSamplesError(const std::string& path, int64_t count) {
  return Error(path, std::to_string(count) + " samples are NaN or Inf; --allow-nonfinite replaces them by the "
                     "nearest finite neighbour");
}

int64_t countNonfinite(const Volume& volume) {
  const std::span<const float> values = volume.values();
  return tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, values.size(), std::size_t(1) << 20), int64_t{0},
      [&](const tbb::blocked_range<std::size_t>& r, int64_t count) {
        for (std::size_t i = r.begin(); i != r.end(); ++i) count += !std::isfinite(values[i]);
        return count;
      },
      std::plus<int64_t>());
}

int64_t replaceNonfinite(Volume& volume) {
  CHECK(!volume.isView());  // it writes the samples: a view is read-only (volume.h)
  const std::size_t n = volume.samples.size();
  std::vector<unsigned char> known(n, 0);
  int64_t bad = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (std::isfinite(volume.samples[i])) known[i] = 1;
    else ++bad;
  }
  if (bad == 0) return 0;
  if (bad == static_cast<int64_t>(n))
    throw Error(volume.source.empty() ? "volume" : volume.source, "no sample is finite");
  // Multi-source breadth-first search: every finite sample seeds; each wave fills the
  // non-finite neighbours of the previous wave, copying the value it came from.
  std::vector<std::size_t> wave;
  const int64_t nx = volume.dims[0], ny = volume.dims[1], nz = volume.dims[2];
  auto neighbours = [&](std::size_t idx, auto&& visit) {
    const int64_t i = static_cast<int64_t>(idx) % nx, j = (static_cast<int64_t>(idx) / nx) % ny,
                  k = static_cast<int64_t>(idx) / (nx * ny);
    if (i > 0) visit(idx - 1);
    if (i + 1 < nx) visit(idx + 1);
    if (j > 0) visit(idx - nx);
    if (j + 1 < ny) visit(idx + nx);
    if (k > 0) visit(idx - nx * ny);
    if (k + 1 < nz) visit(idx + nx * ny);
  };
  for (std::size_t i = 0; i < n; ++i) {
    if (!known[i]) continue;
    bool bordersBad = false;
    neighbours(i, [&](std::size_t m) { bordersBad |= !known[m]; });
    if (bordersBad) wave.push_back(i);
  }
  std::vector<std::size_t> next;
  while (!wave.empty()) {
    next.clear();
    for (std::size_t i : wave)
      neighbours(i, [&](std::size_t m) {
        if (known[m]) return;
        known[m] = 1;
        volume.samples[m] = volume.samples[i];
        next.push_back(m);
      });
    wave.swap(next);
  }
  return bad;
}

Volume loadVolume(const std::string& path, const LoadOptions& options) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw Error(path, "no such file or directory");
  if (!fs::is_directory(path, ec)) requireRegularFile(path);  // a directory is a DICOM series
  Volume volume;
  // Readers name their large allocations (volumeOutOfMemory); anything else that fails to
  // allocate (a decode buffer, ITK's image) is still reported against the file.
  try {
    if (options.raw) {
      volume = readRawVolume(path, *options.raw);
    } else {
      const std::string format = detectVolumeFormat(path);
      if (format == "nrrd") {
        volume = readNrrd(path);
      } else if (format == "nifti2") {
        volume = readNifti2(path);
      } else if (format.empty()) {
        throw Error(path, "unknown volume format (not NRRD, NIfTI, MetaImage or DICOM); for headerless data give "
                          "--raw nx,ny,nz --type T [--endian little|big --spacing sx,sy,sz --offset BYTES]");
      } else {
        VolumeReader reader;
        {
          std::lock_guard lock(readersMutex());
          auto it = readers().find(format);
          if (it != readers().end()) reader = it->second;
        }
        if (!reader)
          throw Error(path, "reading " + format + " needs the ITK readers, which this program did not register "
                            "(registerItkReaders())");
        volume = reader(path);
      }
    }
  } catch (const std::bad_alloc&) {
    std::error_code sizeError;
    const auto bytes = fs::is_directory(path, sizeError) ? 0 : fs::file_size(path, sizeError);
    throw Error(path, "out of memory reading the volume" +
                          (sizeError || bytes == 0 ? std::string() : " (" + byteCountText(bytes) + " on disk)"));
  }
  if (volume.source.empty()) volume.source = path;
  const int64_t bad = countNonfinite(volume);
  if (bad > 0) {
    if (!options.allowNonfinite) throw nonfiniteSamplesError(path, bad);
    replaceNonfinite(volume);
    warn(path + ": replaced " + std::to_string(bad) + " NaN/Inf samples by their nearest finite neighbour");
  }
  volume.validate();
  return volume;
}

}  // namespace isospline
