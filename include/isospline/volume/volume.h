// A scalar volume on a regular grid: float32 samples with x fastest, and the geometry that places
// index space in world space (docs/conventions.md, "Coordinates"):
//   p_world = origin + D * diag(spacing) * p_index.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "isospline/core/check.h"
#include "isospline/core/default_init_allocator.h"
#include "isospline/core/math.h"

namespace isospline {

// The voxel type a file stored before conversion to float32.
enum class VoxelType { UInt8, Int8, UInt16, Int16, UInt32, Int32, Float32, Float64 };

std::string_view voxelTypeName(VoxelType type);  // "uint8" ... "float64"
std::optional<VoxelType> parseVoxelType(std::string_view name);
std::size_t voxelTypeSize(VoxelType type);

using Dims = std::array<int64_t, 3>;

// Refuses (Error naming `file`) dims that are not positive or whose voxel count times
// bytesPerVoxel overflows 64 bits or exceeds what this process may allocate. Called before any
// allocation, so an absurd header never reaches `new`.
int64_t checkedVoxelCount(const Dims& dims, std::size_t bytesPerVoxel, const std::string& file);

// The largest volume in bytes we agree to hold (float32 samples): 16 GiB by default,
// ISOSPLINE_MAX_VOLUME_BYTES overrides it.
uint64_t maxVolumeBytes();

// Limits of checkGeometry: what float32 rays and Embree's ray-validity bounds can represent.
constexpr double kMinSpacing = 1e-9, kMaxSpacing = 1e9, kMaxOriginExtents = 1e6;

class Error;
// An Error(file, "out of memory allocating N MiB for <what>"), for readers that catch
// std::bad_alloc around their large allocations.
Error outOfMemory(const std::string& file, uint64_t bytes, const std::string& what);

// The samples are either owned (`samples`, what every reader fills) or a read-only view of memory
// held elsewhere (a front end's array, e.g. a numpy buffer from Python: no copy), kept alive by
// the view's owner for as long as any copy of the Volume lives. Code that reads samples goes
// through data() and sampleCount(), which serve both; only code filling a volume it allocated
// writes `samples` (or the non-const at()).
// resize() leaves samples unwritten (allocateUninitialized); assign and push_back write as usual.
using SampleVector = std::vector<float, DefaultInitAllocator<float>>;

struct Volume {
  Dims dims{0, 0, 0};
  SampleVector samples;  // x fastest, then y, then z; empty for a view
  Vec3 spacing{1, 1, 1};
  Vec3 origin{0, 0, 0};
  Mat3 direction = Mat3::identity();  // columns: world directions of the index axes
  VoxelType sourceType = VoxelType::Float32;
  std::string format;  // "nrrd", "nifti", "metaimage", "dicom", "raw", "generated"
  std::string units;   // e.g. "HU", "mm"; empty when unknown
  std::string source;  // file or generator the samples came from

  int64_t voxelCount() const { return dims[0] * dims[1] * dims[2]; }

  // The samples whichever way they are held.
  const float* data() const { return view_ ? view_ : samples.data(); }
  std::size_t sampleCount() const { return view_ ? viewCount_ : samples.size(); }
  // Every sample, x fastest, owned or viewed: what whole-volume passes read.
  std::span<const float> values() const { return {data(), sampleCount()}; }
  bool isView() const { return view_ != nullptr; }
  // Makes this volume a view of `count` samples at `data` (x fastest, as `samples`), releasing
  // owned samples; `owner` keeps the memory alive (shared by copies of the Volume).
  void setView(const float* data, std::size_t count, std::shared_ptr<const void> owner) {
    samples = {};
    view_ = data;
    viewCount_ = count;
    viewOwner_ = std::move(owner);
  }
  // Frees the samples (owned, or lets go of a view) for good, keeping the header: dims, geometry,
  // types, source. For an owner that has derived all it needs from them (a Renderer's
  // coefficients, RendererOptions::releaseSamples). Afterwards data() is null, sampleCount() 0,
  // hasSamples() false; validate() still checks the header.
  void releaseSamples() {
    SampleVector().swap(samples);
    view_ = nullptr;
    viewCount_ = 0;
    viewOwner_.reset();
    released_ = true;
  }
  bool hasSamples() const { return !released_; }

  std::size_t linearIndex(int64_t i, int64_t j, int64_t k) const {
    return static_cast<std::size_t>(i + dims[0] * (j + dims[1] * k));
  }
  float at(int64_t i, int64_t j, int64_t k) const { return data()[linearIndex(i, j, k)]; }
  float& at(int64_t i, int64_t j, int64_t k) {
    ISOSPLINE_CHECK(!view_);  // a view is read-only (a predictable branch: generators write through here)
    return samples[linearIndex(i, j, k)];
  }

  // Allocates zeroed samples for `dims` after checkedVoxelCount.
  void allocate(const Dims& d, const std::string& file = "volume");
  // The same without writing them: for a reader whose (parallel) decode writes every sample, so
  // each page is first touched by the thread that fills it.
  void allocateUninitialized(const Dims& d, const std::string& file = "volume");

  Affine worldFromIndex() const { return {direction * Mat3::diagonal(spacing), origin}; }
  Affine indexFromWorld() const { return worldFromIndex().inverse(); }
  // grad_world = (D diag(spacing))^-T grad_index
  Mat3 worldGradientFromIndexGradient() const {
    return (direction * Mat3::diagonal(spacing)).inverse().transposed();
  }

  // Axis-aligned world bounding box of the index box [0, n-1]^3 (all eight corners).
  std::pair<Vec3, Vec3> worldBounds() const;
  std::pair<float, float> valueRange() const;

  // Throws Error(source, ...) unless dims, spacing and direction describe a usable grid
  // (positive dims, samples.size() matching) and checkGeometry passes.
  void validate() const;
  // The one geometry rule of every reader (docs/reliability.md): spacings finite with magnitude
  // in [kMinSpacing, kMaxSpacing], the origin finite and within kMaxOriginExtents volume sizes
  // of 0, direction columns finite, non-zero and independent. Error(name, "geometry: ...").
  void checkGeometry(const std::string& name) const;
  // Error(source, "<purpose> needs at least 2 samples per axis ...") for a volume with a
  // dimension of 1 (a 2-D slab has no cells: it rendered blank with a false warning).
  void requireCells(const std::string& purpose) const;

 private:
  const float* view_ = nullptr;
  std::size_t viewCount_ = 0;
  std::shared_ptr<const void> viewOwner_;
  bool released_ = false;
};

}  // namespace isospline
