// The partial scenes of `POST /api/scene`: how a patch merges into the effective scene JSON
// (sceneToJson). The result is checked by parseScene like a scene file; this only merges.
#pragma once

#include <nlohmann/json.hpp>

namespace isospline::view {

// Merges `patch` (an object: any subset of the scene keys) into `scene` (an effective scene):
//  - objects merge key by key, recursively; a null value removes the key (its default returns);
//  - an object whose "type" the patch changes (camera, a light) is replaced, not merged, since the
//    keys of one variant are unknown in another;
//  - `surfaces` merges element by element by index (each element key by key); a longer list adds
//    surfaces, a null element removes that surface;
//  - any other array and every scalar replaces the old value.
// Throws isospline::Error("request: /pointer", why) when `patch` is not an object or a
// surfaces element is neither an object nor null.
nlohmann::json mergeScenePatch(const nlohmann::json& scene, const nlohmann::json& patch);

}  // namespace isospline::view
