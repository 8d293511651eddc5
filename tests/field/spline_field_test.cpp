#include <catch2/catch.hpp>

#include <algorithm>
#include <atomic>
#include <cstring>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iomanip>
#include <random>
#include <sys/wait.h>

#include "isospline/volume/generators.h"
#include "isospline/field/spline_field.h"
#include "isospline/volume/nrrd.h"
#include "isospline/volume/volume_io.h"
#include "support/reference_kernels.h"
#include "support/spline_test_util.h"
#include "support/temp_dir.h"

namespace isospline::test {

namespace {

// A cubic polynomial with every kind of term of total degree <= 3, in scaled coordinates so that
// values stay O(1) on a 40^3 grid. Exact gradient alongside.
struct Cubic {
  double s = 1.0 / 20.0;
  double value(double x, double y, double z) const {
    const double u = (x - 20) * s, v = (y - 20) * s, w = (z - 20) * s;
    return 0.3 + 0.5 * u - 0.7 * v + 0.2 * w + 0.8 * u * u - 0.4 * v * w + 0.6 * u * v * w +
           0.9 * u * u * u - 0.5 * v * v * v + 0.3 * w * w * u + 0.25 * w * w * w;
  }
  Vec3 gradient(double x, double y, double z) const {
    const double u = (x - 20) * s, v = (y - 20) * s, w = (z - 20) * s;
    return Vec3{0.5 + 1.6 * u + 0.6 * v * w + 2.7 * u * u + 0.3 * w * w,
                -0.7 - 0.4 * w + 0.6 * u * w - 1.5 * v * v,
                0.2 - 0.4 * v + 0.6 * u * v + 0.6 * w * u + 0.75 * w * w} *
           s;
  }
};

const Reconstruction kAll[] = {Reconstruction::BSplineApprox, Reconstruction::BSplineInterp,
                               Reconstruction::Trilinear};

}  // namespace

TEST_CASE("enum names round-trip", "[spline-field]") {
  for (Reconstruction r : kAll) CHECK(parseReconstruction(reconstructionName(r)) == r);
  for (Boundary b : {Boundary::Mirror, Boundary::Periodic}) CHECK(parseBoundary(boundaryName(b)) == b);
  for (NormalMode n : {NormalMode::Analytic, NormalMode::Icd, NormalMode::Cd})
    CHECK(parseNormalMode(normalModeName(n)) == n);
  CHECK(parseReconstruction("bspline-interp") == Reconstruction::BSplineInterp);
  CHECK(parseReconstruction("cubic") == std::nullopt);
  CHECK(parseBoundary("clamp") == std::nullopt);
  CHECK(parseNormalMode("") == std::nullopt);
}

TEST_CASE("interpolation spline passes through every sample, both boundaries", "[spline-field]") {
  auto v = randomVolume({9, 7, 6}, 3);
  for (Boundary b : {Boundary::Mirror, Boundary::Periodic}) {
    INFO(boundaryName(b));
    SplineField field(v, Reconstruction::BSplineInterp, b);
    double worst = 0;
    for (int64_t k = 0; k < 6; ++k)
      for (int64_t j = 0; j < 7; ++j)
        for (int64_t i = 0; i < 9; ++i)
          worst = std::max(worst, std::abs(field.value(Vec3(i, j, k)) - v->at(i, j, k)));
    CHECK(worst < 2e-6);
  }
  // Trilinear also interpolates; the approximation spline does not (it smooths).
  SplineField tri(v, Reconstruction::Trilinear);
  CHECK(tri.value({3, 4, 5}) == Approx(v->at(3, 4, 5)));
  SplineField approx(v, Reconstruction::BSplineApprox);
  CHECK(std::abs(approx.value({3, 4, 2}) - v->at(3, 4, 2)) > 1e-4);
}

TEST_CASE("every reconstruction equals the direct kernel sum, borders included", "[spline-field]") {
  // Reference: coefficients by a dense solve, f(p) = sum c[fold(m)] k(p - m) over all taps.
  const Dims dims{7, 6, 5};
  auto v = randomVolume(dims, 21);
  std::mt19937 rng(4);
  for (Boundary b : {Boundary::Mirror, Boundary::Periodic})
    for (Reconstruction r : kAll) {
      INFO(boundaryName(b) << " " << reconstructionName(r));
      SplineField field(v, r, b);
      const auto coeffs = referenceCoefficients(*v, b, r == Reconstruction::BSplineInterp);
      const Kernel& kernel = r == Reconstruction::Trilinear ? kLinearKernel : kBSpline3Kernel;
      for (int trial = 0; trial < 300; ++trial) {
        const Vec3 p = randomPoint(rng, {0, 0, 0}, {6, 5, 4});
        CHECK(field.value(p) == Approx(referenceValue(coeffs, dims, b, kernel, p)).margin(2e-6));
      }
      // The far corner belongs to the last cell (t = 1): still the kernel sum there, and for the
      // interpolating reconstructions also the sample itself.
      const Vec3 corner{6, 5, 4};
      const double atCorner = field.value(corner);
      CHECK(atCorner == Approx(referenceValue(coeffs, dims, b, kernel, corner)).margin(2e-6));
      if (r != Reconstruction::BSplineApprox) CHECK(atCorner == Approx(v->at(6, 5, 4)).margin(2e-6));
    }
}

TEST_CASE("interpolation spline reproduces a cubic polynomial away from the faces", "[spline-field]") {
  const Cubic cubic;
  auto v = volumeFrom({40, 40, 40}, [&](double x, double y, double z) { return cubic.value(x, y, z); });
  SplineField field(v, Reconstruction::BSplineInterp, Boundary::Mirror);
  std::mt19937 rng(1);
  for (int trial = 0; trial < 500; ++trial) {
    // At least 16 samples from every face: the boundary error decays as 0.268^d.
    const Vec3 p = randomPoint(rng, {16, 16, 16}, {23, 23, 23});
    const FieldSample s = field.sample(p);
    CHECK(s.value == Approx(cubic.value(p.x, p.y, p.z)).margin(2e-6));
    const Vec3 g = cubic.gradient(p.x, p.y, p.z);
    CHECK(s.gradient.x == Approx(g.x).margin(1e-6));
    CHECK(s.gradient.y == Approx(g.y).margin(1e-6));
    CHECK(s.gradient.z == Approx(g.z).margin(1e-6));
    CHECK(field.gradient(p, NormalMode::Analytic).x == s.gradient.x);
  }
}

TEST_CASE("approximation spline and trilinear reproduce linear fields", "[spline-field]") {
  auto lin = [](double x, double y, double z) { return 0.25 + 0.1 * x - 0.05 * y + 0.2 * z; };
  auto v = volumeFrom({34, 33, 35}, lin);
  std::mt19937 rng(2);
  for (Reconstruction r : {Reconstruction::BSplineApprox, Reconstruction::Trilinear}) {
    INFO(reconstructionName(r));
    SplineField field(v, r, Boundary::Mirror);
    for (int trial = 0; trial < 300; ++trial) {
      const Vec3 p = randomPoint(rng, {16, 16, 16}, {17, 16.9, 18});
      const FieldSample s = field.sample(p);
      CHECK(s.value == Approx(lin(p.x, p.y, p.z)).margin(2e-6));
      CHECK(s.gradient.x == Approx(0.1).margin(1e-6));
      CHECK(s.gradient.y == Approx(-0.05).margin(1e-6));
      CHECK(s.gradient.z == Approx(0.2).margin(1e-6));
    }
  }
}

TEST_CASE("gradient and Hessian match central differences of the spline itself", "[spline-field]") {
  auto v = randomVolume({12, 11, 10}, 8);
  std::mt19937 rng(3);
  const double h = 1e-5;
  for (Boundary b : {Boundary::Mirror, Boundary::Periodic})
    for (Reconstruction r : kAll) {
      INFO(boundaryName(b) << " " << reconstructionName(r));
      SplineField field(v, r, b);
      for (int trial = 0; trial < 200; ++trial) {
        Vec3 p = randomPoint(rng, {0.0, 0.0, 0.0}, {11, 10, 9});
        // Keep the difference stencil inside one cell: trilinear derivatives jump at the faces,
        // cubic second derivatives have kinks there.
        for (int a = 0; a < 3; ++a) {
          const double f = p[a] - std::floor(p[a]);
          if (f < 1e-3) p[a] += 2e-3;
          if (f > 1 - 1e-3) p[a] -= 2e-3;
        }
        const FieldSample s = field.sample(p, true);
        CHECK(field.value(p) == Approx(s.value).margin(1e-12));
        for (int a = 0; a < 3; ++a) {
          Vec3 e;
          e[a] = h;
          const double fd = (field.value(p + e) - field.value(p - e)) / (2 * h);
          CHECK(s.gradient[a] == Approx(fd).margin(1e-6));
          const Vec3 gd = (field.sample(p + e).gradient - field.sample(p - e).gradient) / (2 * h);
          // Upper-triangle index of (a, c) for c >= a: 0 xx 1 xy 2 xz 3 yy 4 yz 5 zz.
          const int row[3] = {0, 3, 5};
          for (int c = a; c < 3; ++c) CHECK(s.hessian[row[a] + c - a] == Approx(gd[c]).margin(1e-5));
        }
      }
    }
}

TEST_CASE("world gradient on anisotropic, oblique grids", "[spline-field]") {
  // f_world(p) = a . p + 3: its world gradient is a whatever the grid geometry.
  const Vec3 a{0.3, -1.2, 0.7};
  auto v = std::make_shared<Volume>();
  v->allocate({36, 36, 36});
  v->spacing = {0.5, 1.25, 2.0};
  v->origin = {-3, 4, 1};
  const double c = std::cos(0.4), s = std::sin(0.4);
  v->direction = Mat3::fromColumns({c, s, 0}, {-s * 0.6, c * 0.6, 0.8}, {s * 0.8, -c * 0.8, 0.6});
  const Affine worldFromIndex = v->worldFromIndex();
  for (int64_t k = 0; k < 36; ++k)
    for (int64_t j = 0; j < 36; ++j)
      for (int64_t i = 0; i < 36; ++i) v->at(i, j, k) = float(dot(a, worldFromIndex.point(Vec3(i, j, k))) + 3);
  std::mt19937 rng(5);
  for (Reconstruction r : kAll) {
    INFO(reconstructionName(r));
    SplineField field(v, r);
    const Mat3 toWorld = field.worldGradientFromIndexGradient();
    for (int trial = 0; trial < 100; ++trial) {
      // >= 16 samples from the faces: the mirror extension of a linear field is not linear, and
      // the interpolation spline feels that with weight 0.268^d.
      const Vec3 p = randomPoint(rng, {16, 16, 16}, {19, 19, 19});
      const Vec3 g = toWorld * field.sample(p).gradient;
      CHECK(g.x == Approx(a.x).margin(1e-4));
      CHECK(g.y == Approx(a.y).margin(1e-4));
      CHECK(g.z == Approx(a.z).margin(1e-4));
      for (NormalMode m : {NormalMode::Icd, NormalMode::Cd}) {
        const Vec3 gm = toWorld * field.gradient(p, m);
        CHECK(length(gm - a) < 1e-4);
      }
    }
  }
}

TEST_CASE("icd: b3' along the axis, linear across the others", "[spline-field][normals]") {
  // f = x y^2: icd_x at (x, y, z) is the linear interpolation of y^2 between the nodes around y;
  // icd_y is the 1-D spline derivative 2y x interpolated linearly in x (exact: linear in x).
  auto v = volumeFrom({40, 40, 40}, [](double x, double y, double) { return x * y * y / 400.0; });
  SplineField field(v, Reconstruction::BSplineInterp);
  std::mt19937 rng(6);
  for (int trial = 0; trial < 200; ++trial) {
    const Vec3 p = randomPoint(rng, {16, 16, 16}, {23, 23, 23});
    const double j = std::floor(p.y), t = p.y - j;
    const Vec3 g = field.gradient(p, NormalMode::Icd);
    CHECK(g.x == Approx(((1 - t) * j * j + t * (j + 1) * (j + 1)) / 400.0).margin(1e-6));
    CHECK(g.y == Approx(2 * p.y * p.x / 400.0).margin(1e-6));
    CHECK(g.z == Approx(0.0).margin(1e-6));
    // The analytic gradient is exact: y^2 / 400 for x.
    CHECK(field.gradient(p, NormalMode::Analytic).x == Approx(p.y * p.y / 400.0).margin(1e-6));
  }
  // At grid nodes icd and the analytic gradient agree (nothing left to interpolate).
  auto r = randomVolume({8, 8, 8}, 12);
  {
    SplineField f(r, Reconstruction::BSplineInterp);
    for (int64_t q = 1; q < 7; ++q) {
      const Vec3 node(q, 7 - q, (q * 3) % 8);
      const Vec3 d = f.gradient(node, NormalMode::Icd) - f.gradient(node, NormalMode::Analytic);
      CHECK(length(d) < 1e-5);
    }
  }
  // bspline-approx: the 1-D approximating spline of the samples on the line, x-derivative of
  // sum s_i b3'(x - i) on the nodes; for f = x^3 that is 3x^2 + 1 (the B-spline of x^3 is
  // x^3 + x), independent of y and z.
  auto cube = volumeFrom({40, 40, 40}, [](double x, double, double) { return (x - 20) * (x - 20) * (x - 20) / 1000.0; });
  SplineField approx(cube, Reconstruction::BSplineApprox);
  for (int trial = 0; trial < 50; ++trial) {
    const Vec3 p = randomPoint(rng, {16, 16, 16}, {23, 23, 23});
    const double u = p.x - 20;
    CHECK(approx.gradient(p, NormalMode::Icd).x == Approx((3 * u * u + 1) / 1000.0).margin(1e-6));
  }
}

TEST_CASE("cd: central differences at the nodes, trilinear in between", "[spline-field][normals]") {
  // f = x^3 (scaled): at node i the central difference is ((i+1)^3 - (i-1)^3)/2 = 3 i^2 + 1.
  auto v = volumeFrom({12, 6, 5}, [](double x, double, double) { return x * x * x / 100.0; });
  SplineField field(v, Reconstruction::BSplineInterp);
  std::mt19937 rng(9);
  for (int trial = 0; trial < 200; ++trial) {
    const Vec3 p = randomPoint(rng, {1, 0, 0}, {10, 5, 4});
    const double i = std::floor(p.x), t = p.x - i;
    const double expected = ((1 - t) * (3 * i * i + 1) + t * (3 * (i + 1) * (i + 1) + 1)) / 100.0;
    const Vec3 g = field.gradient(p, NormalMode::Cd);
    CHECK(g.x == Approx(expected).margin(1e-5));
    CHECK(g.y == Approx(0.0).margin(1e-6));
    CHECK(g.z == Approx(0.0).margin(1e-6));
  }
  // Border nodes (mirror): one-sided differences, exact for a linear field.
  auto lin = volumeFrom({5, 5, 5}, [](double x, double y, double z) { return 2 * x - y + 0.5 * z; });
  SplineField lf(lin, Reconstruction::BSplineInterp);
  for (const Vec3& p : {Vec3(0, 0, 0), Vec3(4, 4, 4), Vec3(0, 4, 2.5), Vec3(4, 0.3, 0)}) {
    const Vec3 g = lf.gradient(p, NormalMode::Cd);
    CHECK(g.x == Approx(2.0));
    CHECK(g.y == Approx(-1.0));
    CHECK(g.z == Approx(0.5));
  }
  // Periodic: the border node's neighbours wrap around.
  SplineField pf(lin, Reconstruction::BSplineInterp, Boundary::Periodic);
  CHECK(pf.gradient({0, 2, 2}, NormalMode::Cd).x == Approx((2.0 - 8.0) / 2));
}

TEST_CASE("cell Bezier patches reproduce the field", "[spline-field][bezier]") {
  auto v = randomVolume({6, 5, 7}, 14);
  auto bernstein = [](int a, double u) {
    const double c[4] = {1, 3, 3, 1};
    return c[a] * std::pow(u, a) * std::pow(1 - u, 3 - a);
  };
  std::mt19937 rng(15);
  for (Boundary b : {Boundary::Mirror, Boundary::Periodic})
    for (Reconstruction r : kAll) {
      INFO(boundaryName(b) << " " << reconstructionName(r));
      SplineField field(v, r, b);
      for (int trial = 0; trial < 60; ++trial) {
        const int64_t i = trial % 5, j = (trial / 5) % 4, k = trial % 6;
        const std::array<float, 64> bez = field.cellBezier(i, j, k);
        const Vec3 uvw = randomPoint(rng, {0, 0, 0}, {1, 1, 1});
        double sum = 0;
        for (int c = 0; c < 4; ++c)
          for (int bb = 0; bb < 4; ++bb)
            for (int a = 0; a < 4; ++a)
              sum += bez[a + 4 * (bb + 4 * c)] * bernstein(a, uvw.x) * bernstein(bb, uvw.y) * bernstein(c, uvw.z);
        CHECK(sum == Approx(field.value(Vec3(i, j, k) + uvw)).margin(1e-5));
      }
    }
}

TEST_CASE("points outside the grid and degenerate axes are safe", "[spline-field][bad-input]") {
  auto v = randomVolume({4, 1, 3}, 16);
  SplineField field(v, Reconstruction::BSplineInterp);
  CHECK(field.contains({3, 0, 2}));
  CHECK_FALSE(field.contains({3.0001, 0, 2}));
  CHECK_FALSE(field.contains({1, 0.5, 1}));
  CHECK_FALSE(field.contains({NAN, 0, 0}));
  // An axis of one sample: the field is constant along it.
  CHECK(field.value({2, 0, 1}) == Approx(v->at(2, 0, 1)).margin(1e-6));
  // Far outside or NaN: no crash (callers check contains(), evaluation stays in memory).
  (void)field.value({-1e9, 1e9, 5});
  (void)field.sample({NAN, NAN, NAN}, true);
  (void)field.gradient({1e30, -4, 2}, NormalMode::Cd);
  (void)field.gradient({1e30, -4, 2}, NormalMode::Icd);
  CHECK_THROWS(SplineField(nullptr, Reconstruction::Trilinear));
}

TEST_CASE("isovalue-independent memory stays within 12 bytes per voxel", "[spline-field][memory]") {
  auto v = randomVolume({64, 64, 64}, 17);
  SplineField field(v, Reconstruction::BSplineInterp);
  // Coefficients with two layers of padding: 4 (68/64)^3 = 4.8 bytes per voxel.
  CHECK(field.memoryBytes() <= std::size_t(68 * 68 * 68 * 4));
}

namespace {

double angleBetween(const Vec3& a, const Vec3& b) {
  const double c = dot(a, b) / (length(a) * length(b));
  return std::acos(std::clamp(c, -1.0, 1.0));
}

// Mean angle (radians) between the estimated world gradient and the true one at fixed random
// points of [-0.8, 0.8]^3 where the true gradient is well defined (|grad| > 0.2).
double meanNormalError(int64_t n, Reconstruction r, NormalMode mode) {
  GeneratorOptions options;
  options.kind = "marschner-lobb";
  options.size = n;
  auto volume = std::make_shared<Volume>(generateVolume(options));
  const MarschnerLobbField truth;
  SplineField field(volume, r);
  const Affine indexFromWorld = volume->indexFromWorld();
  const Mat3 toWorld = field.worldGradientFromIndexGradient();
  std::mt19937 rng(2024);
  double sum = 0;
  int count = 0;
  while (count < 2000) {
    const Vec3 w = randomPoint(rng, {-0.8, -0.8, -0.8}, {0.8, 0.8, 0.8});
    const Vec3 g = truth.gradient(w);
    if (length(g) < 0.2) continue;
    sum += angleBetween(toWorld * field.gradient(indexFromWorld.point(w), mode), g);
    ++count;
  }
  return sum / count;
}

}  // namespace

TEST_CASE("Marschner-Lobb: analytic normals converge and beat central differences", "[spline-field][normals][marschner-lobb]") {
  const double e32 = meanNormalError(32, Reconstruction::BSplineInterp, NormalMode::Analytic);
  const double e64 = meanNormalError(64, Reconstruction::BSplineInterp, NormalMode::Analytic);
  const double e128 = meanNormalError(128, Reconstruction::BSplineInterp, NormalMode::Analytic);
  const double cd64 = meanNormalError(64, Reconstruction::BSplineInterp, NormalMode::Cd);
  const double icd64 = meanNormalError(64, Reconstruction::BSplineInterp, NormalMode::Icd);
  const double deg = 180 / M_PI;
  WARN("Marschner-Lobb mean normal error (deg): interp+analytic N=32 " << e32 * deg << ", N=64 "
       << e64 * deg << ", N=128 " << e128 * deg << "; N=64 icd " << icd64 * deg << ", cd " << cd64 * deg);
  CHECK(e64 < e32);
  CHECK(e128 < e64);
  CHECK(e64 < cd64);
  // Fourth order: doubling N should cut the error by well over 2 once resolved.
  CHECK(e128 < 0.5 * e64);
}

namespace {

// /usr/bin/python3 with numpy and scipy, or empty.
bool haveScipy() {
  return std::system("/usr/bin/python3 -c 'import numpy, scipy.ndimage' >/dev/null 2>&1") == 0;
}

}  // namespace

TEST_CASE("values agree with scipy.ndimage.map_coordinates", "[spline-field][scipy]") {
  if (!haveScipy()) {
    WARN("skipped: /usr/bin/python3 has no scipy");
    return;
  }
  const TempDir dir;
  const Dims dims{11, 9, 8};
  auto v = randomVolume(dims, 77);
  {
    std::ofstream out(dir.file("volume.f32"), std::ios::binary);
    out.write(reinterpret_cast<const char*>(v->samples.data()), std::streamsize(v->samples.size() * sizeof(float)));
  }
  std::mt19937 rng(78);
  std::vector<Vec3> points;
  for (int q = 0; q < 400; ++q) points.push_back(randomPoint(rng, {0, 0, 0}, {10, 8, 7}));
  // The faces and corners too.
  points.push_back({0, 0, 0});
  points.push_back({10, 8, 7});
  points.push_back({0, 8, 3.5});
  {
    std::ofstream out(dir.file("points.txt"));
    out.precision(17);
    for (const Vec3& p : points) out << p.x << ' ' << p.y << ' ' << p.z << '\n';
  }
  // scipy indexes (z, y, x) for an x-fastest array reshaped to (nz, ny, nx).
  const std::string script = R"(
import sys, numpy as np
from scipy import ndimage
d = sys.argv[1]
vol = np.fromfile(d + '/volume.f32', dtype=np.float32).reshape((8, 9, 11)).astype(np.float64)
pts = np.loadtxt(d + '/points.txt')
coords = pts[:, ::-1].T
cases = [(3, 'mirror', True), (3, 'grid-wrap', True), (3, 'mirror', False), (1, 'mirror', False)]
out = [ndimage.map_coordinates(vol, coords, order=o, mode=m, prefilter=p) for o, m, p in cases]
np.savetxt(d + '/scipy.txt', np.array(out).T, fmt='%.17g')
)";
  {
    std::ofstream out(dir.file("ref.py"));
    out << script;
  }
  REQUIRE(std::system(("/usr/bin/python3 " + dir.file("ref.py") + " " + dir.path().string()).c_str()) == 0);
  std::ifstream in(dir.file("scipy.txt"));
  const SplineField fields[4] = {SplineField(v, Reconstruction::BSplineInterp, Boundary::Mirror),
                                 SplineField(v, Reconstruction::BSplineInterp, Boundary::Periodic),
                                 SplineField(v, Reconstruction::BSplineApprox, Boundary::Mirror),
                                 SplineField(v, Reconstruction::Trilinear, Boundary::Mirror)};
  std::vector<std::array<double, 4>> reference(points.size());
  for (std::size_t q = 0; q < points.size(); ++q)
    for (int c = 0; c < 4; ++c) {
      REQUIRE(in >> reference[q][c]);
      const Vec3& p = points[q];
      INFO("case " << c << " at " << p.x << ' ' << p.y << ' ' << p.z);
      CHECK(fields[c].value(p) == Approx(reference[q][c]).margin(2e-6));
    }
  // The same through the executable: `isospline probe` on an NRRD copy of the volume.
  writeNrrd(*v, dir.file("volume.nrrd"), false);
  const char* options[4] = {"--kernel bspline-interp --boundary mirror", "--kernel bspline-interp --boundary periodic",
                            "--kernel bspline-approx", "--kernel trilinear"};
  for (int c = 0; c < 4; ++c) {
    INFO(options[c]);
    const std::string out = dir.file("probe" + std::to_string(c) + ".txt");
    const std::string cmd = std::string(ISOSPLINE_EXE) + " probe " + dir.file("volume.nrrd") + " " + options[c] +
                            " --points " + dir.file("points.txt") + " > " + out;
    REQUIRE(std::system(cmd.c_str()) == 0);
    std::ifstream probe(out);
    for (std::size_t q = 0; q < points.size(); ++q) {
      double value = 0, gx = 0, gy = 0, gz = 0;
      REQUIRE(probe >> value >> gx >> gy >> gz);
      CHECK(value == Approx(reference[q][c]).margin(2e-6));
    }
  }
}

