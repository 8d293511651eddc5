// The continuous field reconstructed from a Volume (docs/conventions.md, "Reconstructions"): cubic
// B-spline (approximation or interpolation) or trilinear, with exact value, gradient and Hessian in
// index space, and the three normal estimators the paper compares.
//
// CONTRACT shared by the renderer (cell patches, root finding) and the mesh path (resampling).
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string_view>
#include <vector>

#include "isospline/core/math.h"
#include "isospline/core/uninitialized_array.h"
#include "isospline/field/field_options.h"
#include "isospline/volume/volume.h"

namespace isospline {

// Value, gradient and (on request) Hessian at one point, all in index space.
struct FieldSample {
  double value = 0;
  Vec3 gradient;
  // Upper triangle: hxx hxy hxz hyy hyz hzz.
  std::array<double, 6> hessian{};
};

// What a SplineField may do with the volume's samples while it builds its coefficients.
enum class SampleUse {
  Keep,     // read them only (the volume is shared, or normals "cd" will read it later)
  // The caller holds the only reference and releases the samples right after (a Renderer with
  // RendererOptions::releaseSamples): each z slice's whole pages are returned to the system
  // (madvise MADV_DONTNEED, they read as zeros after) once the coefficients no longer need
  // them, so samples and coefficients are never both whole in memory. Owned samples only; a
  // view's memory belongs to someone else and is kept.
  Consume,
};

// Writes rows firstRow .. firstRow + rows - 1 of z slice k of a volume's samples (rows * nx
// values, x fastest) to `out`; called from worker threads, any slice in any order, each row once.
// By rows rather than whole slices so that a consumer can take a few rows at a time while they
// are in cache (the prefilter takes 32: 64 KiB of floats instead of a 1 MiB slice).
using SliceSource = std::function<void(int64_t k, int64_t firstRow, int64_t rows, float* out)>;

// Cells per axis of a grid of `samples` per axis: n - 1 (none on an axis of a single sample).
inline Dims cellGridDims(const Dims& samples) {
  return {samples[0] > 1 ? samples[0] - 1 : 0, samples[1] > 1 ? samples[1] - 1 : 0, samples[2] > 1 ? samples[2] - 1 : 0};
}

// Linear id of cell (i, j, k) of a grid with `cellDims` cells per axis (n - 1): i + cx (j + cy k).
// The one numbering of cells: the Embree primitive id (CellBounds::cellId) and the PatchCache's
// key, which the tracer and the normal both look patches up by.
inline uint32_t linearCellId(const Dims& cellDims, int64_t i, int64_t j, int64_t k) {
  return static_cast<uint32_t>(i + cellDims[0] * (j + cellDims[1] * k));
}

class SplineField {
 public:
  // Prefilters (interpolation spline) in parallel. Keeps `volume` alive for the `cd` estimator.
  SplineField(std::shared_ptr<const Volume> volume, Reconstruction reconstruction,
              Boundary boundary = Boundary::Mirror, SampleUse use = SampleUse::Keep);
  // The field of samples that never are whole in memory: `header` gives the dims and geometry and
  // holds no samples (Volume::releaseSamples), `slices` reads each z slice (from a file,
  // VolumeSliceReader) as the prefilter's x and y passes need it. The coefficients are those of
  // the first constructor over the same samples, bit for bit (tested). Normals "cd" need the
  // samples and are unavailable on such a field's volume.
  SplineField(std::shared_ptr<const Volume> header, const SliceSource& slices, Reconstruction reconstruction,
              Boundary boundary = Boundary::Mirror);

  Reconstruction reconstruction() const { return reconstruction_; }
  Boundary boundary() const { return boundary_; }
  const Volume& volume() const { return *volume_; }
  const Dims& dims() const { return volume_->dims; }
  // The volume's frames, computed once here (the volume is immutable): shading and the distance
  // checks map every hit and point through them.
  const Affine& worldFromIndex() const { return worldFromIndex_; }
  const Affine& indexFromWorld() const { return indexFromWorld_; }
  const Mat3& worldGradientFromIndexGradient() const { return worldGradientFromIndexGradient_; }

  // True inside the sampled box [0, n-1]^3 (index space).
  bool contains(const Vec3& p) const;

  // Evaluation anywhere in [0, n-1]^3; callers check contains() first.
  double value(const Vec3& p) const;
  FieldSample sample(const Vec3& p, bool withHessian = false) const;
  // The gradient by the chosen estimator (docs/conventions.md, "Normals"), index space.
  Vec3 gradient(const Vec3& p, NormalMode mode) const;

