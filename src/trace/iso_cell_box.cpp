#include "isospline/trace/iso_cell_box.h"

#include <algorithm>
#include <cfloat>
#include <cmath>

#if defined(__SSE2__)
#include <immintrin.h>
#endif

#include "isospline/trace/root_find.h"

namespace isospline {
namespace {

// A further round runs only after one that cut some axis to below this fraction of its width.
constexpr double kMinShrink = 0.9;

struct Interval {
  double lo = HUGE_VAL, hi = -HUGE_VAL;
  void include(double x) {
    lo = std::min(lo, x);
    hi = std::max(hi, x);
  }
  bool empty() const { return !(lo <= hi); }
};

// The x range of conv{(a/3, y_a)} intersected with the half-plane y <= 0: the hull points there
// and the crossings of y = 0 by the segments between points on opposite sides.
Interval hullBelowZero(const double y[4]) {
  Interval r;
  for (int a = 0; a < 4; ++a) {
    if (y[a] <= 0) r.include(a / 3.0);
    for (int b = a + 1; b < 4; ++b)
      if ((y[a] <= 0) != (y[b] <= 0)) r.include((a + (b - a) * (y[a] / (y[a] - y[b]))) / 3.0);
  }
  return r;
}

// The clip of one axis from its slab extremes (of the net minus iso): the sub-interval, in the
// box's own [0, 1] parameters; empty when the axis has none.
Interval clipAxis(const double lo[4], const double hi[4], double margin) {
  double lower[4], upperNegated[4];
  for (int a = 0; a < 4; ++a) {
    lower[a] = lo[a] - margin;            // L(x) <= 0 needed
    upperNegated[a] = -(hi[a] + margin);  // U(x) >= 0 needed, as -U(x) <= 0
  }
  const Interval below = hullBelowZero(lower), above = hullBelowZero(upperNegated);
  return {std::max(below.lo, above.lo), std::min(below.hi, above.hi)};
}

// One clipping round on the net q (values of patch - iso) of a box: the sub-interval, in the
// box's own [0, 1] parameters, per axis; false when some axis has none.
bool clipNet(const double q[64], double margin, Interval out[3]) {
  // Slab a of axis x holds the points with index a along x, all 16 combinations of y and z; one
  // pass over the net gathers the slab extremes of all three axes.
  double lo[3][4], hi[3][4];
  for (int axis = 0; axis < 3; ++axis)
    for (int a = 0; a < 4; ++a) lo[axis][a] = HUGE_VAL, hi[axis][a] = -HUGE_VAL;
  for (int c = 0; c < 4; ++c)
    for (int b = 0; b < 4; ++b)
      for (int a = 0; a < 4; ++a) {
        const double v = q[a + 4 * (b + 4 * c)];
        lo[0][a] = std::min(lo[0][a], v), hi[0][a] = std::max(hi[0][a], v);
        lo[1][b] = std::min(lo[1][b], v), hi[1][b] = std::max(hi[1][b], v);
        lo[2][c] = std::min(lo[2][c], v), hi[2][c] = std::max(hi[2][c], v);
      }
  for (int axis = 0; axis < 3; ++axis) {
    out[axis] = clipAxis(lo[axis], hi[axis], margin);
    if (out[axis].empty()) return false;
  }
  return true;
}

// The slab extremes of the float net itself, lo[axis][a] / hi[axis][a], and whether every point
// is finite. Rounding is monotone, so min over (double(p) - iso) is double(min p) - iso: the first
// round takes its extremes here, in float, and subtracts iso from the 24 of them only.
bool floatSlabs(const std::array<float, 64>& bezier, float lo[3][4], float hi[3][4]) {
#if defined(__SSE2__)
  // Lanes over the x index a: row (b, c) of the net is one vector.
  const __m128 absMask = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff)), maxFinite = _mm_set1_ps(FLT_MAX);
  __m128 finite = _mm_castsi128_ps(_mm_set1_epi32(-1));
  const __m128 up = _mm_set1_ps(HUGE_VALF), down = _mm_set1_ps(-HUGE_VALF);
  __m128 xLo = up, xHi = down;
  __m128 yLo[4], yHi[4], zLo[4], zHi[4];  // per b (over c), per c (over b); lanes over a
  for (int b = 0; b < 4; ++b) yLo[b] = up, yHi[b] = down;
  for (int c = 0; c < 4; ++c) {
    zLo[c] = up, zHi[c] = down;
    for (int b = 0; b < 4; ++b) {
      const __m128 v = _mm_loadu_ps(bezier.data() + 4 * (b + 4 * c));
      finite = _mm_and_ps(finite, _mm_cmple_ps(_mm_and_ps(v, absMask), maxFinite));  // false for NaN, inf
      xLo = _mm_min_ps(xLo, v), xHi = _mm_max_ps(xHi, v);
      yLo[b] = _mm_min_ps(yLo[b], v), yHi[b] = _mm_max_ps(yHi[b], v);
      zLo[c] = _mm_min_ps(zLo[c], v), zHi[c] = _mm_max_ps(zHi[c], v);
    }
  }
  if (_mm_movemask_ps(finite) != 0xf) return false;
  // Horizontal extremes of the y and z vectors: transposed, then across the rows.
  auto reduce = [](__m128 r[4], bool low) {
    _MM_TRANSPOSE4_PS(r[0], r[1], r[2], r[3]);
    return low ? _mm_min_ps(_mm_min_ps(r[0], r[1]), _mm_min_ps(r[2], r[3]))
               : _mm_max_ps(_mm_max_ps(r[0], r[1]), _mm_max_ps(r[2], r[3]));
  };
  _mm_storeu_ps(lo[0], xLo);
  _mm_storeu_ps(hi[0], xHi);
  _mm_storeu_ps(lo[1], reduce(yLo, true));
  _mm_storeu_ps(hi[1], reduce(yHi, false));
  _mm_storeu_ps(lo[2], reduce(zLo, true));
  _mm_storeu_ps(hi[2], reduce(zHi, false));
  return true;
#else
  for (int axis = 0; axis < 3; ++axis)
    for (int a = 0; a < 4; ++a) lo[axis][a] = HUGE_VALF, hi[axis][a] = -HUGE_VALF;
  for (int c = 0; c < 4; ++c)
    for (int b = 0; b < 4; ++b)
      for (int a = 0; a < 4; ++a) {
        const float v = bezier[a + 4 * (b + 4 * c)];
        if (!std::isfinite(v)) return false;
        lo[0][a] = std::min(lo[0][a], v), hi[0][a] = std::max(hi[0][a], v);
        lo[1][b] = std::min(lo[1][b], v), hi[1][b] = std::max(hi[1][b], v);
        lo[2][c] = std::min(lo[2][c], v), hi[2][c] = std::max(hi[2][c], v);
      }
  return true;
#endif
}

}  // namespace