TEST_CASE("probe: world coordinates, nan outside, Hessian columns", "[spline-field][probe]") {
  const TempDir dir;
  // f_world = a . p on an anisotropic grid: world gradient a, Hessian 0 (trilinear has none).
  const Vec3 a{0.5, -2.0, 1.5};
  Volume v;
  v.allocate({6, 5, 4});
  v.spacing = {0.5, 2.0, 1.25};
  v.origin = {1, 2, 3};
  for (int64_t k = 0; k < 4; ++k)
    for (int64_t j = 0; j < 5; ++j)
      for (int64_t i = 0; i < 6; ++i) v.at(i, j, k) = float(dot(a, v.worldFromIndex().point(Vec3(i, j, k))));
  writeNrrd(v, dir.file("lin.nrrd"), false);
  const Vec3 inside = v.worldFromIndex().point({2.5, 1.5, 1.25});
  const Vec3 corner = v.worldFromIndex().point({5, 4, 3});
  {
    std::ofstream pts(dir.file("pts.txt"));
    pts.precision(17);
    pts << inside.x << ' ' << inside.y << ' ' << inside.z << '\n';
    pts << corner.x << ' ' << corner.y << ' ' << corner.z << '\n';
    pts << "0 0 0\n";  // outside the grid
  }
  const std::string out = dir.file("out.txt");
  REQUIRE(std::system((std::string(ISOSPLINE_EXE) + " probe " + dir.file("lin.nrrd") +
                       " --kernel trilinear --world --hessian --points " + dir.file("pts.txt") + " > " + out)
                          .c_str()) == 0);
  std::ifstream in(out);
  for (const Vec3& p : {inside, corner}) {
    double r[10];
    for (double& x : r) REQUIRE(in >> x);
    CHECK(r[0] == Approx(dot(a, p)).margin(1e-5));
    CHECK(r[1] == Approx(a.x).margin(1e-5));
    CHECK(r[2] == Approx(a.y).margin(1e-5));
    CHECK(r[3] == Approx(a.z).margin(1e-5));
  }
  std::string word;
  int nans = 0;
  while (in >> word) nans += word == "nan";
  CHECK(nans == 10);
  // World Hessian: f = w^T Q w on an oblique, anisotropic grid; the interpolation spline
  // reproduces it >= 16 samples from the faces; H_world = 2 Q = M^-T H_index M^-1.
  {
    const Mat3 q = Mat3::fromRows({0.5, 0.1, -0.2}, {0.1, -0.3, 0.05}, {-0.2, 0.05, 0.25});
    Volume quad;
    quad.allocate({36, 36, 36});
    quad.spacing = {0.4, 0.7, 0.55};
    const double c = std::cos(0.3), s = std::sin(0.3);
    quad.direction = Mat3::fromColumns({c, 0, -s}, {0, 1, 0}, {s, 0, c});
    const Affine wfi = quad.worldFromIndex();
    for (int64_t k = 0; k < 36; ++k)
      for (int64_t j = 0; j < 36; ++j)
        for (int64_t i = 0; i < 36; ++i) {
          const Vec3 w = wfi.point(Vec3(i, j, k));
          quad.at(i, j, k) = float(dot(w, q * w));
        }
    writeNrrd(quad, dir.file("quad.nrrd"), false);
    const Vec3 w = wfi.point({17.3, 18.1, 16.6});
    std::ofstream(dir.file("q.txt")) << std::setprecision(17) << w.x << ' ' << w.y << ' ' << w.z << '\n';
    REQUIRE(std::system((std::string(ISOSPLINE_EXE) + " probe " + dir.file("quad.nrrd") +
                         " --world --hessian --points " + dir.file("q.txt") + " > " + dir.file("q.out")).c_str()) == 0);
    std::ifstream qin(dir.file("q.out"));
    double r[10];
    for (double& x : r) REQUIRE(qin >> x);
    const Vec3 g = q * w * 2.0;
    CHECK(r[0] == Approx(dot(w, q * w)).margin(1e-4));
    CHECK(r[1] == Approx(g.x).margin(1e-4));
    CHECK(r[2] == Approx(g.y).margin(1e-4));
    CHECK(r[3] == Approx(g.z).margin(1e-4));
    const double h[6] = {2 * q.m[0][0], 2 * q.m[0][1], 2 * q.m[0][2], 2 * q.m[1][1], 2 * q.m[1][2], 2 * q.m[2][2]};
    for (int e = 0; e < 6; ++e) CHECK(r[4 + e] == Approx(h[e]).margin(1e-3));
  }
  // Bad point lines are an error (exit 1) naming the line.
  const std::string bad = dir.write("bad.txt", "1 2 3\n1 2\n");
  auto exitCode = [&](const std::string& args) {
    const int status = std::system((std::string(ISOSPLINE_EXE) + " probe " + args + " > /dev/null 2>&1").c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  };
  CHECK(exitCode(dir.file("lin.nrrd") + " --points " + bad) == 1);
  CHECK(exitCode(dir.file("missing.nrrd") + " --points " + bad) == 1);
  CHECK(exitCode(dir.file("lin.nrrd") + " --points " + dir.file("missing.txt")) == 1);
  CHECK(exitCode(dir.file("lin.nrrd") + " --points - --kernel cubic < /dev/null") == 2);
  CHECK(exitCode(dir.file("lin.nrrd") + " --points - --normals sobel < /dev/null") == 2);
  CHECK(exitCode(dir.file("lin.nrrd")) == 2);  // --points is required
  CHECK(exitCode(dir.file("lin.nrrd") + " --points - < /dev/null") == 0);
}

}  // namespace isospline::test

