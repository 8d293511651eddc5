// Numbers in option text ("500,1150", "640x480", "0.3:0.7:5"): the one parser of each, without
// messages, so that every caller words its own error (naming its option) around the same rules.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace isospline {

// The parts of `text` between the separators ("a,,b" -> a, "", b; "" -> one empty part).
std::vector<std::string> split(std::string_view text, char separator);

// A whole string as one finite number: strtod after trimming spaces and tabs, refusing "", "1x",
// "nan", "inf" and values out of double's range.
std::optional<double> parseNumber(std::string_view text);

// A whole string as a base-10 integer that fits int64 (no spaces, no sign-less garbage).
std::optional<int64_t> parseInteger(std::string_view text);

// Separated finite numbers, at least one ("500,1150", "1, 2"); nullopt when any part is not one.
std::optional<std::vector<double>> parseNumbers(std::string_view text, char separator = ',');

}  // namespace isospline
