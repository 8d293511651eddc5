// RAII wrappers around Embree 3 devices and scenes: one error callback installed at device
// creation, a memory monitor that measures what the BVH builds allocate, and the FTZ/DAZ guard
// every thread that traces rays must hold (Embree's documented requirement).
#pragma once

#include <embree3/rtcore.h>

#include <atomic>
#include <cstdint>
#include <mutex>
#include <string>

namespace isospline {

class EmbreeDevice {
 public:
  // `config` is Embree's device configuration string (rtcNewDevice), e.g. "isa=avx2" to run
  // without the AVX-512 kernels (the tests' way to the 8-wide packet path on any CPU).
  explicit EmbreeDevice(const char* config = nullptr);
  ~EmbreeDevice();
  EmbreeDevice(const EmbreeDevice&) = delete;
  EmbreeDevice& operator=(const EmbreeDevice&) = delete;

  RTCDevice get() const { return device_; }
  // Bytes Embree currently holds (memory monitor callback: + on allocation, - on release).
  int64_t allocatedBytes() const { return allocated_.load(std::memory_order_relaxed); }
  // Throws Error("embree", <first message>) when the error callback fired since the last check.
  // The callback itself must not throw: it runs inside Embree's C code, maybe on a worker thread.
  void check(const std::string& during) const;

 private:
  static void onError(void* self, RTCError code, const char* message);
  static bool onMemory(void* self, ssize_t bytes, bool post);

  RTCDevice device_ = nullptr;
  std::atomic<int64_t> allocated_{0};
  mutable std::mutex errorMutex_;
  mutable std::string firstError_;
  mutable RTCError firstErrorCode_ = RTC_ERROR_NONE;
};

// Owns one RTCScene (released on destruction); move-only.
class EmbreeScene {
 public:
  EmbreeScene() = default;
  EmbreeScene(const EmbreeDevice& device, RTCSceneFlags flags);
  ~EmbreeScene() { reset(); }
  EmbreeScene(EmbreeScene&& o) noexcept : scene_(o.scene_) { o.scene_ = nullptr; }
  EmbreeScene& operator=(EmbreeScene&& o) noexcept {
    if (this != &o) {
      reset();
      scene_ = o.scene_;
      o.scene_ = nullptr;
    }
    return *this;
  }
  EmbreeScene(const EmbreeScene&) = delete;
  EmbreeScene& operator=(const EmbreeScene&) = delete;

  RTCScene get() const { return scene_; }
  explicit operator bool() const { return scene_ != nullptr; }
  void reset();

 private:
  RTCScene scene_ = nullptr;
};

// Sets flush-to-zero and denormals-are-zero for the current thread and restores the previous
// MXCSR on exit. Held by every tile task (TBB workers come and go, so per task, not per thread).
class ScopedFlushDenormals {
 public:
  ScopedFlushDenormals();
  ~ScopedFlushDenormals();
  ScopedFlushDenormals(const ScopedFlushDenormals&) = delete;
  ScopedFlushDenormals& operator=(const ScopedFlushDenormals&) = delete;

 private:
  unsigned saved_;
};

}  // namespace isospline