namespace isospline::test {

TEST_CASE("SampleUse::Consume gives the same coefficients and keeps a view's memory", "[spline-field]") {
  // 96 x 80 floats per slice = 30 KiB: several whole pages per slice are returned as the
  // prefilter passes, and must not have been needed (the coefficients match Keep's exactly).
  GeneratorOptions g;
  g.kind = "marschner-lobb";
  g.size = 80;
  const Volume source = generateVolume(g);
  for (Reconstruction r : {Reconstruction::BSplineInterp, Reconstruction::BSplineApprox, Reconstruction::Trilinear}) {
    const auto kept = std::make_shared<const Volume>(source);
    const auto consumed = std::make_shared<const Volume>(source);
    const SplineField reference(kept, r);
    const SplineField field(consumed, r, Boundary::Mirror, SampleUse::Consume);
    const auto a = reference.paddedCoefficients(), b = field.paddedCoefficients();
    REQUIRE(a.size() == b.size());
    CHECK(std::equal(a.begin(), a.end(), b.begin()));
    // The consumed samples' whole pages now read as zeros: most of the volume.
    const auto zeros = std::count(consumed->samples.begin(), consumed->samples.end(), 0.0f);
    CHECK(zeros > static_cast<std::ptrdiff_t>(consumed->samples.size() / 2));
    CHECK(std::count(kept->samples.begin(), kept->samples.end(), 0.0f) < zeros);
  }
  // A view is someone else's memory: Consume leaves it alone.
  auto buffer = std::make_shared<std::vector<float>>(source.samples.begin(), source.samples.end());
  Volume view = source;
  view.setView(buffer->data(), buffer->size(), buffer);
  const SplineField field(std::make_shared<const Volume>(view), Reconstruction::BSplineInterp, Boundary::Mirror,
                          SampleUse::Consume);
  CHECK(std::equal(buffer->begin(), buffer->end(), source.samples.begin()));
}

TEST_CASE("cellBezier's AVX2 conversion gives the baseline's bits", "[spline][simd]") {
  // Random coefficients over many magnitudes and signs, in a strided 4x4x4 window (as in the
  // padded array), denormals and zeros of both signs included.
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::uniform_int_distribution<int> exponent(-140, 40);
  constexpr int64_t sy = 7, sz = 7 * 5;
  std::vector<float> data(std::size_t(4 * sz));
  int compared = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    for (float& v : data) v = float(std::ldexp(unit(rng), trial % 3 == 0 ? exponent(rng) : 10));
    if (trial % 7 == 0) data[std::size_t(trial % 20)] = -0.0f;
    float baseline[64], vector[64];
    cubicCellBezierBaseline(data.data(), sy, sz, baseline);
    if (!cubicCellBezierAvx2(data.data(), sy, sz, vector)) {
      WARN("no AVX2: only the baseline ran");
      return;
    }
    for (int q = 0; q < 64; ++q) {
      CAPTURE(trial, q, baseline[q], vector[q]);
      REQUIRE(std::memcmp(&baseline[q], &vector[q], sizeof(float)) == 0);
    }
    ++compared;
  }
  CHECK(compared == 2000);
}

