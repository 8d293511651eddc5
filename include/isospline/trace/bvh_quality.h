// How much work Embree spends on the bounding volume hierarchy of the cell primitives: a trade
// between the time to the first image (build) and the time of every later frame (traversal).
// The scene key `bvh_quality` (docs/scenes.md) and `--bvh-quality` choose it.
#pragma once

#include <array>

#include "isospline/core/names.h"

namespace isospline {

// Embree 3's RTC_BUILD_QUALITY_LOW / MEDIUM / HIGH (rtcSetSceneBuildQuality). Hits do not depend
// on it: every candidate cell is a primitive whatever the tree, so images are identical.
// Auto leaves the choice to the front end (RendererOptions::autoBvhQuality): one that renders a
// frame or two per build (the command line) wants the fastest build, one that renders many
// frames per build (a viewer orbiting) the fastest traversal.
enum class BvhQuality { Auto, Low, Medium, High };

inline constexpr std::array<NamedValue<BvhQuality>, 4> kBvhQualityNames{{
    {"auto", BvhQuality::Auto},
    {"low", BvhQuality::Low},
    {"medium", BvhQuality::Medium},
    {"high", BvhQuality::High},
}};

}  // namespace isospline
