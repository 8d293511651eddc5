// Value and gradient of one cell's patch from its Bezier control points (SplineField::cellBezier),
// for the shading normal of an implicit hit.
//
// Why from the patch and not from the B-spline coefficients (SplineField::sample): the hit's
// patch was just used by the root finder and sits in the tracer's PatchCache, 256 contiguous
// bytes, while the B-spline taps are 16 rows of 4 floats a row or a slice apart; on head-bone at
// 1024^2 the B-spline gradient was 11% of the render (about 74 ns a hit), most of it waiting for
// those rows. It is also the gradient of the very polynomial whose zero set is rendered: the root
// finder solves the float control points, and this differentiates them, in double.
#pragma once

#include <array>

#include "isospline/core/math.h"
#include "isospline/field/spline_field.h"

namespace isospline {

// sum_abc B_a(u) B_b(v) B_c(w) P[a + 4 (b + 4 c)] and its partial derivatives, at the cell-local
// point (u, v, w) (the cell is [0, 1]^3; points a rounding error outside extrapolate the same
// polynomial). The derivative of a cubic Bernstein polynomial is B'_a = 3 (B^2_{a-1} - B^2_a), the
// standard identity for the Bernstein basis (written out per weight in the code). Index space: one cell is one
// voxel, so this is SplineField::sample's gradient up to the rounding of the control points to
// float. The Hessian is left zero.
FieldSample bezierPatchSample(const std::array<float, 64>& patch, const Vec3& local);

// bezierPatchSample's gradient at `count` points of one patch, point i at
// (x[i], y[i], z[i]), into (gx[i], gy[i], gz[i]): the points as the lanes of AVX-512 vectors of
// doubles, eight a vector, the control points broadcast. Each lane performs the one-point
// operations in their order, so each gradient is bezierPatchSample's, bit for bit (tested). For a
// packet's hits in one cell: the one-point code spends most of its instructions on the
// weights, on four-lane rows and on horizontal sums, which lanes over points do not need (the
// shading normal was about 6% of an implicit render). Only the first `count` points are read and
// only their gradients written (the last vector is loaded and stored under a mask), so the arrays'
// tails may be uninitialised. False, and nothing written, without AVX-512.
bool bezierPatchGradients(const std::array<float, 64>& patch, int count, const double* x, const double* y,
                          const double* z, double* gx, double* gy, double* gz);

namespace detail {
// The baseline (SSE2) and AVX2 builds of bezierPatchSample: the same operations in the same
// order, so the same bits (tested); the AVX2 one returns false where the CPU or build lacks it.
FieldSample bezierPatchSampleBaseline(const std::array<float, 64>& patch, const Vec3& local);
bool bezierPatchSampleAvx2(const std::array<float, 64>& patch, const Vec3& local, FieldSample& out);
}  // namespace detail

}  // namespace isospline
