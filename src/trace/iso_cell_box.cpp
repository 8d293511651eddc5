#include "isospline/trace/iso_cell_box.h"

#include <algorithm>
#include <cmath>

#include "isospline/trace/root_find.h"

namespace isospline {
namespace {

// Relative margin: far above the rounding of a degree-9 evaluation in double (~1e-15 of the
// magnitudes), far below any difference a renderer can see.
constexpr double kRelativeMargin = 1e-9;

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
    double lower[4], upperNegated[4];
    for (int a = 0; a < 4; ++a) {
      lower[a] = lo[axis][a] - margin;            // L(x) <= 0 needed
      upperNegated[a] = -(hi[axis][a] + margin);  // U(x) >= 0 needed, as -U(x) <= 0
    }
    const Interval below = hullBelowZero(lower), above = hullBelowZero(upperNegated);
    out[axis] = {std::max(below.lo, above.lo), std::min(below.hi, above.hi)};
    if (out[axis].empty()) return false;
  }
  return true;
}

}  // namespace

std::optional<LocalBox> isoCellBox(const std::array<float, 64>& bezier, double iso, int rounds) {
  double q[64];
  double scale = std::abs(iso);
  for (int i = 0; i < 64; ++i) {
    if (!std::isfinite(bezier[i])) return LocalBox{};  // cannot bound: the whole cell
    q[i] = double(bezier[i]) - iso;
    scale = std::max(scale, std::abs(double(bezier[i])));
  }
  const double margin = kRelativeMargin * scale;
  LocalBox box;
  for (int round = 0; round < std::max(rounds, 1); ++round) {
    if (round > 0) subBoxControlNet(bezier, iso, box.lo, box.hi, q);
    Interval local[3];
    if (!clipNet(q, margin, local)) return std::nullopt;
    LocalBox next;
    for (int axis = 0; axis < 3; ++axis) {
      const double width = box.hi[axis] - box.lo[axis];
      // Outward by a relative 1e-9 against the rounding of the crossings and of the map back.
      next.lo[axis] = std::max(box.lo[axis], box.lo[axis] + local[axis].lo * width - 1e-9);
      next.hi[axis] = std::min(box.hi[axis], box.lo[axis] + local[axis].hi * width + 1e-9);
    }
    box = next;
  }
  return box;
}

}  // namespace isospline
