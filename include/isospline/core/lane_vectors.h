// K vectors on the stack whose elements start unconstructed, each constructed (std::construct_at)
// as its lane is written: the per-packet and per-callback lane arrays of the ray tracer. A plain
// Vec3 array is zeroed first (Vec3's members have initialisers): a `rep stos` that perf showed
// as the hottest spot of the packet callback, and a fifth of the packet set-up. Read only the
// lanes written.
#pragma once

#include <bit>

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

// The answer mask of a test over the lanes set in a 16-lane mask, by halves: eightLanes(first,
// eight) for each half with a lane set (first = 0 or 8, eight = its 8 bits: one AVX-512 vector of
// doubles) gives the half's 8 answer bits.
// Both always inline: instantiated with a caller's lambda, they would otherwise keep the target of
// this header's code (the baseline) in the AVX2 and AVX-512 kernels (core/cpu_features.h,
// KernelTarget), and the lambda, compiled for that target, could not be inlined into them.
template <class EightLanes>
[[gnu::always_inline]] inline unsigned byHalves(unsigned lanes, EightLanes eightLanes) {
  unsigned answers = 0;
  for (unsigned first = 0; first < 16; first += 8)
    if (const unsigned eight = lanes >> first & 0xffu) answers |= eightLanes(first, eight) << first;
  return answers;
}
// The same lane by lane: oneLane(lane) for each lane set, in increasing order, gives its bit.
template <class OneLane>
[[gnu::always_inline]] inline unsigned byLane(unsigned lanes, OneLane oneLane) {
  unsigned answers = 0;
  for (unsigned rest = lanes; rest != 0; rest &= rest - 1) {
    const unsigned lane = unsigned(std::countr_zero(rest));
    answers |= unsigned(bool(oneLane(lane))) << lane;
  }
  return answers;
}

}  // namespace isospline
