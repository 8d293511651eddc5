#include "isospline/volume/volume.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <limits>

#include "isospline/core/error.h"
#include "isospline/core/min_max.h"

namespace isospline {

namespace {
std::string fmtNumber(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%.6g", v);
  return text;
}
}  // namespace

std::string_view voxelTypeName(VoxelType type) {
  switch (type) {
    case VoxelType::UInt8: return "uint8";
    case VoxelType::Int8: return "int8";
    case VoxelType::UInt16: return "uint16";
    case VoxelType::Int16: return "int16";
    case VoxelType::UInt32: return "uint32";
    case VoxelType::Int32: return "int32";
    case VoxelType::Float32: return "float32";
    case VoxelType::Float64: return "float64";
  }
  return "unknown";
}

std::optional<VoxelType> parseVoxelType(std::string_view name) {
  for (VoxelType t : {VoxelType::UInt8, VoxelType::Int8, VoxelType::UInt16, VoxelType::Int16,
                      VoxelType::UInt32, VoxelType::Int32, VoxelType::Float32, VoxelType::Float64})
    if (voxelTypeName(t) == name) return t;
  return std::nullopt;
}

std::size_t voxelTypeSize(VoxelType type) {
  switch (type) {
    case VoxelType::UInt8:
    case VoxelType::Int8: return 1;
    case VoxelType::UInt16:
    case VoxelType::Int16: return 2;
    case VoxelType::UInt32:
    case VoxelType::Int32:
    case VoxelType::Float32: return 4;
    case VoxelType::Float64: return 8;
  }
  return 0;
}

uint64_t maxVolumeBytes() {
  if (const char* env = std::getenv("ISOSPLINE_MAX_VOLUME_BYTES")) {
    char* end = nullptr;
    unsigned long long v = std::strtoull(env, &end, 10);
    if (end != env && *end == '\0' && v > 0) return v;
  }
  return uint64_t{16} << 30;
}

int64_t checkedVoxelCount(const Dims& dims, std::size_t bytesPerVoxel, const std::string& file) {
  for (int a = 0; a < 3; ++a)
    if (dims[a] <= 0)
      throw Error(file, "dimension " + std::to_string(a) + " is " + std::to_string(dims[a]) +
                            ", must be positive");
  const uint64_t limit = maxVolumeBytes();
  uint64_t count = 1;
  for (int a = 0; a < 3; ++a) {
    const uint64_t d = static_cast<uint64_t>(dims[a]);
    if (count > std::numeric_limits<uint64_t>::max() / d)
      throw Error(file, "dimensions overflow a 64-bit voxel count");
    count *= d;
  }
  const uint64_t per = std::max<uint64_t>({bytesPerVoxel, sizeof(float), 1});
  if (count > limit / per)
    throw Error(file, std::to_string(dims[0]) + "x" + std::to_string(dims[1]) + "x" +
                          std::to_string(dims[2]) + " voxels need more than the " +
                          std::to_string(limit >> 20) + " MiB limit (ISOSPLINE_MAX_VOLUME_BYTES)");
  return static_cast<int64_t>(count);
}

void Volume::allocate(const Dims& d, const std::string& file) {
  allocateUninitialized(d, file);
  std::fill(samples.begin(), samples.end(), 0.0f);
}

void Volume::allocateUninitialized(const Dims& d, const std::string& file) {
  const int64_t n = checkedVoxelCount(d, sizeof(float), file);
  dims = d;
  try {
    samples.resize(static_cast<std::size_t>(n));  // default-initialised: unwritten
  } catch (const std::bad_alloc&) {
    throw outOfMemory(file, uint64_t(n) * sizeof(float),
                      "the " + std::to_string(d[0]) + "x" + std::to_string(d[1]) + "x" + std::to_string(d[2]) +
                          " float32 samples");
  }
}

Error outOfMemory(const std::string& file, uint64_t bytes, const std::string& what) {
  char size[32];
  std::snprintf(size, sizeof size, "%.1f MiB", double(bytes) / double(1 << 20));
  return Error(file, std::string("out of memory allocating ") + size + " for " + what);
}

std::pair<Vec3, Vec3> Volume::worldBounds() const {
  const Affine w = worldFromIndex();
  Vec3 lo{std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
          std::numeric_limits<double>::infinity()};
  Vec3 hi = -lo;
  for (int c = 0; c < 8; ++c) {
    Vec3 p{(c & 1) ? double(dims[0] - 1) : 0.0, (c & 2) ? double(dims[1] - 1) : 0.0,
           (c & 4) ? double(dims[2] - 1) : 0.0};
    Vec3 q = w.point(p);
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], q[a]);
      hi[a] = std::max(hi[a], q[a]);
    }
  }
  return {lo, hi};
}

