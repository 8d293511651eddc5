// libFuzzer target: the scene parser on arbitrary bytes. Whatever it accepts must survive the
// round trip through sceneToJson unchanged (the --print-scene promise) and print as JSON.
#include <cstddef>
#include <cstdint>
#include <string>

#include "isospline/core/error.h"
#include "isospline/scene/json_format.h"
#include "isospline/scene/scene_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const isospline::SceneDesc scene = isospline::parseScene(text, "/fuzz/scene.json");
    const nlohmann::json effective = isospline::sceneToJson(scene);
    const isospline::SceneDesc again = isospline::parseScene(isospline::formatJson(effective), "/fuzz/scene.json");
    if (isospline::sceneToJson(again) != effective) __builtin_trap();
  } catch (const isospline::Error&) {
    // Refusing malformed input is the expected outcome.
  }
  return 0;
}