TEST_CASE("the AVX2 value and gradient give the baseline's bits", "[spline][simd]") {
  // The shading normal's evaluation (SplineField::sample): random coefficients over many
  // magnitudes, random fractions including the cell's faces, both builds compared bit for bit.
  std::mt19937 rng(8);
  std::uniform_real_distribution<double> unit(-1.0, 1.0), fraction(0.0, 1.0);
  std::uniform_int_distribution<int> exponent(-100, 40);
  constexpr int64_t sy = 6, sz = 6 * 5;
  std::vector<float> data(std::size_t(4 * sz));
  int compared = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    for (float& v : data) v = float(std::ldexp(unit(rng), trial % 3 == 0 ? exponent(rng) : 8));
    const double t[3] = {trial % 11 == 0 ? 0.0 : fraction(rng), trial % 13 == 0 ? 1.0 : fraction(rng), fraction(rng)};
    const FieldSample baseline = cubicSampleBaseline(data.data(), sy, sz, t[0], t[1], t[2]);
    FieldSample vector;
    if (!cubicSampleAvx2(data.data(), sy, sz, t[0], t[1], t[2], vector)) {
      WARN("no AVX2: only the baseline ran");
      return;
    }
    CAPTURE(trial, t[0], t[1], t[2]);
    REQUIRE(std::memcmp(&baseline.value, &vector.value, sizeof(double)) == 0);
    REQUIRE(std::memcmp(&baseline.gradient, &vector.gradient, sizeof(baseline.gradient)) == 0);
    ++compared;
  }
  CHECK(compared == 3000);
}

