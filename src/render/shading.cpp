#include "isospline/render/shading.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace isospline {

Vec3 directionToLight(const LightDesc& light, const Vec3& rayDirection) {
  if (light.type == LightType::Headlight) return -rayDirection;
  return normalize(-light.direction);
}

double specularPower(double x, double exponent) {
  if (!(exponent >= 0 && exponent <= 1024 && exponent == std::trunc(exponent))) return std::pow(x, exponent);
  double result = 1, square = x;
  for (auto e = unsigned(exponent); e != 0; e >>= 1) {
    if (e & 1) result *= square;
    square *= square;
  }
  return result;
}

Vec3 blinnPhong(const Vec3& normal, const Vec3& toViewer, const Vec3& color, const std::vector<LightSample>& lights,
                double ambientOcclusion, const Material& material) {
  Vec3 result = color * (material.ambient * ambientOcclusion);
  for (const LightSample& light : lights) {
    const double cosine = dot(normal, light.toLight);
    if (cosine <= 0 || light.visibility <= 0) continue;
    const Vec3 halfway = normalize(light.toLight + toViewer);
    const double specular = specularPower(std::max(0.0, dot(normal, halfway)), material.shininess);
    const Vec3 reflected = color * (material.diffuse * cosine) + Vec3{1, 1, 1} * (material.specular * specular);
    result += hadamard(reflected, light.radiance) * light.visibility;
  }
  return result;
}

Vec3 cosineHemisphere(const Vec3& normal, double u1, double u2) {
  // Malley's method: uniform on the unit disc, lifted to the hemisphere.
  const double r = std::sqrt(u1), phi = 2.0 * std::numbers::pi * u2;
  const double x = r * std::cos(phi), y = r * std::sin(phi), z = std::sqrt(std::max(0.0, 1.0 - u1));
  // An orthonormal basis around the normal (Duff et al. 2017, branchless).
  const double sign = std::copysign(1.0, normal.z);
  const double a = -1.0 / (sign + normal.z), b = normal.x * normal.y * a;
  const Vec3 t{1.0 + sign * normal.x * normal.x * a, sign * b, -sign * normal.x};
  const Vec3 s{b, sign + normal.y * normal.y * a, -normal.y};
  return normalize(t * x + s * y + normal * z);
}

}  // namespace isospline
