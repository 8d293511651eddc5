// TEMPORARY test-only stand-in for the certified root finder (issue 5, roots engineer) so the
// renderer's tests link before it lands: dense uniform sampling + bisection (NOT certified).
// Delete this file when src/root_find.cpp arrives from main.
#include <algorithm>
#include <cmath>
#include <limits>

#include "isospline/root_find.h"

namespace isospline {

bool clipToBox(const Vec3& o, const Vec3& d, const Vec3& lo, const Vec3& hi, double& t0, double& t1) {
  for (int a = 0; a < 3; ++a) {
    if (d[a] == 0) {
      if (o[a] < lo[a] || o[a] > hi[a]) return false;
      continue;
    }
    double ta = (lo[a] - o[a]) / d[a], tb = (hi[a] - o[a]) / d[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  return t0 <= t1;
}

namespace {
double bezierValue(const std::array<float, 64>& b, const Vec3& uvw) {
  double w[3][4];
  for (int a = 0; a < 3; ++a) {
    const double u = std::clamp(uvw[a], 0.0, 1.0), v = 1 - u;
    w[a][0] = v * v * v;
    w[a][1] = 3 * u * v * v;
    w[a][2] = 3 * u * u * v;
    w[a][3] = u * u * u;
  }
  double s = 0;
  for (int c = 0; c < 4; ++c)
    for (int bb = 0; bb < 4; ++bb)
      for (int a = 0; a < 4; ++a) s += b[a + 4 * (bb + 4 * c)] * w[0][a] * w[1][bb] * w[2][c];
  return s;
}
}  // namespace

std::optional<double> firstCrossingInCell(const std::array<float, 64>& bezier, const Vec3& cellOrigin, const Vec3& o,
                                          const Vec3& d, double t0, double t1, double iso, RootStats& stats) {
  auto f = [&](double t) { return bezierValue(bezier, o + d * t - cellOrigin) - iso; };
  constexpr int kSteps = 32;
  double ta = t0, fa = f(t0);
  if (fa == 0) return t0;
  for (int s = 1; s <= kSteps; ++s) {
    double tb = t0 + (t1 - t0) * s / kSteps;
    const double fb = f(tb);
    ++stats.iterations;
    if (fb == 0) return tb;
    if ((fa < 0) != (fb < 0)) {
      for (int it = 0; it < 60 && tb - ta > 1e-12; ++it) {
        ++stats.iterations;
        const double tm = 0.5 * (ta + tb), fm = f(tm);
        if ((fa < 0) != (fm < 0)) tb = tm;
        else { ta = tm; fa = fm; }
      }
      return 0.5 * (ta + tb);
    }
    ta = t0 + (t1 - t0) * s / kSteps;
    fa = fb;
  }
  return std::nullopt;
}

}  // namespace isospline
