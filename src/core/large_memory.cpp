#include "core/large_memory.hpp"

#include <cstdint>
#include <new>

#if defined(__has_include)
#if __has_include(<sys/mman.h>)
#include <sys/mman.h>
#define IFPM_HAVE_MMAP 1
#endif
#endif

namespace ifpm {
namespace {

constexpr std::size_t huge_page = std::size_t{2} << 20;
constexpr std::size_t alignment = 64;

std::size_t round_up(std::size_t bytes, std::size_t to) {
  return (bytes + to - 1) / to * to;
}

}  // namespace

void *allocate_large(std::size_t bytes) {
#ifdef IFPM_HAVE_MMAP
  if (bytes >= huge_page) {
    // Map one huge page more than asked and trim both ends to a 2 MB boundary: the kernel can
    // then back every 2 MB of the range with one huge page.
    const std::size_t size = round_up(bytes, huge_page), mapped = size + huge_page;
    void *raw = mmap(nullptr, mapped, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (raw == MAP_FAILED) throw std::bad_alloc();
    char *start = static_cast<char *>(raw);
    char *aligned = reinterpret_cast<char *>(round_up(reinterpret_cast<std::uintptr_t>(start), huge_page));
    if (aligned > start) munmap(start, static_cast<std::size_t>(aligned - start));
    char *end = aligned + size, *mapped_end = start + mapped;
    if (mapped_end > end) munmap(end, static_cast<std::size_t>(mapped_end - end));
#ifdef MADV_HUGEPAGE
    madvise(aligned, size, MADV_HUGEPAGE);  // advice only: ignored where THP is off
#endif
    return aligned;
  }
#endif
  return ::operator new(bytes, std::align_val_t(alignment));
}

void free_large(void *p, std::size_t bytes) {
  if (p == nullptr) return;
#ifdef IFPM_HAVE_MMAP
  if (bytes >= huge_page) {
    munmap(p, round_up(bytes, huge_page));
    return;
  }
#endif
  ::operator delete(p, std::align_val_t(alignment));
}

}  // namespace ifpm
