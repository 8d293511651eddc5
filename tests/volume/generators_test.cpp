#include <catch2/catch.hpp>

#include <cmath>
#include <numbers>

#include "isospline/core/error.h"
#include "isospline/volume/generators.h"

namespace isospline::test {

namespace {
constexpr double kPi = std::numbers::pi;

Vec3 centralDifference(const AnalyticField& f, const Vec3& p, double h = 1e-6) {
  Vec3 g;
  for (int a = 0; a < 3; ++a) {
    Vec3 lo = p, hi = p;
    lo[a] -= h;
    hi[a] += h;
    g[a] = (f.value(hi) - f.value(lo)) / (2 * h);
  }
  return g;
}
}  // namespace

TEST_CASE("Marschner-Lobb value matches the formula at hand-computed points", "[generators]") {
  const MarschnerLobbField ml;  // alpha 0.25, fM 6
  // On the z axis r = 0: rho_r = cos(2 pi 6) = 1, so rho = (1.5 - sin(pi z/2)) / 2.5.
  CHECK(ml.value({0, 0, 0}) == Approx(0.6).epsilon(1e-14));
  CHECK(ml.value({0, 0, 1}) == Approx(0.2).epsilon(1e-14));
  CHECK(ml.value({0, 0, -1}) == Approx(1.0).epsilon(1e-14));
  CHECK(ml.value({0, 0, 1.0 / 3.0}) == Approx(0.4).epsilon(1e-14));  // sin(pi/6) = 1/2
  // r = 1 (any direction in the xy plane): cos(pi/2) = 0, rho_r = 1, rho(z=0) = 1.5/2.5.
  CHECK(ml.value({1, 0, 0}) == Approx(0.6).epsilon(1e-14));
  CHECK(ml.value({0, -1, 0}) == Approx(0.6).epsilon(1e-14));
  // cos(pi r/2) = 1/24 makes rho_r = cos(pi/2) = 0: rho(z=0) = 1.25/2.5 = 0.5 (2-D radius!).
  const double rZero = (2 / kPi) * std::acos(1.0 / 24.0);
  CHECK(ml.value({rZero / std::sqrt(2.0), rZero / std::sqrt(2.0), 0}) == Approx(0.5).epsilon(1e-12));
  // cos(pi r/2) = 1/12 makes rho_r = cos(pi) = -1: rho(z=0) = 1/2.5; with z = 1/3 it is 0.5/2.5.
  const double rMinus = (2 / kPi) * std::acos(1.0 / 12.0);
  CHECK(ml.value({0.6 * rMinus, 0.8 * rMinus, 0}) == Approx(0.4).epsilon(1e-12));
  CHECK(ml.value({0.6 * rMinus, 0.8 * rMinus, 1.0 / 3.0}) == Approx(0.2).epsilon(1e-12));

  // The 3-D radius copy would give rho_r = cos(12 pi cos(pi/4)) at (0,0,0.5), not 1.
  const double expected = (1 - std::sin(kPi / 4) + 0.25 * 2) / 2.5;
  CHECK(ml.value({0, 0, 0.5}) == Approx(expected).epsilon(1e-14));

  // Other parameters: alpha = 1, fM = 1 at r = 2/3 (cos(pi/3) = 1/2, rho_r = cos(pi) = -1).
  const MarschnerLobbField other(1.0, 1.0);
  CHECK(other.value({2.0 / 3.0, 0, 0}) == Approx((1 - 0 + 1 * (1 - 1)) / 4.0).margin(1e-14));
  CHECK(other.value({0, 0, 0}) == Approx((1 + 2) / 4.0).epsilon(1e-14));
}

TEST_CASE("Marschner-Lobb gradient is the derivative of the formula", "[generators]") {
  const MarschnerLobbField ml;
  // On the axis the radial part vanishes: grad = (0, 0, -(pi/2) cos(pi z/2) / 2.5).
  Vec3 g = ml.gradient({0, 0, 0});
  CHECK(g.x == Approx(0).margin(1e-14));
  CHECK(g.y == Approx(0).margin(1e-14));
  CHECK(g.z == Approx(-kPi / 5).epsilon(1e-14));
  g = ml.gradient({0, 0, 1});
  CHECK(g.z == Approx(0).margin(1e-14));

  const Vec3 points[] = {{0.1, 0.2, 0.3},  {-0.7, 0.4, -0.2}, {0.95, -0.05, 0.9}, {1e-6, 2e-6, 0.5},
                         {0.33, -0.61, -0.8}, {-0.5, -0.5, 0.0}, {0.02, 0.01, -0.4}};
  for (const Vec3& p : points) {
    const Vec3 analytic = ml.gradient(p);
    const Vec3 numeric = centralDifference(ml, p);
    for (int a = 0; a < 3; ++a) {
      INFO("point " << p.x << " " << p.y << " " << p.z << " axis " << a);
      CHECK(analytic[a] == Approx(numeric[a]).margin(1e-6));
    }
  }
  // Gradient is continuous across the axis (the sin(h)/r limit).
  const Vec3 nearAxis = ml.gradient({1e-9, 0, 0.2});
  const Vec3 offAxis = ml.gradient({1e-3, 0, 0.2});
  CHECK(nearAxis.x == Approx(0).margin(1e-6));
  CHECK(offAxis.x == Approx(centralDifference(ml, {1e-3, 0, 0.2}).x).margin(1e-6));
}

TEST_CASE("sphere and torus fields: values and gradients", "[generators]") {
  const SphereField sphere(0.6);
  CHECK(sphere.value({0, 0, 0}) == Approx(0.6));
  CHECK(sphere.value({0.6, 0, 0}) == Approx(0).margin(1e-15));
  CHECK(sphere.value({0, 0.8, 0}) == Approx(-0.2));
  const Vec3 gs = sphere.gradient({0.3, 0.4, 0});
  CHECK(gs.x == Approx(-0.6));
  CHECK(gs.y == Approx(-0.8));

  const TorusField torus(0.55, 0.25);
  CHECK(torus.value({0.55, 0, 0}) == Approx(0.25));        // on the core circle
  CHECK(torus.value({0, 0.8, 0}) == Approx(0).margin(1e-15));  // outer equator
  CHECK(torus.value({0.55, 0, 0.25}) == Approx(0).margin(1e-15));
  CHECK(torus.value({0, 0, 0}) == Approx(0.25 - 0.55));
  for (const Vec3& p : {Vec3{0.3, 0.5, 0.1}, Vec3{-0.6, 0.1, -0.2}, Vec3{0.2, -0.2, 0.3}}) {
    const Vec3 a = torus.gradient(p), n = centralDifference(torus, p);
    for (int k = 0; k < 3; ++k) CHECK(a[k] == Approx(n[k]).margin(1e-6));
    const Vec3 as = sphere.gradient(p), ns = centralDifference(sphere, p);
    for (int k = 0; k < 3; ++k) CHECK(as[k] == Approx(ns[k]).margin(1e-6));
  }
}

TEST_CASE("generateVolume samples on [-1,1]^3 at the function's own coordinates", "[generators]") {
  GeneratorOptions options;
  options.size = 41;
  const Volume v = generateVolume(options);
  CHECK(v.dims == Dims{41, 41, 41});
  CHECK(v.spacing.x == Approx(0.05));
  CHECK(v.origin == Vec3{-1, -1, -1});
  CHECK(v.format == "generated");
  REQUIRE_NOTHROW(v.validate());
  const MarschnerLobbField ml;
  // Sample (20, 20, k) is at (0, 0, -1 + k/20).
  for (int k : {0, 10, 20, 27, 40}) {
    const double z = -1 + k / 20.0;
    CHECK(v.at(20, 20, k) == Approx((1.5 - std::sin(kPi * z / 2)) / 2.5).epsilon(1e-6));
  }
  const Vec3 last = v.worldFromIndex().point({40, 40, 40});
  CHECK(last.x == Approx(1));
  CHECK(last.z == Approx(1));
  CHECK(v.at(3, 17, 29) == Approx(ml.value(v.worldFromIndex().point({3, 17, 29}))).epsilon(1e-6));

  options.kind = "sphere";
  options.size = 5;
  options.radius = 0.5;
  const Volume s = generateVolume(options);
  CHECK(s.at(2, 2, 2) == Approx(0.5));
  CHECK(s.at(0, 2, 2) == Approx(-0.5));
  CHECK(s.at(0, 0, 0) == Approx(0.5 - std::sqrt(3.0)));
}

TEST_CASE("generator noise is Gaussian with the requested sigma and reproducible", "[generators]") {
  GeneratorOptions options;
  options.kind = "sphere";
  options.size = 32;
  const Volume clean = generateVolume(options);
  options.noise = 0.1;
  options.seed = 7;
  const Volume a = generateVolume(options), b = generateVolume(options);
  options.seed = 8;
  const Volume c = generateVolume(options);
  CHECK(a.samples == b.samples);
  CHECK(a.samples != c.samples);
  double sum = 0, sum2 = 0;
  for (std::size_t i = 0; i < a.samples.size(); ++i) {
    const double d = double(a.samples[i]) - double(clean.samples[i]);
    sum += d;
    sum2 += d * d;
  }
  const double n = double(a.samples.size());
  // 32768 samples: the sample mean has sd 0.1/181 and the sample sd is within ~1% of 0.1.
  CHECK(std::abs(sum / n) < 0.003);
  CHECK(std::sqrt(sum2 / n) == Approx(0.1).epsilon(0.03));
}

TEST_CASE("sampleInto honours anisotropic and oblique geometry", "[generators]") {
  Volume v;
  v.dims = {6, 7, 8};
  v.spacing = {0.1, 0.2, 0.3};
  v.origin = {0.5, -0.4, 0.2};
  v.direction = Mat3::fromColumns({0, 1, 0}, {-1, 0, 0}, {0, 0, 1});
  const SphereField sphere(0.7);
  sampleInto(v, sphere);
  REQUIRE(v.samples.size() == 6u * 7u * 8u);
  // Index (2, 3, 4) -> origin + 2*0.1*e_y - 3*0.2*e_x + 4*0.3*e_z.
  const Vec3 p{0.5 - 0.6, -0.4 + 0.2, 0.2 + 1.2};
  CHECK(v.at(2, 3, 4) == Approx(0.7 - length(p)).epsilon(1e-6));
}

TEST_CASE("generator options are validated", "[generators][bad-input]") {
  GeneratorOptions options;
  options.kind = "cube";
  CHECK_THROWS_AS(generateVolume(options), Error);
  options.kind = "sphere";
  options.size = 1;
  CHECK_THROWS_AS(generateVolume(options), Error);
  options.size = 8;
  options.noise = -1;
  CHECK_THROWS_AS(generateVolume(options), Error);
  options.noise = 0;
  options.radius = -2;
  CHECK_THROWS_AS(generateVolume(options), Error);
  options.kind = "sphere";
  options.radius = 0.5;
  options.size = int64_t{1} << 22;  // 2^66 voxels: refused before allocation
  CHECK_THROWS_AS(generateVolume(options), Error);
}

}  // namespace isospline::test
