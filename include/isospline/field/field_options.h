// The choices that configure a SplineField (reconstruction, boundary rule, normal estimator) and
// their spellings, apart from the field itself so that plain-data descriptions (scene_desc.h)
// and option parsers name them without the field's code.
#pragma once

#include <array>
#include <optional>
#include <string_view>

#include "isospline/core/names.h"

namespace isospline {

enum class Reconstruction { BSplineApprox, BSplineInterp, Trilinear };
enum class Boundary { Mirror, Periodic };
enum class NormalMode { Analytic, Icd, Cd };

// In the order docs/scenes.md lists them; "must be one of ..." messages list them in this order.
inline constexpr std::array<NamedValue<Reconstruction>, 3> kReconstructionNames{{
    {"bspline-approx", Reconstruction::BSplineApprox},
    {"bspline-interp", Reconstruction::BSplineInterp},
    {"trilinear", Reconstruction::Trilinear},
}};
inline constexpr std::array<NamedValue<Boundary>, 2> kBoundaryNames{{
    {"mirror", Boundary::Mirror},
    {"periodic", Boundary::Periodic},
}};
inline constexpr std::array<NamedValue<NormalMode>, 3> kNormalModeNames{{
    {"analytic", NormalMode::Analytic},
    {"icd", NormalMode::Icd},
    {"cd", NormalMode::Cd},
}};

// Lookups in the tables above (core/names.h).
inline std::string_view reconstructionName(Reconstruction r) { return nameOf(kReconstructionNames, r); }
inline std::optional<Reconstruction> parseReconstruction(std::string_view name) {
  return valueOf(kReconstructionNames, name);
}
inline std::string_view boundaryName(Boundary b) { return nameOf(kBoundaryNames, b); }
inline std::optional<Boundary> parseBoundary(std::string_view name) { return valueOf(kBoundaryNames, name); }
inline std::string_view normalModeName(NormalMode n) { return nameOf(kNormalModeNames, n); }
inline std::optional<NormalMode> parseNormalMode(std::string_view name) { return valueOf(kNormalModeNames, name); }

}  // namespace isospline
