#include "isospline/field/spline_field.h"

#include <sys/mman.h>
#include <unistd.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <functional>

#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#define ISOSPLINE_BEZIER_AVX2 1
#endif

#include "isospline/core/cpu_features.h"
#include "isospline/core/error.h"
#include "isospline/field/kernel.h"
#include "isospline/field/prefilter.h"

namespace isospline {

namespace {

// Returns the whole pages inside [begin, begin + bytes) to the system: anonymous memory, which
// reads as zeros afterwards. Pages shared with the neighbouring range stay.
void releasePages(const void* begin, std::size_t bytes) {
  const auto page = static_cast<std::uintptr_t>(::sysconf(_SC_PAGESIZE));
  const auto start = (reinterpret_cast<std::uintptr_t>(begin) + page - 1) / page * page;
  const auto end = (reinterpret_cast<std::uintptr_t>(begin) + bytes) / page * page;
  if (end > start) ::madvise(reinterpret_cast<void*>(start), end - start, MADV_DONTNEED);
}


// The cell that holds coordinate p on an axis of n samples and the fraction t within it. The
// clamp keeps every tap inside the padded array for any input (NaN included: fmax(NaN, 0) = 0),
// so evaluation is memory-safe even where callers skipped contains(); the last node n-1 belongs
// to cell n-2 with t = 1.
struct AxisCell {
  int64_t cell;
  double t;
};

inline AxisCell axisCell(double p, int64_t n) {
  double f = std::floor(p);
  f = std::fmin(std::fmax(f, 0.0), double(std::max<int64_t>(n - 2, 0)));
  return {static_cast<int64_t>(f), p - f};
}

// One separable pass over N^3 taps (N = 4 cubic, N = 2 linear) giving value, gradient and, with
// Hessian = true, the second derivatives. The reduction runs over z and y first with the N x taps
// kept as lanes (straight-line code the compiler turns into SIMD), and contracts x last with the
// value, derivative and second-derivative weights: the same sums as Teem's x->y->z order, fewer
// scalar operations.
template <int N, bool Gradient, bool Hessian>
[[gnu::always_inline]] inline FieldSample tensorPass(const float* c, int64_t sy, int64_t sz, const double* wx,
                              const double* dx, const double* ddx, const double* wy,
                              const double* dy, const double* ddy, const double* wz,
                              const double* dz, const double* ddz) {
  // Lanes over x of: V = sum wy wz c, DY = sum dy wz c, DZ = sum wy dz c, and for the Hessian
  // DYY = ddy wz, DZZ = wy ddz, DYZ = dy dz.
  double V[N] = {}, DY[N] = {}, DZ[N] = {}, DYY[N] = {}, DZZ[N] = {}, DYZ[N] = {};
  for (int zc = 0; zc < N; ++zc) {
    double A[N] = {}, B[N] = {}, C[N] = {};  // y-reduced: wy, dy, ddy
    for (int yb = 0; yb < N; ++yb) {
      const float* row = c + zc * sz + yb * sy;
      for (int xa = 0; xa < N; ++xa) {
        const double cv = row[xa];
        A[xa] += wy[yb] * cv;
        if constexpr (Gradient) B[xa] += dy[yb] * cv;
        if constexpr (Hessian) C[xa] += ddy[yb] * cv;
      }
    }
    for (int xa = 0; xa < N; ++xa) {
      V[xa] += wz[zc] * A[xa];
      if constexpr (Gradient) {
        DY[xa] += wz[zc] * B[xa];
        DZ[xa] += dz[zc] * A[xa];
      }
      if constexpr (Hessian) {
        DYY[xa] += wz[zc] * C[xa];
        DZZ[xa] += ddz[zc] * A[xa];
        DYZ[xa] += dz[zc] * B[xa];
      }
    }
  }
  FieldSample s;
  double v = 0, gx = 0, gy = 0, gz = 0;
  double hxx = 0, hxy = 0, hxz = 0, hyy = 0, hyz = 0, hzz = 0;
  for (int xa = 0; xa < N; ++xa) {
    v += wx[xa] * V[xa];
    if constexpr (Gradient) {
      gx += dx[xa] * V[xa];
      gy += wx[xa] * DY[xa];
      gz += wx[xa] * DZ[xa];
    }
    if constexpr (Hessian) {
      hxx += ddx[xa] * V[xa];
      hxy += dx[xa] * DY[xa];
      hxz += dx[xa] * DZ[xa];
      hyy += wx[xa] * DYY[xa];
      hyz += wx[xa] * DYZ[xa];
      hzz += wx[xa] * DZZ[xa];
    }
  }
  s.value = v;
  s.gradient = {gx, gy, gz};
  s.hessian = {hxx, hxy, hxz, hyy, hyz, hzz};
  return s;
}

}  // namespace

SplineField::SplineField(std::shared_ptr<const Volume> volume, Reconstruction reconstruction,
                         Boundary boundary, SampleUse use)
    : volume_(std::move(volume)), reconstruction_(reconstruction), boundary_(boundary) {
  if (!volume_) throw Error("spline field", "no volume");
  if (!volume_->hasSamples())
    throw Error("spline field", "the volume's samples were released: build the field from its slices");
  const Dims& n = volume_->dims;
  const float* samples = volume_->data();
  const std::size_t sliceSamples = static_cast<std::size_t>(n[0] * n[1]);
  // Consume: slice k's whole pages go back to the system once read (SampleUse::Consume).
  std::function<void(int64_t)> sliceDone;
  if (use == SampleUse::Consume && !volume_->isView()) {
    sliceDone = [samples, sliceSamples](int64_t k) {
      releasePages(samples + std::size_t(k) * sliceSamples, sliceSamples * sizeof(float));
    };
  }
  build(samples, nullptr, sliceDone);
}

SplineField::SplineField(std::shared_ptr<const Volume> header, const SliceSource& slices,
                         Reconstruction reconstruction, Boundary boundary)
    : volume_(std::move(header)), reconstruction_(reconstruction), boundary_(boundary) {
  if (!volume_) throw Error("spline field", "no volume");
  if (volume_->hasSamples()) throw Error("spline field", "a field read by slices takes a header without samples");
  build(nullptr, &slices, {});
}

void SplineField::build(const float* samples, const SliceSource* slices, const std::function<void(int64_t)>& sliceDone) {
  volume_->validate();
  worldFromIndex_ = volume_->worldFromIndex();
  indexFromWorld_ = volume_->indexFromWorld();
  worldGradientFromIndexGradient_ = volume_->worldGradientFromIndexGradient();
  const Dims& n = volume_->dims;
  for (int a = 0; a < 3; ++a) paddedDims_[a] = n[a] + 2 * pad_;
  const std::string what = volume_->source.empty() ? "volume" : volume_->source;
  checkedVoxelCount(paddedDims_, sizeof(float), what);
  // Every element is written below: the interior by the copy, the padding by the boundary fills
  // (x padding of interior rows, then whole padded rows in y, then whole padded slices in z).
  coefficients_ = UninitializedArray<float>(
      static_cast<std::size_t>(paddedDims_[0] * paddedDims_[1] * paddedDims_[2]), "coefficients of " + what);

  const int64_t sy = yStride(), sz = zStride();
  float* interior = coefficients_.data() + pad_ + sy * pad_ + sz * pad_;
  if (reconstruction_ == Reconstruction::BSplineInterp) {
    // The copy into the interior is the prefilter's x pass.
    if (slices)
      prefilterGridFromSlices(*slices, interior, n, sy, sz, boundary_);
    else
      prefilterGridFrom(samples, n[0], n[0] * n[1], interior, n, sy, sz, boundary_, sliceDone);
  } else {
    // Copy the samples into the interior, one z slice of x rows at a time.
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, n[2]), [&](const tbb::blocked_range<int64_t>& r) {
      std::vector<float> scratch;
      for (int64_t k = r.begin(); k != r.end(); ++k) {
        const float* slice = nullptr;
        if (slices) {
          scratch.resize(static_cast<std::size_t>(n[0] * n[1]));
          (*slices)(k, 0, n[1], scratch.data());
          slice = scratch.data();
        } else {
          slice = samples + k * n[0] * n[1];  // samples is null with slices: no offset from it
        }
        for (int64_t j = 0; j < n[1]; ++j)
          std::memcpy(interior + j * sy + k * sz, slice + j * n[0], sizeof(float) * static_cast<std::size_t>(n[0]));
        if (sliceDone) sliceDone(k);
      }
    });
  }

  // Fill the padding by the boundary rule. The extension is separable, so: x padding of the
  // interior rows, then whole padded rows in y, then whole padded slices in z. (For both rules the
  // coefficients of an extended signal are the extension of its coefficients, because the
  // prefilter commutes with mirroring and with periodic repetition.)
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, n[1] * n[2]),
                    [&](const tbb::blocked_range<int64_t>& r) {
                      for (int64_t line = r.begin(); line != r.end(); ++line) {
                        float* row = interior + (line % n[1]) * sy + (line / n[1]) * sz;
                        for (int64_t p = 1; p <= pad_; ++p) {
                          row[-p] = row[foldIndex(-p, n[0], boundary_)];
                          row[n[0] - 1 + p] = row[foldIndex(n[0] - 1 + p, n[0], boundary_)];
                        }
                      }
                    });
  const std::size_t rowBytes = sizeof(float) * static_cast<std::size_t>(paddedDims_[0]);
  for (int64_t k = 0; k < n[2]; ++k) {
    float* slice = interior - pad_ + k * sz;
    for (int64_t p = 1; p <= pad_; ++p) {
      std::memcpy(slice - p * sy, slice + foldIndex(-p, n[1], boundary_) * sy, rowBytes);
      std::memcpy(slice + (n[1] - 1 + p) * sy, slice + foldIndex(n[1] - 1 + p, n[1], boundary_) * sy,
                  rowBytes);
    }
  }
  const std::size_t sliceBytes = sizeof(float) * static_cast<std::size_t>(sz);
  float* slab = coefficients_.data() + pad_ * sz;  // padded slice k = 0
  for (int64_t p = 1; p <= pad_; ++p) {
    std::memcpy(slab - p * sz, slab + foldIndex(-p, n[2], boundary_) * sz, sliceBytes);
    std::memcpy(slab + (n[2] - 1 + p) * sz, slab + foldIndex(n[2] - 1 + p, n[2], boundary_) * sz,
                sliceBytes);
  }
}

