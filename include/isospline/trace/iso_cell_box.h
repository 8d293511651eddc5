// Where inside one cell the isosurface can lie, which keeps the callbacks per ray low: per-axis
// Bezier clipping (Sederberg & Nishita 1990) of the cell's tricubic Bezier patch against the
// isovalue.
//
// For axis u the patch is P(u, v, w) = sum_a B_a(u) g_a(v, w) with every g_a between the smallest
// and largest control point of its slab a, m_a <= g_a <= M_a. So P = iso is possible only where
// L(u) = sum_a m_a B_a(u) <= iso <= sum_a M_a B_a(u) = U(u); the graphs of L and U lie in the
// convex hulls of their control polygons {(a/3, m_a)} and {(a/3, M_a)}, which bound that u range
// by an interval computed exactly from the four points. Per axis, the intersection of the two
// intervals; the box is their product. An empty interval proves the cell holds no crossing.
// Further rounds restrict the patch to the box found (blossoming, as the root finder does) and
// clip again: each round tightens the box about a thin sheet of surface. A round that leaves every
// axis at 90% of its width or more ends the clip (`rounds` is then an upper bound).
#pragma once

#include <array>
#include <optional>

#include "isospline/core/math.h"

namespace isospline {

// A box of a cell's local coordinates, inside [0, 1]^3.
struct LocalBox {
  Vec3 lo{0, 0, 0}, hi{1, 1, 1};
};

// The margin of every bound on a cell's crossings (this box, the shell of iso_cell_shell.h): iso
// widened by this fraction of the control points' magnitude, far above the rounding of a degree-9
// evaluation in double (~1e-15 of the magnitudes), far below any difference a renderer can see.
constexpr double kCellBoundRelativeMargin = 1e-9;

// The control net (of patch - iso) that isoCellBox's last round computed, with the box it belongs
// to: a superset of the returned box, which a caller fitting a further bound can use instead of a
// new contraction. `valid` is false after a single round (which reads the float net's slabs only)
// and for control points it cannot bound.
struct ClipNet {
  LocalBox box;
  std::array<double, 64> q;
  bool valid = false;
};

// A box in the cell's local coordinates that holds every point where the patch (64 control points,
// layout of SplineField::cellBezier) equals `iso`; nullopt when there is none. Conservative by a
// margin: clipping uses iso widened by kCellBoundRelativeMargin of the control points' magnitude,
// so the floating point error of a root finder on the same control points cannot produce a root
// outside the box. `rounds` >= 1 clipping rounds (round 1 costs a pass over the 64 points, each
// further one a sub-box contraction); the result never grows with more rounds. NaN control
// points: the whole cell (never claims there is no crossing on data it cannot bound). `lastNet`,
// when given, receives the last round's net.
std::optional<LocalBox> isoCellBox(const std::array<float, 64>& bezier, double iso, int rounds = 1,
                                   ClipNet* lastNet = nullptr);

}  // namespace isospline