TEST_CASE("cellBezier equals the double conversion rounded, for every reconstruction", "[spline]") {
  GeneratorOptions g;
  g.kind = "marschner-lobb";
  g.size = 12;
  const auto volume = std::make_shared<Volume>(generateVolume(g));
  for (Reconstruction r : {Reconstruction::BSplineInterp, Reconstruction::BSplineApprox, Reconstruction::Trilinear}) {
    const SplineField field(volume, r);
    const Dims& n = field.dims();
    for (int64_t k = 0; k + 1 < n[2]; k += 3)
      for (int64_t j = 0; j + 1 < n[1]; j += 2)
        for (int64_t i = 0; i + 1 < n[0]; ++i) {
          const auto points = field.cellBezier(i, j, k);
          if (r == Reconstruction::Trilinear) continue;  // the baseline below is the cubic one
          float reference[64];
          const float* c = field.coefficientRow(j - 1, k - 1) + (i - 1);
          const int64_t sy = field.coefficientRow(j, k - 1) - field.coefficientRow(j - 1, k - 1);
          const int64_t sz = field.coefficientRow(j - 1, k) - field.coefficientRow(j - 1, k - 1);
          cubicCellBezierBaseline(c, sy, sz, reference);
          for (int q = 0; q < 64; ++q) REQUIRE(std::memcmp(&points[q], &reference[q], sizeof(float)) == 0);
        }
  }
}

