// Memory for large arrays that init writes once: 2 MB aligned and advised as transparent huge
// pages (one page fault per 2 MB where the system allows it, instead of one per 4 KB: a fault
// cost 12 us on the benchmark machine, a second for a 500 MB plan). Small sizes come from
// operator new.
#ifndef IFPM_CORE_LARGE_MEMORY_HPP
#define IFPM_CORE_LARGE_MEMORY_HPP

#include <cstddef>

namespace ifpm {

// `bytes` aligned to 64 bytes; huge-page advised from 2 MB on where the system has mmap and
// MADV_HUGEPAGE. Throws std::bad_alloc. free_large must be given the same size.
void *allocate_large(std::size_t bytes);
void free_large(void *p, std::size_t bytes);

// A std allocator on allocate_large, for the large temporary vectors of init.
template <class T>
struct large_allocator {
  using value_type = T;
  large_allocator() = default;
  template <class U>
  large_allocator(const large_allocator<U> &) noexcept {}
  T *allocate(std::size_t n) { return static_cast<T *>(allocate_large(n * sizeof(T))); }
  void deallocate(T *p, std::size_t n) noexcept { free_large(p, n * sizeof(T)); }
  template <class U>
  bool operator==(const large_allocator<U> &) const noexcept {
    return true;
  }
  template <class U>
  bool operator!=(const large_allocator<U> &) const noexcept {
    return false;
  }
};

}  // namespace ifpm

#endif
