// Large scratch arrays whose pages are mapped up front, in huge pages where the kernel gives them.
// On the virtual machines this project runs on a page fault costs 5-45 us (paravirtualized
// interrupts): first-touch faults were a fifth of a 64^3 shortest-path solve and about a third of
// a warm dragon @256 bake (issue 16). map_pages asks for transparent huge pages (MADV_HUGEPAGE:
// one fault per 2 MiB where THP is "madvise" or "always") and then maps every page in one call
// (MADV_POPULATE_WRITE, Linux 5.14; older kernels fault on first touch, nothing else changes).
// Small requests use operator new.
#pragma once

#include <sys/mman.h>

#include <cstddef>
#include <cstdint>
#include <new>
#include <vector>

#ifndef MADV_POPULATE_WRITE
#define MADV_POPULATE_WRITE 23  // Linux 5.14 uapi value; an older kernel answers EINVAL, which is ignored
#endif

namespace lucent {

// Bytes rounded up to whole 2 MiB huge pages, the size map_pages maps.
inline std::size_t mapped_size(std::size_t bytes) {
  constexpr std::size_t kHuge = std::size_t(2) << 20;
  return (bytes + kHuge - 1) / kHuge * kHuge;
}

// Anonymous zeroed memory of mapped_size(bytes), its pages mapped; nullptr when the system refuses.
inline void* map_pages(std::size_t bytes) {
  const std::size_t size = mapped_size(bytes);
  void* p = mmap(nullptr, size, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (p == MAP_FAILED) return nullptr;
#ifdef MADV_HUGEPAGE
  madvise(p, size, MADV_HUGEPAGE);  // advice only: refused where THP is off
#endif
  madvise(p, size, MADV_POPULATE_WRITE);
  return p;
}

inline void unmap_pages(void* p, std::size_t bytes) {
  if (p) munmap(p, mapped_size(bytes));
}

// For a std::vector about to be filled (assign): its storage reserved, and the whole 2 MiB pages
// inside it advised as huge, so the fill faults once per 2 MiB instead of once per 4 KiB. The type
// stays a plain std::vector (public structs such as SolidGrid hold them).
template <class T>
void reserve_huge(std::vector<T>& v, std::size_t n) {
  v.reserve(n);
#ifdef MADV_HUGEPAGE
  constexpr std::uintptr_t kHuge = std::uintptr_t(2) << 20;
  const auto begin = reinterpret_cast<std::uintptr_t>(v.data());
  const std::uintptr_t lo = (begin + kHuge - 1) / kHuge * kHuge, hi = (begin + n * sizeof(T)) / kHuge * kHuge;
  if (hi > lo) madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_HUGEPAGE);  // advice only
#endif
}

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
    void* p = map_pages(bytes);
    if (!p) throw std::bad_alloc();
    return static_cast<T*>(p);
  }
  void deallocate(T* p, std::size_t n) {
    const std::size_t bytes = n * sizeof(T);
    if (bytes < kMapAbove)
      ::operator delete(p);
    else
      unmap_pages(p, bytes);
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
