// How much work Embree spends on the bounding volume hierarchy of the cell primitives: a trade
// between the time to the first image (build) and the time of every later frame (traversal).
// The scene key `bvh_quality` (docs/scenes.md) and `--bvh-quality` choose it.
#pragma once

#include <array>

#include "isospline/core/names.h"

namespace isospline {

// Embree 3's RTC_BUILD_QUALITY_LOW / MEDIUM / HIGH (rtcSetSceneBuildQuality). Hits do not depend
// on it: every candidate cell is a primitive whatever the tree, so images are identical.
enum class BvhQuality { Low, Medium, High };

inline constexpr std::array<NamedValue<BvhQuality>, 3> kBvhQualityNames{{
    {"low", BvhQuality::Low},
    {"medium", BvhQuality::Medium},
    {"high", BvhQuality::High},
}};

}  // namespace isospline
