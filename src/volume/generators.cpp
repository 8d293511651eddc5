#include "isospline/volume/generators.h"

#include <cmath>
#include <numbers>
#include <random>

#include <fmt/core.h>
#include <tbb/parallel_for.h>

#include "isospline/core/error.h"
#include "isospline/volume/volume_io.h"

namespace isospline {

namespace {
constexpr double kPi = std::numbers::pi;
}

// rho(x,y,z) = (1 - sin(pi z/2) + alpha (1 + rho_r(r))) / (2 (1 + alpha)),
// rho_r(r) = cos(2 pi fM cos(pi r/2)), r = sqrt(x^2 + y^2)  (Marschner & Lobb 1994;
// docs/conventions.md, "Marschner-Lobb").
double MarschnerLobbField::value(const Vec3& p) const {
  const double r = std::sqrt(p.x * p.x + p.y * p.y);
  const double rhoR = std::cos(2 * kPi * fM_ * std::cos(kPi * r / 2));
  return (1 - std::sin(kPi * p.z / 2) + alpha_ * (1 + rhoR)) / (2 * (1 + alpha_));
}

// d rho/dz = -(pi/2) cos(pi z/2) / (2 (1+alpha));
// d rho_r/dr = sin(2 pi fM cos(pi r/2)) * 2 pi fM * sin(pi r/2) * pi/2, and dr/dx = x/r, so
// d rho/dx = alpha * sin(2 pi fM cos(pi r/2)) * pi^2 fM * (sin(pi r/2)/r) * x / (2 (1+alpha)).
// sin(pi r/2)/r -> pi/2 as r -> 0: the gradient is smooth on the z axis.
Vec3 MarschnerLobbField::gradient(const Vec3& p) const {
  const double r = std::sqrt(p.x * p.x + p.y * p.y);
  const double h = kPi * r / 2;
  // sin(h)/r = (pi/2) sin(h)/h; a two-term Taylor series below 1e-4 avoids 0/0.
  const double sinOverR = h < 1e-4 ? (kPi / 2) * (1 - h * h / 6) : std::sin(h) / r;
  const double radial = alpha_ * std::sin(2 * kPi * fM_ * std::cos(h)) * kPi * kPi * fM_ * sinOverR;
  const double norm = 2 * (1 + alpha_);
  return {radial * p.x / norm, radial * p.y / norm, -(kPi / 2) * std::cos(kPi * p.z / 2) / norm};
}

double SphereField::value(const Vec3& p) const { return radius_ - length(p - centre_); }

// grad (R - |p - c|) = -(p - c)/|p - c|; 0 at the centre (a subgradient).
Vec3 SphereField::gradient(const Vec3& p) const { return -normalize(p - centre_); }

double TorusField::value(const Vec3& p) const {
  const double q = std::sqrt(p.x * p.x + p.y * p.y) - ring_;
  return tube_ - std::sqrt(q * q + p.z * p.z);
}

// With q = sqrt(x^2+y^2), d = sqrt((q - ring)^2 + z^2):
// grad = -((q - ring)/d * (x/q, y/q), z/d). Degenerate on the axis (q = 0) and the core circle
// (d = 0), where 0 is returned for the undefined parts.
Vec3 TorusField::gradient(const Vec3& p) const {
  const double q = std::sqrt(p.x * p.x + p.y * p.y);
  const double dq = q - ring_;
  const double d = std::sqrt(dq * dq + p.z * p.z);
  if (d == 0) return {0, 0, 0};
  const double radial = q > 0 ? -dq / (d * q) : 0.0;
  return {radial * p.x, radial * p.y, -p.z / d};
}

std::unique_ptr<AnalyticField> makeAnalyticField(const GeneratorOptions& options) {
  if (options.kind == "marschner-lobb") {
    if (!std::isfinite(options.alpha) || options.alpha <= -1 || !std::isfinite(options.fM))
      throw Error("--alpha/--fm", "need finite values with alpha > -1");
    return std::make_unique<MarschnerLobbField>(options.alpha, options.fM);
  }
  if (options.kind == "sphere") {
    if (!std::isfinite(options.radius) || options.radius <= 0)
      throw Error("--radius", "must be a positive number");
    return std::make_unique<SphereField>(options.radius);
  }
  if (options.kind == "torus") {
    if (!(options.ring > 0 && options.tube > 0 && std::isfinite(options.ring) && std::isfinite(options.tube)))
      throw Error("--ring/--tube", "must be positive numbers");
    return std::make_unique<TorusField>(options.ring, options.tube);
  }
  throw Error(options.kind, "unknown generator (marschner-lobb, sphere, torus)");
}

void sampleInto(Volume& like, const AnalyticField& field) {
  const int64_t n = checkedVoxelCount(like.dims, sizeof(float), like.source.empty() ? "volume" : like.source);
  if (static_cast<int64_t>(like.samples.size()) != n) like.samples.assign(static_cast<std::size_t>(n), 0.0f);
  const Affine worldFromIndex = like.worldFromIndex();
  tbb::parallel_for(int64_t{0}, like.dims[2], [&](int64_t k) {
    for (int64_t j = 0; j < like.dims[1]; ++j)
      for (int64_t i = 0; i < like.dims[0]; ++i) {
        const Vec3 p = worldFromIndex.point({double(i), double(j), double(k)});
        like.at(i, j, k) = static_cast<float>(field.value(p));
      }
  });
}

Volume generateVolume(const GeneratorOptions& options) {
  if (options.size < 2) throw Error("--size", "must be at least 2, got " + std::to_string(options.size));
  if (!std::isfinite(options.noise) || options.noise < 0)
    throw Error("--noise", "must be a non-negative number");
  const auto field = makeAnalyticField(options);
  Volume volume;
  volume.source = options.kind;
  volume.format = "generated";
  volume.sourceType = VoxelType::Float32;
  volume.allocate({options.size, options.size, options.size}, "--size");
  // Sample i at -1 + 2 i/(N-1): world coordinates are the function's own arguments.
  const double h = 2.0 / double(options.size - 1);
  volume.spacing = {h, h, h};
  volume.origin = {-1, -1, -1};
  volume.direction = Mat3::identity();
  sampleInto(volume, *field);
  if (options.noise > 0) {
    // Sequential so that a seed gives the same volume whatever the thread count.
    std::mt19937_64 rng(options.seed);
    std::normal_distribution<double> gauss(0.0, options.noise);
    for (float& s : volume.samples) s = static_cast<float>(s + gauss(rng));
    // A sigma near float's range (1e308) gives Inf samples: an error, not a volume of Inf.
    const int64_t bad = countNonfinite(volume);
    if (bad > 0)
      throw Error("--noise", std::to_string(bad) + " samples overflow float32 with sigma " + fmt::format("{:g}", options.noise) +
                                 "; use a smaller noise");
  }
  return volume;
}

}  // namespace isospline