bool SplineField::contains(const Vec3& p) const {
  const Dims& n = dims();
  for (int a = 0; a < 3; ++a)
    if (!(p[a] >= 0.0 && p[a] <= double(n[a] - 1))) return false;
  return true;
}

namespace {

// The cubic value and gradient at fractions (tx, ty, tz) of the cell whose first tap is c: the
// shading normal of every implicit hit. One always-inline body compiled for the x86-64 baseline
// (SSE2, 2 doubles a vector) and for AVX2 (the 4 x taps in one vector), chosen at start-up; GCC
// vectorises across the x taps without reordering a sum, and -ffp-contract=off keeps it from
// fusing, so both give the same doubles (tested).
[[gnu::always_inline]] inline FieldSample cubicSampleBody(const float* c, int64_t sy, int64_t sz, double tx,
                                                          double ty, double tz) {
  const CubicWeights wx = bspline3Weights(tx), wy = bspline3Weights(ty), wz = bspline3Weights(tz);
  return tensorPass<4, true, false>(c, sy, sz, wx.w.data(), wx.d.data(), wx.dd.data(), wy.w.data(), wy.d.data(),
                                    wy.dd.data(), wz.w.data(), wz.d.data(), wz.dd.data());
}

FieldSample cubicSampleBaselineBuild(const float* c, int64_t sy, int64_t sz, double tx, double ty, double tz) {
  return cubicSampleBody(c, sy, sz, tx, ty, tz);
}

#ifdef ISOSPLINE_BEZIER_AVX2
[[gnu::target("avx2")]] FieldSample cubicSampleAvx2Build(const float* c, int64_t sy, int64_t sz, double tx,
                                                         double ty, double tz) {
  return cubicSampleBody(c, sy, sz, tx, ty, tz);
}
// Whether the AVX2 builds run (this value and gradient, the cell Bezier conversion below). Before
// main, for other files' static initialisers: false (the baseline, same bits) until set.
const bool kAvx2 = cpuHasAvx2();
#endif

template <bool Gradient, bool Hessian>
FieldSample evaluate(Reconstruction reconstruction, const float* origin, int64_t sy, int64_t sz,
                     const Dims& n, const Vec3& p) {
  const AxisCell ax = axisCell(p.x, n[0]), ay = axisCell(p.y, n[1]), az = axisCell(p.z, n[2]);
  if (reconstruction == Reconstruction::Trilinear) {
    const LinearWeights wx = linearWeights(ax.t), wy = linearWeights(ay.t), wz = linearWeights(az.t);
    constexpr double zero[2] = {0, 0};
    const float* c = origin + ax.cell + ay.cell * sy + az.cell * sz;
    return tensorPass<2, Gradient, Hessian>(c, sy, sz, wx.w.data(), wx.d.data(), zero, wy.w.data(),
                                            wy.d.data(), zero, wz.w.data(), wz.d.data(), zero);
  }
  const float* c = origin + (ax.cell - 1) + (ay.cell - 1) * sy + (az.cell - 1) * sz;
  if constexpr (Gradient && !Hessian) {
#ifdef ISOSPLINE_BEZIER_AVX2
    if (kAvx2) return cubicSampleAvx2Build(c, sy, sz, ax.t, ay.t, az.t);
#endif
    return cubicSampleBaselineBuild(c, sy, sz, ax.t, ay.t, az.t);
  }
  const CubicWeights wx = bspline3Weights(ax.t), wy = bspline3Weights(ay.t),
                     wz = bspline3Weights(az.t);
  return tensorPass<4, Gradient, Hessian>(c, sy, sz, wx.w.data(), wx.d.data(), wx.dd.data(),
                                          wy.w.data(), wy.d.data(), wy.dd.data(), wz.w.data(),
                                          wz.d.data(), wz.dd.data());
}

}  // namespace

