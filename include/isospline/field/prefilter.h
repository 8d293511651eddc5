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

// Ghost samples that make a brick's prefilter reproduce the whole volume's coefficients (the MPI
// front end, docs/mpi.md). The filter is global, but a sample's influence on a coefficient n
// samples away decays as |z|^n = (2 - sqrt(3))^n = 0.268^n: a brick that starts its recursions n
// samples before the coefficients it keeps gets them wrong by about |z|^n of the data range per
// face. 16 samples give 0.268^16 = 7e-10, a margin of 100 under the 1e-7 of the data range that
// tests/field/brick_prefilter_test.cpp requires (12 samples, 1.4e-7, would be at the limit).
inline constexpr int64_t kPrefilterGhostSamples = 16;
// The samples of overlap a brick reads: the prefilter's ghosts plus the support of a cell's 4^3
// coefficients (one below the cell, two above).
inline constexpr int64_t kBrickGhostSamples = kPrefilterGhostSamples + 2;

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
// The same recursion in float, the arithmetic of each line of the grid filter below (its initial
// values sum in double in both): a grid's coefficients are, bit for bit, this filter applied
// along x, then y, then z.
void prefilterLine(float* line, int64_t n, Boundary boundary);

// Filters a 3-D float grid in place along x, y and z (float recursions, TBB over lines; the y
// and z passes run on blocks of x-contiguous lines; docs/reconstruction.md, "Prefilter
// precision"). Element (i, j, k) is at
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

// The same, with the source rows produced on demand, 32 at a time (read from a file into a
// per-thread buffer), so the samples are never whole in memory: read, conversion to float and the
// x and y passes in one pass over the volume.
void prefilterGridFromSlices(const SliceSource& readSlice, float* data, const Dims& dims, int64_t yStride,
                             int64_t zStride, Boundary boundary);

// Convenience: a dense grid (yStride = nx, zStride = nx * ny).
inline void prefilterVolume(float* data, const Dims& dims, Boundary boundary) {
  prefilterGrid(data, dims, dims[0], dims[0] * dims[1], boundary);
}

}  // namespace isospline
