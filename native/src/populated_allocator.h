// An allocator for large scratch arrays that maps their pages in one system call (MAP_POPULATE)
// instead of taking one page fault per 4 KiB page on first touch. On the virtual machines this
// project runs on, a fault costs microseconds (paravirtualized interrupts), which made first-touch
// faults a fifth of a 64^3 shortest-path solve. Small requests use operator new.
#pragma once

#include <sys/mman.h>

#include <cstddef>
#include <new>

namespace lucent {

template <class T>
struct PopulatedAllocator {
  using value_type = T;
  static constexpr std::size_t kMapAbove = std::size_t(1) << 20;  // bytes

  PopulatedAllocator() = default;
  template <class U>
  PopulatedAllocator(const PopulatedAllocator<U>&) {}

  T* allocate(std::size_t n) {
    const std::size_t bytes = n * sizeof(T);
    if (bytes < kMapAbove) return static_cast<T*>(::operator new(bytes));
    void* p = mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS | MAP_POPULATE, -1, 0);
    if (p == MAP_FAILED) throw std::bad_alloc();
    return static_cast<T*>(p);
  }
  void deallocate(T* p, std::size_t n) {
    const std::size_t bytes = n * sizeof(T);
    if (bytes < kMapAbove)
      ::operator delete(p);
    else
      munmap(p, bytes);
  }
  template <class U>
  bool operator==(const PopulatedAllocator<U>&) const {
    return true;
  }
  template <class U>
  bool operator!=(const PopulatedAllocator<U>&) const {
    return false;
  }
};

}  // namespace lucent
