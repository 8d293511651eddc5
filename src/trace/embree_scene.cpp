#include "isospline/trace/embree_scene.h"

#include <xmmintrin.h>

#include "isospline/core/error.h"

namespace isospline {

namespace {
const char* errorName(RTCError code) {
  switch (code) {
    case RTC_ERROR_NONE: return "no error";
    case RTC_ERROR_UNKNOWN: return "unknown error";
    case RTC_ERROR_INVALID_ARGUMENT: return "invalid argument";
    case RTC_ERROR_INVALID_OPERATION: return "invalid operation";
    case RTC_ERROR_OUT_OF_MEMORY: return "out of memory";
    case RTC_ERROR_UNSUPPORTED_CPU: return "unsupported CPU";
    case RTC_ERROR_CANCELLED: return "cancelled";
  }
  return "error";
}
}  // namespace

EmbreeDevice::EmbreeDevice(const char* config) {
  device_ = rtcNewDevice(config);
  if (!device_) {
    const RTCError code = rtcGetDeviceError(nullptr);
    if (code == RTC_ERROR_OUT_OF_MEMORY) throw Error("embree", "out of memory creating the ray-tracing device");
    throw Error("embree", std::string("cannot create a device: ") + errorName(code));
  }
  rtcSetDeviceErrorFunction(device_, &EmbreeDevice::onError, this);
  rtcSetDeviceMemoryMonitorFunction(device_, &EmbreeDevice::onMemory, this);
}

EmbreeDevice::~EmbreeDevice() {
  if (device_) rtcReleaseDevice(device_);
}

void EmbreeDevice::onError(void* self, RTCError code, const char* message) {
  auto* device = static_cast<EmbreeDevice*>(self);
  std::lock_guard lock(device->errorMutex_);
  if (device->firstError_.empty()) device->firstErrorCode_ = code;
  if (device->firstError_.empty())
    device->firstError_ = message && std::string(message) != errorName(code)
                              ? std::string(errorName(code)) + ": " + message
                              : std::string(errorName(code));
}

bool EmbreeDevice::onMemory(void* self, ssize_t bytes, bool /*post*/) {
  static_cast<EmbreeDevice*>(self)->allocated_.fetch_add(bytes, std::memory_order_relaxed);
  return true;  // never refuse: the limit is the machine's, not ours
}

void EmbreeDevice::check(const std::string& during) const {
  std::string message;
  RTCError code = RTC_ERROR_NONE;
  {
    std::lock_guard lock(errorMutex_);
    message.swap(firstError_);
    std::swap(code, firstErrorCode_);
  }
  if (code == RTC_ERROR_OUT_OF_MEMORY) throw Error("embree", "out of memory " + during);
  if (!message.empty()) throw Error("embree", during + ": " + message);
}

EmbreeScene::EmbreeScene(const EmbreeDevice& device, RTCSceneFlags flags) {
  scene_ = rtcNewScene(device.get());
  device.check("creating a scene");
  rtcSetSceneFlags(scene_, flags);
}

void EmbreeScene::reset() {
  if (scene_) rtcReleaseScene(scene_);
  scene_ = nullptr;
}

ScopedFlushDenormals::ScopedFlushDenormals() : saved_(_mm_getcsr()) {
  // FTZ (bit 15) and DAZ (bit 6): Embree's traversal assumes them and denormal arithmetic is slow.
  _mm_setcsr(saved_ | 0x8040u);
}

ScopedFlushDenormals::~ScopedFlushDenormals() { _mm_setcsr(saved_); }

}  // namespace isospline