double SplineField::value(const Vec3& p) const {
  return evaluate<false, false>(reconstruction_, origin(), yStride(), zStride(), dims(), p).value;
}

FieldSample SplineField::sample(const Vec3& p, bool withHessian) const {
  if (withHessian)
    return evaluate<true, true>(reconstruction_, origin(), yStride(), zStride(), dims(), p);
  return evaluate<true, false>(reconstruction_, origin(), yStride(), zStride(), dims(), p);
}

Vec3 SplineField::gradient(const Vec3& p, NormalMode mode) const {
  switch (mode) {
    case NormalMode::Analytic: return sample(p).gradient;
    case NormalMode::Icd: return icdGradient(p);
    case NormalMode::Cd: return cdGradient(p);
  }
  return sample(p).gradient;
}

// "Improved central difference" (icd), our reading of the paper (docs/conventions.md, "Normals"):
// the component along axis a is the derivative of the 1-D cubic B-spline along the grid lines
// parallel to a (kernel b3' at the point's coordinate on a), taken on the four grid lines around
// the point and linearly interpolated across the two other axes.
//  - bspline-interp: the 1-D spline along a grid line is the interpolating one through the
//    samples on that line. Its coefficients are the samples prefiltered along a only, which are
//    our 3-D coefficients convolved with [1 4 1]/6 along the other two axes; so on the other axes
//    the weights of grid node m are b3 at t = 0, (1/6, 4/6, 1/6) on taps m-1, m, m+1.
//  - bspline-approx and trilinear fields: the 1-D approximating spline of the samples along the
//    line (coefficients = samples), i.e. weight 1 on the node itself.
// Linear interpolation between the nodes m and m+1 blends those tap weights with 1-t and t, so
// each component is one 64-tap separable pass; the three are the gradient lanes of one tensorPass.
Vec3 SplineField::icdGradient(const Vec3& p) const {
  const Dims& n = dims();
  const AxisCell cells[3] = {axisCell(p.x, n[0]), axisCell(p.y, n[1]), axisCell(p.z, n[2])};
  std::array<double, 4> derivative[3], across[3];
  const bool interp = reconstruction_ == Reconstruction::BSplineInterp;
  for (int a = 0; a < 3; ++a) {
    const double t = cells[a].t;
    derivative[a] = bspline3Weights(t).d;
    if (interp)
      across[a] = {(1 - t) / 6, (1 - t) * 4 / 6 + t / 6, (1 - t) / 6 + t * 4 / 6, t / 6};
    else
      across[a] = {0, 1 - t, t, 0};
  }
  const int64_t sy = yStride(), sz = zStride();
  const float* c = origin() + (cells[0].cell - 1) + (cells[1].cell - 1) * sy + (cells[2].cell - 1) * sz;
  // Component a is derivative[a] on axis a times across[] on the other two: exactly the gradient
  // lanes of one separable pass with value weights across[] and derivative weights derivative[]
  // (the second-derivative weights are unused without the Hessian).
  return tensorPass<4, true, false>(c, sy, sz, across[0].data(), derivative[0].data(), nullptr,
                                    across[1].data(), derivative[1].data(), nullptr,
                                    across[2].data(), derivative[2].data(), nullptr)
      .gradient;
}

