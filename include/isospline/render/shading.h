// Blinn-Phong shading: ambient + diffuse + specular per light, a headlight by default,
// directional lights, per-surface colour; shadows and ambient occlusion enter as visibility
// factors the renderer measures with rtcOccluded.
#pragma once

#include <vector>

#include "isospline/core/math.h"
#include "isospline/scene/scene_desc.h"

namespace isospline {

struct Material {
  double ambient = 0.12;   // of the surface colour, scaled by ambient occlusion
  double diffuse = 0.78;
  double specular = 0.25;  // white highlight
  double shininess = 48.0;
};

// A light as seen from one shading point: the unit direction towards the light, its radiance
// (colour x intensity) and the fraction that is not shadowed.
struct LightSample {
  Vec3 toLight;
  Vec3 radiance;
  double visibility = 1.0;
};

// The light's direction towards the light at a point: a headlight shines from the eye along the
// ray (towards the light = -rayDirection), a directional light travels along `direction`.
Vec3 directionToLight(const LightDesc& light, const Vec3& rayDirection);

// x^exponent for the highlight: by binary powering for whole exponents up to 1024 (the default 48
// takes 5 squarings and a product, where std::pow was 5% of a render's time), relative error
// below exponent * 2^-53 (Higham, "Accuracy and Stability of Numerical Algorithms", 3.1: the
// products' roundings add up, each squaring doubling the error so far); std::pow otherwise.
double specularPower(double x, double exponent);

// Linear RGB. `normal` faces the viewer, `toViewer` = -ray direction, `ambientOcclusion` in [0, 1].
Vec3 blinnPhong(const Vec3& normal, const Vec3& toViewer, const Vec3& color, const std::vector<LightSample>& lights,
                double ambientOcclusion, const Material& material = {});

// A cosine-weighted direction on the hemisphere around unit `normal` from two uniforms in [0, 1).
Vec3 cosineHemisphere(const Vec3& normal, double u1, double u2);

}  // namespace isospline
