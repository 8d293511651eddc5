#include "isospline/render/image_module.h"

#include <dlfcn.h>

#include <cstdlib>
#include <filesystem>
#include <mutex>

#include "isospline/core/error.h"

namespace isospline {
namespace {

struct LoadedModule {
  EncodeImageFunction* encode = nullptr;
  std::string failures;  // each place tried and why it failed, when none loaded
};

void tryLoad(const std::string& candidate, LoadedModule& module) {
  if (module.encode || candidate.empty()) return;
  // RTLD_LOCAL: OpenImageIO's symbols stay the module's own.
  void* handle = ::dlopen(candidate.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (!handle) {
    const std::string why = ::dlerror() ?: "not loaded";
    // dlerror() names the file it tried, usually first.
    module.failures += "\n  " + (why.starts_with(candidate) ? why : candidate + ": " + why);
    return;
  }
  void* entry = ::dlsym(handle, kImageModuleEntry);
  if (!entry) {
    module.failures += "\n  " + candidate + ": no " + kImageModuleEntry;
    ::dlclose(handle);
    return;
  }
  module.encode = reinterpret_cast<EncodeImageFunction*>(entry);  // kept loaded for the process
}

LoadedModule load() {
  LoadedModule module;
  // An explicit path is the only one tried: a wrong one fails rather than loading another copy.
  if (const char* override = std::getenv("ISOSPLINE_IMAGE_MODULE"); override && override[0]) {
    tryLoad(override, module);
    return module;
  }
  Dl_info self{};
  if (::dladdr(reinterpret_cast<void*>(&load), &self) && self.dli_fname && self.dli_fname[0]) {
    std::error_code ignored;
    const auto here = std::filesystem::canonical(self.dli_fname, ignored);
    if (!here.empty()) tryLoad((here.parent_path() / kImageModuleFile).string(), module);
  }
#ifdef ISOSPLINE_IMAGE_MODULE_BUILD_PATH
  tryLoad(ISOSPLINE_IMAGE_MODULE_BUILD_PATH, module);
#endif
  tryLoad(kImageModuleFile, module);
  return module;
}

}  // namespace

EncodeImageFunction& imageModuleEncoder(const std::string& path) {
  static const LoadedModule module = load();  // once, thread-safe
  if (!module.encode)
    throw Error(path, std::string("cannot load the image module ") + kImageModuleFile +
                          " (OpenImageIO's writer of formats other than PNG); tried:" + module.failures);
  return *module.encode;
}

}  // namespace isospline