// Central differences of the samples at the eight grid nodes around the point (eq. 8),
// trilinearly interpolated (Levoy 1988). At a border node: periodic wraps around; mirror uses the
// one-sided difference s[1] - s[0] (s[n-1] - s[n-2]) rather than the mirrored central difference,
// which would be 0 and tilt the normals of every surface that meets the border.
Vec3 SplineField::cdGradient(const Vec3& p) const {
  const Volume& vol = *volume_;
  const Dims& n = vol.dims;
  const AxisCell cells[3] = {axisCell(p.x, n[0]), axisCell(p.y, n[1]), axisCell(p.z, n[2])};
  // Per axis and per node (cell, cell + 1): the node index and the two difference taps with the
  // divisor.
  struct NodeTaps {
    int64_t node, lo, hi;
    double inv;
  };
  NodeTaps taps[3][2];
  for (int a = 0; a < 3; ++a) {
    for (int e = 0; e < 2; ++e) {
      const int64_t m = std::min(cells[a].cell + e, n[a] - 1);
      NodeTaps& nt = taps[a][e];
      nt.node = m;
      if (n[a] == 1) {
        nt = {0, 0, 0, 0.0};
      } else if (boundary_ == Boundary::Periodic) {
        nt = {m, (m - 1 + n[a]) % n[a], (m + 1) % n[a], 0.5};
      } else if (m == 0) {
        nt = {m, 0, 1, 1.0};
      } else if (m == n[a] - 1) {
        nt = {m, m - 1, m, 1.0};
      } else {
        nt = {m, m - 1, m + 1, 0.5};
      }
    }
  }
  Vec3 g;
  for (int e2 = 0; e2 < 2; ++e2) {
    const double w2 = e2 ? cells[2].t : 1 - cells[2].t;
    for (int e1 = 0; e1 < 2; ++e1) {
      const double w1 = e1 ? cells[1].t : 1 - cells[1].t;
      for (int e0 = 0; e0 < 2; ++e0) {
        const double w0 = e0 ? cells[0].t : 1 - cells[0].t;
        const NodeTaps &x = taps[0][e0], &y = taps[1][e1], &z = taps[2][e2];
        const Vec3 node{(vol.at(x.hi, y.node, z.node) - vol.at(x.lo, y.node, z.node)) * x.inv,
                        (vol.at(x.node, y.hi, z.node) - vol.at(x.node, y.lo, z.node)) * y.inv,
                        (vol.at(x.node, y.node, z.hi) - vol.at(x.node, y.node, z.lo)) * z.inv};
        g += node * (w0 * w1 * w2);
      }
    }
  }
  return g;
}

