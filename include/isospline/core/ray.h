// A world-space ray (docs/conventions.md, "Coordinates"): o + t d with |d| = 1, so t is a world
// distance. Transformed affinely to index space without renormalising d, t is preserved.
#pragma once

#include "isospline/core/math.h"

namespace isospline {

struct Ray {
  Vec3 origin;
  Vec3 direction;
};

}  // namespace isospline
