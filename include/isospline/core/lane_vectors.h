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

}  // namespace isospline