  // The patch on cell (i, j, k) (0 <= i <= n-2 per axis) as 4x4x4 tensor-product cubic Bezier
  // control points in the cell's local coordinates u,v,w in [0,1], index [a + 4 (b + 4 c)] for
  // the Bernstein polynomials B_a(u) B_b(v) B_c(w). Trilinear fields are degree-elevated to the
  // same form, so bounds and root finding need only one code path.
  // (Cubic fields convert with AVX2 where the CPU has it, to the same bits as the baseline code:
  // the same double operations in the same order, lanes for loops.)
  std::array<float, 64> cellBezier(int64_t i, int64_t j, int64_t k) const;
  // cellBezier of a cubic field in two steps, for callers that convert many neighbouring cells
  // (the clip): slice z of cell column (i, j), the x and y conversion of its 4x4 coefficients at
  // z (cells (i, j, k) use slices k-1 .. k+2, and cells (i, j, k +- 1) share three of them); then
  // the z conversion of 4 slices. The same operations as cellBezier: the same bits.
  struct BezierSlice {
    alignas(32) double v[16];  // [a + 4 b]
  };
  void bezierSlice(int64_t i, int64_t j, int64_t z, BezierSlice& out) const;
  static void bezierFromSlices(const BezierSlice& s0, const BezierSlice& s1, const BezierSlice& s2,
                               const BezierSlice& s3, std::array<float, 64>& out);

  // Bytes held beyond the input volume (coefficients and padding).
  std::size_t memoryBytes() const;

  // The B-spline coefficients (for trilinear: the samples) extended by the boundary rule; valid
  // for -padding() <= i <= n - 1 + padding() per axis.
  int64_t padding() const { return pad_; }
  // Every padded coefficient, in memory order (x fastest), for whole-array passes (ranges).
  std::span<const float> paddedCoefficients() const { return {coefficients_.data(), coefficients_.size()}; }
  const Dims& paddedDims() const { return paddedDims_; }
  // Row (j, k) of the coefficients: row[i] == coefficient(i, j, k) for the same range of i.
  const float* coefficientRow(int64_t j, int64_t k) const {
    return coefficients_.data() + pad_ + paddedDims_[0] * ((j + pad_) + paddedDims_[1] * (k + pad_));
  }
  // Requests the coefficients of taps [lo, hi] (inclusive, per axis) into the cache: a box of
  // rows 2 KiB to 1 MiB apart for a 512^2 slice, which the hardware prefetchers do not follow.
  // For a pass over many boxes that prefetches the next box while it works on this one.
  void prefetchTaps(const std::array<int64_t, 3>& lo, const std::array<int64_t, 3>& hi) const {
    for (int64_t k = lo[2]; k <= hi[2]; ++k)
      for (int64_t j = lo[1]; j <= hi[1]; ++j) {
        const float* row = coefficientRow(j, k);
        // One request per cache line of the row's taps.
        for (int64_t i = lo[0]; i <= hi[0]; i += 16) __builtin_prefetch(row + i);
        __builtin_prefetch(row + hi[0]);
      }
  }
  float coefficient(int64_t i, int64_t j, int64_t k) const {
    return coefficients_[static_cast<std::size_t>(
        (i + pad_) + paddedDims_[0] * ((j + pad_) + paddedDims_[1] * (k + pad_)))];
  }

 private:
  // cellBezier before the rounding to float. (CellBounds does not call it: it computes the same
  // points in a cheaper, shared order of its own.)
  void cellBezier(int64_t i, int64_t j, int64_t k, double out[64]) const;
  // Address of coefficient (0, 0, 0) and the strides of the padded array.
  const float* origin() const {
    return coefficients_.data() + pad_ + paddedDims_[0] * (pad_ + paddedDims_[1] * pad_);
  }
  int64_t yStride() const { return paddedDims_[0]; }
  int64_t zStride() const { return paddedDims_[0] * paddedDims_[1]; }
  Vec3 icdGradient(const Vec3& p) const;
  Vec3 cdGradient(const Vec3& p) const;

  // The constructors' common part: the geometry, the coefficients from `samples` (dense, x
  // fastest) or else from `slices`, with `sliceDone(k)` once slice k was read, the padding.
  void build(const float* samples, const SliceSource* slices, const std::function<void(int64_t)>& sliceDone);

  std::shared_ptr<const Volume> volume_;
  Reconstruction reconstruction_;
  Boundary boundary_;
  Affine worldFromIndex_, indexFromWorld_;
  Mat3 worldGradientFromIndexGradient_;
  // Coefficients padded by `pad_` on each side so evaluation never branches on the boundary.
  // Two layers: the cubic taps reach one cell beyond [0, n-1], and an axis of a single sample
  // (no cells) still reaches two.
  UninitializedArray<float> coefficients_;
  int64_t pad_ = 2;
  Dims paddedDims_{0, 0, 0};
};

// The cubic conversion of cellBezier on the 4x4x4 coefficients starting at `c` (strides sy, sz
// floats), for the tests: by the baseline code, and by the AVX2 code (false, out untouched, when
// the CPU or the build has no AVX2).
void cubicCellBezierBaseline(const float* c, int64_t sy, int64_t sz, float out[64]);
bool cubicCellBezierAvx2(const float* c, int64_t sy, int64_t sz, float out[64]);
// The same for the cubic value and gradient (SplineField::sample without the Hessian) at
// fractions (tx, ty, tz) of the cell whose first of 4 x 4 x 4 taps is c.
FieldSample cubicSampleBaseline(const float* c, int64_t sy, int64_t sz, double tx, double ty, double tz);
bool cubicSampleAvx2(const float* c, int64_t sy, int64_t sz, double tx, double ty, double tz, FieldSample& out);

}  // namespace isospline
