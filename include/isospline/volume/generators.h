// Analytic test fields with exact value and gradient (world coordinates), and their sampling into
// a Volume. Generators are positive inside (docs/conventions.md, "Inside and normals": inside is
// {f > iso}).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "isospline/core/math.h"
#include "isospline/volume/generator_options.h"
#include "isospline/volume/volume.h"

namespace isospline {

class AnalyticField {
 public:
  virtual ~AnalyticField() = default;
  virtual double value(const Vec3& p) const = 0;
  virtual Vec3 gradient(const Vec3& p) const = 0;
};

// Marschner & Lobb 1994 (docs/conventions.md, "Marschner-Lobb"): domain [-1,1]^3, iso 0.5,
// rho = (1 - sin(pi z/2) + alpha (1 + cos(2 pi fM cos(pi r/2)))) / (2 (1 + alpha)), r = |(x,y)|.
class MarschnerLobbField final : public AnalyticField {
 public:
  explicit MarschnerLobbField(double alpha = 0.25, double fM = 6.0) : alpha_(alpha), fM_(fM) {}
  double value(const Vec3& p) const override;
  Vec3 gradient(const Vec3& p) const override;

 private:
  double alpha_, fM_;
};

// R - |p - centre|; domain [-1,1]^3, default radius 0.6, iso 0.
class SphereField final : public AnalyticField {
 public:
  explicit SphereField(double radius = 0.6, Vec3 centre = {}) : radius_(radius), centre_(centre) {}
  double value(const Vec3& p) const override;
  Vec3 gradient(const Vec3& p) const override;

 private:
  double radius_;
  Vec3 centre_;
};

// tube - sqrt((sqrt(x^2+y^2) - ring)^2 + z^2), axis z; domain [-1,1]^3, ring 0.55, tube 0.25, iso 0.
class TorusField final : public AnalyticField {
 public:
  explicit TorusField(double ring = 0.55, double tube = 0.25) : ring_(ring), tube_(tube) {}
  double value(const Vec3& p) const override;
  Vec3 gradient(const Vec3& p) const override;

 private:
  double ring_, tube_;
};

std::unique_ptr<AnalyticField> makeAnalyticField(const GeneratorOptions& options);

// Samples the field on [-1,1]^3: origin (-1,-1,-1), spacing 2/(N-1), so world coordinates are
// the function's own arguments. Throws Error for an unknown kind or size < 2.
Volume generateVolume(const GeneratorOptions& options);

// Samples `field` with the geometry `like` already carries (dims, spacing, origin, direction):
// for tests of anisotropic and oblique grids.
void sampleInto(Volume& like, const AnalyticField& field);

}  // namespace isospline
