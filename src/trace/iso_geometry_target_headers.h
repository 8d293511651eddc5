// Every header the cells' kernels use, for the files that compile them for one CPU target
// (iso_geometry_avx2.cpp, iso_geometry_avx512.cpp): each includes this first, then sets its
// `#pragma GCC target`, then the kernels (iso_geometry_kernels.h). Included before the pragma,
// these headers' inline functions and templates (the standard library's, Embree's, ours) stay
// compiled for the baseline, so the one copy of each that the link keeps is safe for every caller;
// only the kernels, which have internal linkage or are instantiated for that target alone, come
// under it (docs/architecture.md, "Code compiled once per CPU target").
#pragma once

#include <embree3/rtcore.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <memory>
#include <optional>
#include <utility>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

#include "isospline/core/bit_count.h"
#include "isospline/core/cpu_features.h"
#include "isospline/core/lane_vectors.h"
#include "isospline/field/bezier_patch.h"
#include "isospline/field/patch_cache.h"
#include "isospline/trace/float_reject.h"
#include "isospline/trace/iso_cell_shell.h"
#include "isospline/trace/iso_geometry.h"
#include "isospline/trace/root_find.h"