namespace {

// The baseline cubic conversion, B-spline segment -> Bezier per axis, in double: steps x and y
// of one z tap (the 4x4 coefficients at `c`, rows `sy` apart) into s[a + 4 b]...
void xySliceBaseline(const float* c, int64_t sy, double s[16]) {
  for (int yb = 0; yb < 4; ++yb) {
    const float* row = c + yb * sy;
    const double seg[4] = {row[0], row[1], row[2], row[3]};
    bsplineSegmentToBezier(seg, s + 4 * yb);
  }
  for (int xa = 0; xa < 4; ++xa) {
    double seg[4], bez[4];
    for (int yb = 0; yb < 4; ++yb) seg[yb] = s[xa + 4 * yb];
    bsplineSegmentToBezier(seg, bez);
    for (int yb = 0; yb < 4; ++yb) s[xa + 4 * yb] = bez[yb];
  }
}

// ... then step z over the four taps' slices, stored as T (double for the double cellBezier,
// float, rounded once, for the float one and for the AVX2 path's reference).
template <class T>
void zFromSlicesBaseline(const double* s0, const double* s1, const double* s2, const double* s3, T out[64]) {
  for (int q = 0; q < 16; ++q) {  // q = xa + 4 yb
    const double seg[4] = {s0[q], s1[q], s2[q], s3[q]};
    double bez[4];
    bsplineSegmentToBezier(seg, bez);
    for (int zc = 0; zc < 4; ++zc) out[q + 16 * zc] = static_cast<T>(bez[zc]);
  }
}

template <class T>
void cubicBezierBaseline(const float* c, int64_t sy, int64_t sz, T out[64]) {
  double slices[4][16];
  for (int zc = 0; zc < 4; ++zc) xySliceBaseline(c + zc * sz, sy, slices[zc]);
  zFromSlicesBaseline(slices[0], slices[1], slices[2], slices[3], out);
}

}  // namespace

