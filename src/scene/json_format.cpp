// formatJson (json_format.h): nlohmann's dump() either puts everything on one line or every
// number of a vector on a line of its own; this keeps short arrays and objects inline.
#include "isospline/scene/json_format.h"

#include <cstddef>

namespace isospline {

using nlohmann::json;

namespace {

constexpr std::size_t kInlineWidth = 72;

// One-line form with a space after ',' and ':' (nlohmann's dump() has none).
std::string compactJson(const json& j) {
  if (j.is_array()) {
    std::string s = "[";
    for (std::size_t i = 0; i < j.size(); ++i) s += (i ? ", " : "") + compactJson(j[i]);
    return s + "]";
  }
  if (j.is_object()) {
    std::string s = "{";
    bool first = true;
    for (auto it = j.begin(); it != j.end(); ++it, first = false)
      s += (first ? "" : ", ") + json(it.key()).dump() + ": " + compactJson(it.value());
    return s + "}";
  }
  return j.dump();
}

void formatInto(std::string& out, const json& j, int depth) {
  std::string oneLine = compactJson(j);
  if (!j.is_structured() || j.empty() || oneLine.size() + 2 * static_cast<std::size_t>(depth) <= kInlineWidth) {
    out += oneLine;
    return;
  }
  // Appended piece by piece: GCC 12 warns (-Wrestrict, a false positive) on "\n" + std::string.
  const std::size_t pad = 2 * static_cast<std::size_t>(depth + 1);
  bool array = j.is_array();
  out += array ? "[\n" : "{\n";
  bool first = true;
  for (auto it = j.begin(); it != j.end(); ++it, first = false) {
    if (!first) out += ",\n";
    out.append(pad, ' ');
    if (!array) {
      out += json(it.key()).dump();
      out += ": ";
    }
    formatInto(out, it.value(), depth + 1);
  }
  out += '\n';
  out.append(pad - 2, ' ');
  out += array ? ']' : '}';
}

}  // namespace

std::string formatJson(const json& j) {
  std::string out;
  formatInto(out, j, 0);
  return out;
}

}  // namespace isospline
