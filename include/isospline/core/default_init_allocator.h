// An allocator whose value-less construct() default-initialises: std::vector<T, it>::resize(n)
// then leaves trivial elements unwritten, so a buffer that a parallel pass fills right away is
// not first zeroed in one thread (for float samples of a large CT, ~0.25 s and a full pass over
// memory). Construction with a value is unchanged (assign, push_back, resize(n, v) still write).
#pragma once

#include <memory>
#include <new>
#include <type_traits>
#include <utility>

namespace isospline {

template <class T, class Base = std::allocator<T>>
class DefaultInitAllocator : public Base {
  using Traits = std::allocator_traits<Base>;

 public:
  template <class U>
  struct rebind {
    using other = DefaultInitAllocator<U, typename Traits::template rebind_alloc<U>>;
  };
  using Base::Base;
  DefaultInitAllocator() = default;
  template <class U, class B>
  DefaultInitAllocator(const DefaultInitAllocator<U, B>& other) noexcept : Base(other) {}

  template <class U>
  void construct(U* p) noexcept(std::is_nothrow_default_constructible_v<U>) {
    ::new (static_cast<void*>(p)) U;  // default-initialised: no value for a trivial type
  }
  template <class U, class... Args>
  void construct(U* p, Args&&... args) {
    Traits::construct(static_cast<Base&>(*this), p, std::forward<Args>(args)...);
  }
};

}  // namespace isospline
