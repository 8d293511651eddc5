// A fixed-size array whose elements start uninitialised: for the large buffers (coefficients,
// per-cell ranges) that a parallel pass writes in full right after allocation. std::vector would
// zero them first, in one thread, touching every page before the pass that really fills them
// (a quarter of the setup time of a large CT); here each page is first touched by the worker that
// writes it. Trivial element types only.
#pragma once

#include <cstddef>
#include <memory>
#include <new>
#include <string>
#include <type_traits>

#include "isospline/core/error.h"

namespace isospline {

template <class T>
class UninitializedArray {
  static_assert(std::is_trivially_default_constructible_v<T> && std::is_trivially_destructible_v<T>);

 public:
  UninitializedArray() = default;
  // `what` names the buffer in the error when the allocation fails ("coefficients of head.nrrd").
  UninitializedArray(std::size_t size, const std::string& what) : size_(size) {
    try {
      data_.reset(new T[size]);  // default-initialised: no value is written
    } catch (const std::bad_alloc&) {
      throw Error(what, "out of memory allocating " + std::to_string(size * sizeof(T) >> 20) + " MiB");
    }
  }

  T* data() { return data_.get(); }
  const T* data() const { return data_.get(); }
  std::size_t size() const { return size_; }
  std::size_t bytes() const { return size_ * sizeof(T); }
  T& operator[](std::size_t i) { return data_[i]; }
  const T& operator[](std::size_t i) const { return data_[i]; }

 private:
  std::unique_ptr<T[]> data_;
  std::size_t size_ = 0;
};

}  // namespace isospline
