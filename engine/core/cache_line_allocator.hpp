#pragma once
// A std::allocator that starts every block on a 64-byte cache line. For arrays of 64-byte records
// read at random (the per-pair contact histories): with the default 16-byte alignment of large
// blocks each record straddles two lines, so every load costs two cache misses instead of one.
#include <cstddef>
#include <new>

namespace regocal {

inline constexpr std::size_t kCacheLine_bytes = 64;

template <class T>
struct CacheLineAllocator {
  using value_type = T;
  CacheLineAllocator() = default;
  template <class U>
  constexpr CacheLineAllocator(const CacheLineAllocator<U>&) noexcept {}
  T* allocate(std::size_t n) {
    return static_cast<T*>(::operator new(n * sizeof(T), std::align_val_t{kCacheLine_bytes}));
  }
  void deallocate(T* p, std::size_t) noexcept { ::operator delete(p, std::align_val_t{kCacheLine_bytes}); }
  template <class U>
  bool operator==(const CacheLineAllocator<U>&) const noexcept {
    return true;
  }
};

}  // namespace regocal
