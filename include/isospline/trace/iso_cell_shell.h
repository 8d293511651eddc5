// A second, curved bound on where inside one cell the isosurface can lie: a shell between two
// level sets of a quadratic, which hugs a curved sheet of surface where the axis-aligned box
// (iso_cell_box.h) leaves most of its volume empty. The ray tracer tests a ray's segment in the
// cell against it before any root finding: most rays that reach a kept cell's box and find no
// root there pass beside the sheet, and the shell test (some 50 flops) turns them away.
//
// Construction (docs/root_finding.md, "Cell shells"): on the box, the patch minus iso is
// q(u) = sum_{abc} q_abc B_a(u) B_b(v) B_c(w) (the box's control net, subBoxControlNet, u in
// [0, 1]^3 over the box). A quadratic Q has exact tricubic Bernstein coefficients Q_abc (degree
// elevation: 1, u, u^2 have the coefficients 1, a / 3, a (a - 1) / 6 along an axis, and products
// multiply), so
//   |q(u) - Q(u)| <= r = max_abc |q_abc - Q_abc|   on the box (convex hull property),
// and q = 0 implies |Q| <= r. Q is the least-squares fit of those coefficients to the net, any Q
// being valid: r is computed for the float coefficients stored.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>

#include "isospline/core/math.h"
#include "isospline/trace/iso_cell_box.h"

namespace isospline {

// {x : |Q(x)| <= halfWidth} in the cell's local coordinates (index space minus the cell's corner,
// the cell being [0, 1]^3), Q = unit * P with the integer quadratic
//   P(x) = c_0 + c_1 x + c_2 y + c_3 z + c_4 x^2 + c_5 y^2 + c_6 z^2 + c_7 x y + c_8 x z + c_9 y z
// and halfWidth = unit * halfWidthUnits: 28 bytes (as floats, 44), so that IsoGeometry keeps a
// cell's id and shell in one 32-byte record.
struct CellShell {
  static constexpr uint16_t kUnknown = 0xffff;  // halfWidthUnits of a shell that proves nothing
  float unit = 0;
  std::array<int16_t, 10> coefficients{};
  uint16_t halfWidthUnits = kUnknown;
};

// Voxels by which the shell is widened along every direction (see isoCellShell).
constexpr double kShellPositionMargin = 1e-4;

// The shell that holds every point of the cell where the patch equals `iso`, for a cell that
// isoCellBox clipped to `clipped` and that left `lastNet` (or none): fitted on the last round's net
// and its box when it is valid (no contraction of its own), else on the net of `clipped`. Widened
// like the box by kCellBoundRelativeMargin of the control points' magnitude (so no root a root
// finder reports on the same control points lies outside), by kShellPositionMargin voxel times a
// bound on |grad Q|_1 over the cell (far above the root tolerance and the rounding of the ray's
// points) and by the rounding of evaluating Q. NaN or infinite control points: the everything
// shell.
CellShell isoCellShell(const std::array<float, 64>& bezier, double iso, const LocalBox& clipped,
                       const ClipNet* lastNet = nullptr);

// Whether the segment p(t) = localOrigin + t d, t in [t0, t1] (local coordinates of the cell),
// misses the shell: along it Q is the quadratic Q0 + s Q' + s^2 Q'' of s = t - t0, whose range
// over [0, t1 - t0] comes from the two ends and the vertex. A NaN anywhere answers false (the
// root finder then decides).
inline bool segmentMissesShell(const CellShell& shell, const Vec3& localOrigin, const Vec3& d, double t0,
                               double t1) {
  // Without branches (bitwise & and |, selects): about half of the visits end here on ml64, too
  // unpredictably for a branch per condition. (The packet callback runs segmentsMissShell below,
  // these operations four lanes at a time; single rays and cell groups come here.)
  double c[10];
  for (int i = 0; i < 10; ++i) c[i] = shell.coefficients[std::size_t(i)];
  // P(p) = c_0 + x (c_1 + c_4 x + c_7 y + c_8 z) + y (c_2 + c_5 y + c_9 z) + z (c_3 + c_6 z).
  const auto value = [&](const Vec3& p) {
    return c[0] + p.x * (c[1] + c[4] * p.x + c[7] * p.y + c[8] * p.z) + p.y * (c[2] + c[5] * p.y + c[9] * p.z) +
           p.z * (c[3] + c[6] * p.z);
  };
  const Vec3 p0 = localOrigin + d * t0, p1 = localOrigin + d * t1;
  const double q0 = value(p0), q1 = value(p1), h = shell.halfWidthUnits;
  // Both ends beyond the same side (false for an end inside the shell, ends on opposite sides, and
  // NaN).
  const bool above = (q0 > h) & (q1 > h), below = (q0 < -h) & (q1 < -h);
  // Along the segment P = q0 + s P' + s^2 P'' (s = t - t0). Its vertex s = -P' / (2 P'') lies
  // inside the segment and turns back towards the shell when P'' and P' have opposite signs and
  // -P' < 2 P'' length (for P'' > 0); its value q0 - P'^2 / (4 P'') must then stay beyond too,
  // compared without the division.
  const Vec3 gradient{c[1] + 2 * c[4] * p0.x + c[7] * p0.y + c[8] * p0.z,
                      c[2] + 2 * c[5] * p0.y + c[7] * p0.x + c[9] * p0.z,
                      c[3] + 2 * c[6] * p0.z + c[8] * p0.x + c[9] * p0.y};
  const double slope = dot(gradient, d);
  const double curvature =
      c[4] * d.x * d.x + c[5] * d.y * d.y + c[6] * d.z * d.z + c[7] * d.x * d.y + c[8] * d.x * d.z + c[9] * d.y * d.z;
  const double length = t1 - t0;
  const bool turnsBack = (above & (curvature > 0) & (slope < 0) & (-slope < 2 * curvature * length)) |
                         (below & (curvature < 0) & (slope > 0) & (slope < -2 * curvature * length));
  const bool vertexBeyond = 4 * curvature * (above ? q0 - h : q0 + h) > slope * slope;
  return (shell.halfWidthUnits != CellShell::kUnknown) & (above | below) & (!turnsBack | vertexBeyond);
}

// segmentMissesShell for `count` <= 4 segments of one cell at once (a packet's lanes): bit l set
// when segment l, localOrigin[l] + t d[l] for t in [t0[l], t1[l]], misses. The same operations per
// lane (AVX2 where the CPU has it, else segmentMissesShell), so the same answers (tested).
unsigned segmentsMissShell(const CellShell& shell, const Vec3* localOrigin, const Vec3* d, const double* t0,
                           const double* t1, int count);

// segmentMissesShell for the lanes of a 16-ray packet set in `lanes`, the rays stored by component
// as clipToCellLanes16 takes them (world = index space; the local origin is o - cellOrigin), the
// segments [t0[l], t1[l]]: bit l set when lane l misses. Eight lanes a vector where the float pass
// runs AVX-512, else segmentMissesShell; the same answers (tested).
unsigned segmentsMissShell16(const CellShell& shell, const double* rays, const Vec3& cellOrigin, const double* t0,
                             const double* t1, unsigned lanes);

}  // namespace isospline
