// Scene texts and comparisons shared by the scene parser's and the render overrides' tests.
#pragma once

#include <string>

#include "isospline/scene/scene_desc.h"
#include "isospline/scene/scene_io.h"

namespace isospline::test {

// A scene text with `extra` appended inside the top-level object.
inline std::string sceneWith(const std::string& extra) {
  std::string s = R"({"volume": {"generator": "sphere", "size": 16}, "surfaces": [{"iso": 0.1}])";
  if (!extra.empty()) s += ", " + extra;
  return s + "}";
}

inline bool sameScene(const SceneDesc& a, const SceneDesc& b) {
  return sceneToJson(a) == sceneToJson(b) && a.file == b.file && a.threads == b.threads;
}

}  // namespace isospline::test