void SplineField::cellBezier(int64_t i, int64_t j, int64_t k, double out[64]) const {
  const int64_t sy = yStride(), sz = zStride();
  if (reconstruction_ == Reconstruction::Trilinear) {
    // Degree elevation of a multilinear patch, separable per axis: a linear segment c0, c1 is the
    // cubic with control points c0, (2 c0 + c1) / 3, (c0 + 2 c1) / 3, c1. Elevate x on the 4
    // corner rows, then y, then z (as the cubic branch below converts x, y, z).
    const float* c = origin() + i + j * sy + k * sz;
    auto elevate = [](double c0, double c1, double out[4]) {
      out[0] = c0;
      out[1] = (2 * c0 + c1) / 3;
      out[2] = (c0 + 2 * c1) / 3;
      out[3] = c1;
    };
    double x[2][2][4];  // [z corner][y corner][x Bezier index]
    for (int zc = 0; zc < 2; ++zc)
      for (int yb = 0; yb < 2; ++yb) {
        const float* row = c + yb * sy + zc * sz;
        elevate(row[0], row[1], x[zc][yb]);
      }
    double xy[2][4][4];  // [z corner][y Bezier index][x Bezier index]
    for (int zc = 0; zc < 2; ++zc)
      for (int xa = 0; xa < 4; ++xa) {
        double col[4];
        elevate(x[zc][0][xa], x[zc][1][xa], col);
        for (int yb = 0; yb < 4; ++yb) xy[zc][yb][xa] = col[yb];
      }
    for (int yb = 0; yb < 4; ++yb)
      for (int xa = 0; xa < 4; ++xa) {
        double col[4];
        elevate(xy[0][yb][xa], xy[1][yb][xa], col);
        for (int zc = 0; zc < 4; ++zc) out[xa + 4 * (yb + 4 * zc)] = col[zc];
      }
    return;
  }
  // Cubic: B-spline segment -> Bezier per axis, x then y then z.
  cubicBezierBaseline(origin() + (i - 1) + (j - 1) * sy + (k - 1) * sz, sy, sz, out);
}

