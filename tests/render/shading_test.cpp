// Blinn-Phong terms and the cosine hemisphere sampler.
#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include "isospline/render/shading.h"

namespace isospline::test {

TEST_CASE("Blinn-Phong: ambient, Lambert and the highlight", "[shading]") {
  const Vec3 n{0, 0, 1}, color{0.5, 0.25, 1.0};
  Material m;
  // Light and viewer along the normal: diffuse cos = 1, halfway = n, specular 1.
  const Vec3 lit = blinnPhong(n, n, color, {LightSample{n, {1, 1, 1}, 1.0}}, 1.0, m);
  CHECK(lit.x == Approx(0.5 * (m.ambient + m.diffuse) + m.specular));
  CHECK(lit.y == Approx(0.25 * (m.ambient + m.diffuse) + m.specular));
  // A light behind the surface or a shadowed one adds nothing; AO scales the ambient term.
  const Vec3 dark = blinnPhong(n, n, color, {LightSample{{0, 0, -1}, {1, 1, 1}, 1.0}, LightSample{n, {1, 1, 1}, 0.0}},
                               0.5, m);
  CHECK(dark.z == Approx(1.0 * m.ambient * 0.5));
  // 60 degrees off the normal: cos = 1/2.
  const Vec3 l{std::sqrt(3.0) / 2, 0, 0.5};
  const Vec3 tilted = blinnPhong(n, n, {1, 1, 1}, {LightSample{l, {1, 1, 1}, 1.0}}, 0.0, m);
  const double halfway = normalize(l + n).z;
  CHECK(tilted.x == Approx(m.diffuse * 0.5 + m.specular * std::pow(halfway, m.shininess)));
}

TEST_CASE("The highlight's power: std::pow to the products' rounding, std::pow itself otherwise", "[shading]") {
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  int whole = 0;
  for (int exponent = 0; exponent <= 1024; ++exponent) {
    for (int k = 0; k < 20; ++k) {
      const double x = k == 0 ? 1.0 : k == 1 ? 0.0 : unit(rng);
      const double want = std::pow(x, double(exponent)), got = specularPower(x, double(exponent));
      INFO(x << "^" << exponent);
      // exponent - 1 roundings of the products, and pow's own half ulp or so.
      REQUIRE(std::abs(got - want) <= (exponent + 2) * 0x1p-53 * want + 1e-300);
      ++whole;
    }
  }
  CHECK(whole > 20000);
  CHECK(specularPower(0.7, 0.0) == 1.0);
  CHECK(specularPower(0.0, 0.0) == 1.0);  // as std::pow
  // Fractional, negative or huge exponents go to std::pow unchanged.
  for (double e : {0.5, 47.5, -2.0, 1025.0, 1e6})
    CHECK(specularPower(0.8, e) == std::pow(0.8, e));
  CHECK(std::isnan(specularPower(NAN, 48.0)));
}

TEST_CASE("Cosine hemisphere directions lie around the normal with mean cos 2/3", "[shading]") {
  const Vec3 n = normalize(Vec3{0.3, -0.8, 0.5});
  double sumCos = 0;
  const int k = 64;
  for (int i = 0; i < k; ++i)
    for (int j = 0; j < k; ++j) {
      const Vec3 d = cosineHemisphere(n, (i + 0.5) / k, (j + 0.5) / k);
      CHECK(length(d) == Approx(1.0));
      CHECK(dot(d, n) >= 0);
      sumCos += dot(d, n);
    }
  // E[cos] under the pdf cos/pi is (integral cos^2 dw)/pi = (2 pi/3)/pi = 2/3.
  CHECK(sumCos / (k * k) == Approx(2.0 / 3.0).margin(2e-3));
}

}  // namespace isospline::test
