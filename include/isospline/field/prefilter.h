// The cubic B-spline interpolation prefilter (docs/conventions.md, "Prefilter"): the exact inverse
// of the sampled kernel [1 4 1]/6, by the recursive filter of Unser, Aldroubi & Eden (1991): pole z
// = sqrt(3) - 2, gain 6, one causal and one anticausal pass per axis. The frequency response is 2 /
// (2 + cos w). Afterwards the cubic B-spline with these coefficients passes through the samples.
#pragma once

#include <cstdint>
#include <functional>

#include "isospline/field/spline_field.h"
#include "isospline/volume/volume.h"

namespace isospline {

inline constexpr double kBSpline3Pole = -0.26794919243112270647;  // sqrt(3) - 2
inline constexpr double kBSpline3Gain = 6.0;                // (1 - z)(1 - 1/z)

// Index k (any integer) folded into [0, n-1] by the boundary's extension: mirror = whole-sample
// symmetric (... c b | a b c d | c b a ...), period 2n - 2; periodic = period n. Shared by the
// prefilter's initial conditions and SplineField's padding.
inline int64_t foldIndex(int64_t k, int64_t n, Boundary boundary) {
  if (n == 1) return 0;
  if (boundary == Boundary::Periodic) return ((k % n) + n) % n;
  const int64_t period = 2 * n - 2;
  const int64_t m = ((k % period) + period) % period;
  return m < n ? m : period - m;
}

// Filters one line of n values in place (double), with the boundary's exact initial conditions:
// mirror = whole-sample symmetric (... c b | a b c d | c b a ...), period 2n - 2; periodic =
// period n. The grid filter runs the same recursion (prefilterGrid).
void prefilterLine(double* line, int64_t n, Boundary boundary);

// Filters a 3-D float grid in place along x, y and z (double accumulation, TBB over lines; the y
// and z passes run on blocks of x-contiguous lines). Element (i, j, k) is at
// data[i + yStride * j + zStride * k]; the x stride is 1. Axes of length 1 are left alone.
void prefilterGrid(float* data, const Dims& dims, int64_t yStride, int64_t zStride,
                   Boundary boundary);

// The same, reading the samples from `source` (its own strides) and writing the coefficients to
// `data`: the copy is fused with the x pass, so the samples are read once and each row of `data` is
// written once before the y and z passes (and first touched by the worker that filters it).
// `sourceSliceDone(k)`, when set, is called (from a worker thread) once z slice k of `source` has
// been read for the last time, so a caller that consumes the samples can free them slice by slice.
void prefilterGridFrom(const float* source, int64_t sourceYStride, int64_t sourceZStride, float* data,
                       const Dims& dims, int64_t yStride, int64_t zStride, Boundary boundary,
                       const std::function<void(int64_t k)>& sourceSliceDone = {});

// Convenience: a dense grid (yStride = nx, zStride = nx * ny).
inline void prefilterVolume(float* data, const Dims& dims, Boundary boundary) {
  prefilterGrid(data, dims, dims[0], dims[0] * dims[1], boundary);
}

}  // namespace isospline