namespace {

#ifdef ISOSPLINE_BEZIER_AVX2
// bsplineSegmentToBezier on 4 lanes: the same operations in the same order ((c0 + 4 c1) + c2,
// then / 6; ...), so each lane rounds as the scalar code. No FMA: target("avx2") does not enable
// it, so nothing can be contracted.
[[gnu::target("avx2")]] inline void segmentToBezier4(const __m256d c[4], __m256d b[4]) {
  const __m256d two = _mm256_set1_pd(2), four = _mm256_set1_pd(4), six = _mm256_set1_pd(6);
  const __m256d c1x4 = _mm256_mul_pd(four, c[1]), c2x4 = _mm256_mul_pd(four, c[2]);
  b[0] = _mm256_div_pd(_mm256_add_pd(_mm256_add_pd(c[0], c1x4), c[2]), six);
  b[1] = _mm256_div_pd(_mm256_add_pd(c1x4, _mm256_mul_pd(two, c[2])), six);
  b[2] = _mm256_div_pd(_mm256_add_pd(_mm256_mul_pd(two, c[1]), c2x4), six);
  b[3] = _mm256_div_pd(_mm256_add_pd(_mm256_add_pd(c[1], c2x4), c[3]), six);
}

[[gnu::target("avx2")]] inline void transpose4(__m256d v[4]) {
  const __m256d t0 = _mm256_unpacklo_pd(v[0], v[1]), t1 = _mm256_unpackhi_pd(v[0], v[1]);
  const __m256d t2 = _mm256_unpacklo_pd(v[2], v[3]), t3 = _mm256_unpackhi_pd(v[2], v[3]);
  v[0] = _mm256_permute2f128_pd(t0, t2, 0x20);
  v[1] = _mm256_permute2f128_pd(t1, t3, 0x20);
  v[2] = _mm256_permute2f128_pd(t0, t2, 0x31);
  v[3] = _mm256_permute2f128_pd(t1, t3, 0x31);
}

// Per z slice: the 4 rows transposed (lanes over y), converted along x; transposed again (lanes
// over x), converted along y. Then along z per y index, and stored (lanes over x, contiguous).
[[gnu::target("avx2")]] void cubicBezierAvx2(const float* c, int64_t sy, int64_t sz, float out[64]) {
  __m256d ySlices[4][4];  // [z tap][y Bezier index], lanes over x Bezier index
  for (int zc = 0; zc < 4; ++zc) {
    const float* base = c + zc * sz;
    __m128 r0 = _mm_loadu_ps(base), r1 = _mm_loadu_ps(base + sy), r2 = _mm_loadu_ps(base + 2 * sy),
           r3 = _mm_loadu_ps(base + 3 * sy);
    _MM_TRANSPOSE4_PS(r0, r1, r2, r3);  // r_t = tap t of the 4 rows
    const __m256d taps[4] = {_mm256_cvtps_pd(r0), _mm256_cvtps_pd(r1), _mm256_cvtps_pd(r2), _mm256_cvtps_pd(r3)};
    __m256d x[4];  // [x Bezier index], lanes over y tap
    segmentToBezier4(taps, x);
    transpose4(x);  // [y tap], lanes over x Bezier index
    segmentToBezier4(x, ySlices[zc]);
  }
  for (int yb = 0; yb < 4; ++yb) {
    const __m256d seg[4] = {ySlices[0][yb], ySlices[1][yb], ySlices[2][yb], ySlices[3][yb]};
    __m256d z[4];
    segmentToBezier4(seg, z);
    for (int zc = 0; zc < 4; ++zc) _mm_storeu_ps(out + 4 * (yb + 4 * zc), _mm256_cvtpd_ps(z[zc]));
  }
}

[[gnu::target("avx2")]] void sliceAvx2(const float* base, int64_t sy, double out[16]) {
  __m128 r0 = _mm_loadu_ps(base), r1 = _mm_loadu_ps(base + sy), r2 = _mm_loadu_ps(base + 2 * sy),
         r3 = _mm_loadu_ps(base + 3 * sy);
  _MM_TRANSPOSE4_PS(r0, r1, r2, r3);
  const __m256d taps[4] = {_mm256_cvtps_pd(r0), _mm256_cvtps_pd(r1), _mm256_cvtps_pd(r2), _mm256_cvtps_pd(r3)};
  __m256d x[4], y[4];
  segmentToBezier4(taps, x);
  transpose4(x);
  segmentToBezier4(x, y);
  for (int b = 0; b < 4; ++b) _mm256_store_pd(out + 4 * b, y[b]);
}

[[gnu::target("avx2")]] void fromSlicesAvx2(const double* s0, const double* s1, const double* s2, const double* s3,
                                            float out[64]) {
  for (int yb = 0; yb < 4; ++yb) {
    const __m256d seg[4] = {_mm256_load_pd(s0 + 4 * yb), _mm256_load_pd(s1 + 4 * yb), _mm256_load_pd(s2 + 4 * yb),
                            _mm256_load_pd(s3 + 4 * yb)};
    __m256d z[4];
    segmentToBezier4(seg, z);
    for (int zc = 0; zc < 4; ++zc) _mm_storeu_ps(out + 4 * (yb + 4 * zc), _mm256_cvtpd_ps(z[zc]));
  }
}
#endif

}  // namespace

