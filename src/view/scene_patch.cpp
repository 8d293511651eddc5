#include "scene_patch.h"

#include <algorithm>
#include <string>

#include "isospline/core/error.h"

namespace isospline::view {

namespace {

using nlohmann::json;

void mergeObject(json& target, const json& patch, const std::string& pointer);

void mergeValue(json& target, const json& patch, const std::string& pointer) {
  if (patch.is_object() && target.is_object()) {
    const bool typeChanges = patch.contains("type") && target.value("type", json()) != patch["type"];
    if (typeChanges) {
      target = json::object();  // a different variant: none of the old keys apply
    }
    mergeObject(target, patch, pointer);
    return;
  }
  if (patch.is_object()) {
    target = json::object();
    mergeObject(target, patch, pointer);
    return;
  }
  target = patch;
}

void mergeSurfaces(json& target, const json& patch, const std::string& pointer) {
  if (!patch.is_array() || !target.is_array()) {
    target = patch;  // not a list: parseScene names the mistake
    return;
  }
  json merged = json::array();
  for (std::size_t i = 0; i < std::max(target.size(), patch.size()); ++i) {
    const std::string at = pointer + "/" + std::to_string(i);
    if (i >= patch.size()) {
      merged.push_back(target[i]);
      continue;
    }
    const json& element = patch[i];
    if (element.is_null()) continue;  // removes surface i
    if (!element.is_object()) throw Error("request: " + at, "must be an object (a surface) or null (remove it)");
    json surface = i < target.size() ? target[i] : json::object();
    mergeValue(surface, element, at);
    merged.push_back(std::move(surface));
  }
  target = std::move(merged);
}

void mergeObject(json& target, const json& patch, const std::string& pointer) {
  for (auto it = patch.begin(); it != patch.end(); ++it) {
    const std::string at = pointer + "/" + it.key();
    if (it->is_null()) {
      target.erase(it.key());
    } else if (pointer.empty() && it.key() == "surfaces") {
      mergeSurfaces(target["surfaces"], *it, at);
    } else if (target.contains(it.key())) {
      mergeValue(target[it.key()], *it, at);
    } else {
      target[it.key()] = *it;
    }
  }
}

}  // namespace

nlohmann::json mergeScenePatch(const nlohmann::json& scene, const nlohmann::json& patch) {
  if (!patch.is_object()) throw Error("request: /", "must be a JSON object (a partial scene)");
  json merged = scene;
  mergeObject(merged, patch, "");
  return merged;
}

}  // namespace isospline::view
