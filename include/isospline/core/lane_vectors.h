// K vectors on the stack whose elements start unconstructed, each constructed (std::construct_at)
// as its lane is written: the per-packet and per-callback lane arrays of the ray tracer. A plain
// Vec3 array is zeroed first (Vec3's members have initialisers): a `rep stos` that perf showed
// as the hottest spot of the packet callback, and a fifth of the packet set-up. Read only the
// lanes written.
#pragma once

#include "isospline/core/math.h"

namespace isospline {

template <int K>
union LaneVectors {
  Vec3 v[K];
  LaneVectors() {}
};

// Lane `lane` of rays stored by component in rows of `stride` lanes: origin x, y, z, then
// direction x, y, z (TraceContext::laneRays, as Embree stores its packets).
inline Vec3 laneOrigin(const double* rays, unsigned lane, unsigned stride) {
  return {rays[lane], rays[stride + lane], rays[2 * stride + lane]};
}
inline Vec3 laneDirection(const double* rays, unsigned lane, unsigned stride) {
  return {rays[3 * stride + lane], rays[4 * stride + lane], rays[5 * stride + lane]};
}

}  // namespace isospline
