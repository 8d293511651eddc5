// Two-phase hits (Mitsuba's preliminary intersection, Tungsten's IntersectionTemporary): the Embree
// callbacks store only what the traversal needs to pick the closest hit; the surface point, the
// normal and the secondary-ray epsilon are computed once, for the accepted hit (surface.h).
#pragma once

#include <array>
#include <cstdint>
#include <limits>

#include "isospline/core/math.h"

namespace isospline {

inline constexpr unsigned kInvalidId = ~0u;
// PreliminaryHit::instId of a hit found by the reference traversals (accel dda | march), which
// report the cell directly; geomId is then the surface index.
inline constexpr unsigned kGridTraversalId = ~0u - 1;

// A world-space ray o + t d, |d| = 1, t a world distance.
struct Ray {
  Vec3 origin;
  Vec3 direction;
};

// What the traversal returns: t, which geometry and primitive, and the instance it was reached
// through (kInvalidId for world-space geometry such as meshes). u, v are Embree's barycentrics for
// triangles and unused for the implicit cells.
struct PreliminaryHit {
  double t = std::numeric_limits<double>::infinity();
  unsigned geomId = kInvalidId;
  unsigned primId = kInvalidId;
  unsigned instId = kInvalidId;
  float u = 0, v = 0;
  std::array<int64_t, 3> cell{-1, -1, -1};  // reference traversals only
  bool valid() const { return geomId != kInvalidId; }
};

// The accepted hit, ready for shading.
struct SurfaceHit {
  double t = std::numeric_limits<double>::infinity();
  Vec3 position;       // world
  Vec3 normal;         // world, unit, outward (towards decreasing values) then turned to face the ray
  double epsilon = 0;  // offset for secondary rays leaving this point (world units)
  int surface = -1;    // index into the scene's surfaces
  std::array<int32_t, 3> cell{-1, -1, -1};  // the hit cell (implicit surfaces), -1 for meshes
};

}  // namespace isospline