std::optional<LocalBox> isoCellBox(const std::array<float, 64>& bezier, double iso, int rounds, ClipNet* lastNet) {
  // Before any return: a net left from an earlier cell must not pass for this one's.
  if (lastNet) lastNet->valid = false;
  float slabLo[3][4], slabHi[3][4];
  if (!floatSlabs(bezier, slabLo, slabHi)) return LocalBox{};  // cannot bound: the whole cell
  // max |p| over the net from its extremes (those of any axis' slabs cover all 64 points).
  float netLo = slabLo[0][0], netHi = slabHi[0][0];
  for (int a = 1; a < 4; ++a) netLo = std::min(netLo, slabLo[0][a]), netHi = std::max(netHi, slabHi[0][a]);
  const double scale = std::max({std::abs(iso), std::abs(double(netLo)), std::abs(double(netHi))});
  const double margin = kCellBoundRelativeMargin * scale;
  LocalBox box;
  double ownNet[64];
  double* q = lastNet ? lastNet->q.data() : ownNet;
  for (int round = 0; round < std::max(rounds, 1); ++round) {
    Interval local[3];
    if (round == 0) {
      for (int axis = 0; axis < 3; ++axis) {
        double lo[4], hi[4];
        for (int a = 0; a < 4; ++a) lo[a] = double(slabLo[axis][a]) - iso, hi[a] = double(slabHi[axis][a]) - iso;
        local[axis] = clipAxis(lo, hi, margin);
        if (local[axis].empty()) return std::nullopt;
      }
    } else {
      subBoxControlNet(bezier, iso, box.lo, box.hi, q);
      if (lastNet) lastNet->box = box, lastNet->valid = true;
      if (!clipNet(q, margin, local)) return std::nullopt;
    }
    LocalBox next;
    bool shrank = false;
    for (int axis = 0; axis < 3; ++axis) {
      const double width = box.hi[axis] - box.lo[axis];
      // Outward by a relative 1e-9 against the rounding of the crossings and of the map back.
      next.lo[axis] = std::max(box.lo[axis], box.lo[axis] + local[axis].lo * width - 1e-9);
      next.hi[axis] = std::min(box.hi[axis], box.lo[axis] + local[axis].hi * width + 1e-9);
      shrank |= next.hi[axis] - next.lo[axis] < kMinShrink * width;
    }
    box = next;
    // A round that left every axis nearly as wide: the next would clip the same net again.
    if (!shrank) break;
  }
  return box;
}

}  // namespace isospline