TEST_CASE("cellBezier from shared slices equals cellBezier bit for bit", "[spline][simd]") {
  GeneratorOptions g;
  g.kind = "marschner-lobb";
  g.size = 14;
  const auto volume = std::make_shared<Volume>(generateVolume(g));
  for (Reconstruction r : {Reconstruction::BSplineInterp, Reconstruction::BSplineApprox}) {
    const SplineField field(volume, r);
    const Dims& n = field.dims();
    for (int64_t k = 0; k + 1 < n[2]; ++k)
      for (int64_t j = 0; j + 1 < n[1]; j += 3)
        for (int64_t i = 0; i + 1 < n[0]; i += 2) {
          SplineField::BezierSlice s[4];
          for (int z = 0; z < 4; ++z) field.bezierSlice(i, j, k - 1 + z, s[z]);
          std::array<float, 64> fromSlices;
          SplineField::bezierFromSlices(s[0], s[1], s[2], s[3], fromSlices);
          const auto direct = field.cellBezier(i, j, k);
          CAPTURE(i, j, k);
          REQUIRE(std::memcmp(fromSlices.data(), direct.data(), sizeof direct) == 0);
        }
  }
}

}  // namespace isospline::test

namespace isospline::test {

TEST_CASE("a field built from slices has the coefficients of one built from the samples, bit for bit",
          "[spline-field]") {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-500, 1500);
  auto samples = volumeFrom({17, 9, 12}, [&](double, double, double) { return std::round(u(rng)); });
  samples->spacing = {0.7, 0.7, 1.5};
  for (Reconstruction r : {Reconstruction::BSplineInterp, Reconstruction::BSplineApprox, Reconstruction::Trilinear})
    for (Boundary b : {Boundary::Mirror, Boundary::Periodic}) {
      INFO(int(r) << " " << int(b));
      const SplineField whole(samples, r, b);
      auto header = std::make_shared<Volume>(*samples);
      header->releaseSamples();
      std::atomic<int> reads{0};
      std::atomic<int64_t> rowsRead{0};
      const SliceSource slices = [&](int64_t k, int64_t firstRow, int64_t rows, float* out) {
        const int64_t nx = samples->dims[0];
        const float* from = samples->data() + std::size_t((k * samples->dims[1] + firstRow) * nx);
        std::copy(from, from + rows * nx, out);
        ++reads;
        rowsRead += rows;
      };
      const SplineField sliced(header, slices, r, b);
      CHECK(rowsRead == samples->dims[1] * samples->dims[2]);  // each row once
      CHECK(reads >= samples->dims[2]);
      const auto a = whole.paddedCoefficients(), c = sliced.paddedCoefficients();
      REQUIRE(a.size() == c.size());
      CHECK(std::memcmp(a.data(), c.data(), a.size() * sizeof(float)) == 0);
      CHECK(sliced.worldFromIndex().linear.m == whole.worldFromIndex().linear.m);
      CHECK_FALSE(sliced.volume().hasSamples());
      // And a header without samples cannot make a field from samples.
      CHECK_THROWS_WITH(SplineField(header, r, b), Catch::Contains("released"));
    }
  // Its header must not hold samples: which would the field use?
  CHECK_THROWS_WITH(SplineField(samples, SliceSource{}, Reconstruction::BSplineInterp),
                    Catch::Contains("without samples"));
}

}  // namespace isospline::test
