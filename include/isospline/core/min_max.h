// The smallest and largest value of a float array, in parallel.
#pragma once

#include <span>
#include <utility>

namespace isospline {

// {min, max} of `values` over parallel blocks of a branch-free loop (it vectorises: the ternaries
// are minps/maxps). A NaN never wins a comparison, so NaNs are passed over; empty or all-NaN
// input gives {+inf, -inf}.
std::pair<float, float> parallelMinMax(std::span<const float> values);

}  // namespace isospline
