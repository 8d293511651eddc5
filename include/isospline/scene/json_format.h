// JSON text for people: indented, with any array or object that fits in a short line kept on one
// line (`"eye": [0, -4, 1]`). What --print-scene and --stats print.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

namespace isospline {

std::string formatJson(const nlohmann::json& j);

}  // namespace isospline