std::pair<float, float> Volume::valueRange() const {
  if (sampleCount() == 0) return {0.0f, 0.0f};
  const auto range = parallelMinMax(values());
  if (range.first > range.second) return {data()[0], data()[0]};  // every sample NaN
  return range;
}

void Volume::validate() const {
  const std::string name = source.empty() ? "volume" : source;
  const int64_t n = checkedVoxelCount(dims, sizeof(float), name);
  if (hasSamples() && static_cast<int64_t>(sampleCount()) != n)
    throw Error(name, "holds " + std::to_string(sampleCount()) + " samples, dims say " +
                          std::to_string(n));
  checkGeometry(name);
}

void Volume::requireCells(const std::string& purpose) const {
  for (int a = 0; a < 3; ++a)
    if (dims[a] < 2)
      throw Error(source.empty() ? "volume" : source,
                  purpose + " needs at least 2 samples per axis (cells between them), dims are " + std::to_string(dims[0]) +
                      "x" + std::to_string(dims[1]) + "x" + std::to_string(dims[2]));
}

void Volume::checkGeometry(const std::string& name) const {
  // One rule for every format (issue 17): what a float32 ray tracer can represent. Embree's rays
  // and the index-space instance transform are float; a spacing of 1e-20 makes index-space
  // directions overflow its ray-validity bounds, and one of 1e15 loses the surface in rounding.
  auto fail = [&](const std::string& why) {
    throw Error(name, "geometry: " + why + " (spacings must be finite with magnitude in [" + fmtNumber(kMinSpacing) +
                          ", " + fmtNumber(kMaxSpacing) + "], the origin finite and within " +
                          fmtNumber(kMaxOriginExtents) + " volume sizes of 0, the directions finite and independent)");
  };
  for (int a = 0; a < 3; ++a)
    if (!std::isfinite(spacing[a]) || !(std::abs(spacing[a]) >= kMinSpacing && std::abs(spacing[a]) <= kMaxSpacing))
      fail("spacing along axis " + std::to_string(a) + " is " + fmtNumber(spacing[a]));
  if (!isFinite(origin)) fail("the origin is not finite");
  double lengths = 1;
  for (int c = 0; c < 3; ++c) {
    const Vec3 col = direction.column(c);
    if (!isFinite(col) || !(length(col) > 1e-6)) fail("direction column " + std::to_string(c) + " is zero or not finite");
    lengths *= length(col);
  }
  const double det = direction.determinant();
  if (!std::isfinite(det) || std::abs(det) < 1e-9 * lengths) fail("the direction matrix is singular");
  double extent = 0;
  for (int a = 0; a < 3; ++a) extent = std::max(extent, std::abs(spacing[a]) * double(std::max<int64_t>(dims[a] - 1, 1)));
  for (int a = 0; a < 3; ++a)
    if (std::abs(origin[a]) > kMaxOriginExtents * extent)
      fail("origin " + fmtNumber(origin[a]) + " along axis " + std::to_string(a) + " is too far from 0 for a volume " +
           fmtNumber(extent) + " across");
}

}  // namespace isospline