void cubicCellBezierBaseline(const float* c, int64_t sy, int64_t sz, float out[64]) { cubicBezierBaseline(c, sy, sz, out); }

FieldSample cubicSampleBaseline(const float* c, int64_t sy, int64_t sz, double tx, double ty, double tz) {
  return cubicSampleBaselineBuild(c, sy, sz, tx, ty, tz);
}

bool cubicSampleAvx2([[maybe_unused]] const float* c, [[maybe_unused]] int64_t sy, [[maybe_unused]] int64_t sz,
                     [[maybe_unused]] double tx, [[maybe_unused]] double ty, [[maybe_unused]] double tz,
                     [[maybe_unused]] FieldSample& out) {
#ifdef ISOSPLINE_BEZIER_AVX2
  if (!kAvx2) return false;
  out = cubicSampleAvx2Build(c, sy, sz, tx, ty, tz);
  return true;
#else
  return false;
#endif
}

bool cubicCellBezierAvx2([[maybe_unused]] const float* c, [[maybe_unused]] int64_t sy, [[maybe_unused]] int64_t sz,
                         [[maybe_unused]] float out[64]) {
#ifdef ISOSPLINE_BEZIER_AVX2
  if (!kAvx2) return false;
  cubicBezierAvx2(c, sy, sz, out);
  return true;
#else
  return false;
#endif
}

void SplineField::bezierSlice(int64_t i, int64_t j, int64_t z, BezierSlice& out) const {
  const float* c = origin() + (i - 1) + (j - 1) * yStride() + z * zStride();
#ifdef ISOSPLINE_BEZIER_AVX2
  if (kAvx2) {
    sliceAvx2(c, yStride(), out.v);
    return;
  }
#endif
  xySliceBaseline(c, yStride(), out.v);
}

void SplineField::bezierFromSlices(const BezierSlice& s0, const BezierSlice& s1, const BezierSlice& s2,
                                   const BezierSlice& s3, std::array<float, 64>& out) {
#ifdef ISOSPLINE_BEZIER_AVX2
  if (kAvx2) {
    fromSlicesAvx2(s0.v, s1.v, s2.v, s3.v, out.data());
    return;
  }
#endif
  zFromSlicesBaseline(s0.v, s1.v, s2.v, s3.v, out.data());
}

std::array<float, 64> SplineField::cellBezier(int64_t i, int64_t j, int64_t k) const {
  std::array<float, 64> out;
  if (reconstruction_ != Reconstruction::Trilinear) {
    const float* c = origin() + (i - 1) + (j - 1) * yStride() + (k - 1) * zStride();
#ifdef ISOSPLINE_BEZIER_AVX2
    if (kAvx2) {
      cubicBezierAvx2(c, yStride(), zStride(), out.data());
      return out;
    }
#endif
    cubicBezierBaseline(c, yStride(), zStride(), out.data());
    return out;
  }
  double points[64];
  cellBezier(i, j, k, points);
  for (int q = 0; q < 64; ++q) out[q] = static_cast<float>(points[q]);
  return out;
}

std::size_t SplineField::memoryBytes() const { return coefficients_.bytes(); }

}  // namespace isospline
