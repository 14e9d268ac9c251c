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

// The pool open on this thread, if any.
thread_local LargeMemoryPool *current_pool = nullptr;

std::size_t round_up(std::size_t bytes, std::size_t to) {
  return (bytes + to - 1) / to * to;
}

// Buffers of one class are interchangeable: the same size rounded up (to 64 KB below 2 MB, to
// 2 MB from there on), the same source. Whether a buffer is mapped is decided by the size asked
// for, as free_large is given the same: a class below 2 MB may round up to 2 MB and stay
// operator new's.
bool is_mapped(std::size_t bytes) {
#ifdef IFPM_HAVE_MMAP
  return bytes >= huge_page;
#else
  (void)bytes;
  return false;
#endif
}

std::size_t size_class(std::size_t bytes) {
  return bytes >= huge_page ? round_up(bytes, huge_page) : round_up(bytes, LargeMemoryPool::pooled_bytes);
}

// `bytes` from the system; below 2 MB, `capacity` of them (at least `bytes`).
void *allocate_from_system(std::size_t bytes, std::size_t capacity) {
#ifdef IFPM_HAVE_MMAP
  if (is_mapped(bytes)) {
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
  return ::operator new(capacity, std::align_val_t(alignment));
}

// `mapped` as is_mapped of the size it was asked for.
void free_to_system(void *p, std::size_t bytes, bool mapped) noexcept {
#ifdef IFPM_HAVE_MMAP
  if (mapped) {
    munmap(p, round_up(bytes, huge_page));
    return;
  }
#endif
  (void)bytes;
  (void)mapped;
  ::operator delete(p, std::align_val_t(alignment));
}

}  // namespace

void *allocate_large(std::size_t bytes) {
  if (bytes < LargeMemoryPool::pooled_bytes) return allocate_from_system(bytes, bytes);
  // Every buffer of a pooled size holds its whole class, pooled or not: a buffer allocated on
  // another thread, or outside a scope, may be freed into a pool and serve any request of its
  // class.
  const std::size_t class_bytes = size_class(bytes);
  if (current_pool != nullptr)
    if (void *kept = current_pool->take(class_bytes, is_mapped(bytes))) return kept;
  return allocate_from_system(bytes, class_bytes);
}

void free_large(void *p, std::size_t bytes) noexcept {
  if (p == nullptr) return;
  if (current_pool != nullptr && bytes >= LargeMemoryPool::pooled_bytes &&
      current_pool->keep(p, size_class(bytes), is_mapped(bytes)))
    return;
  free_to_system(p, bytes, is_mapped(bytes));
}

void *LargeMemoryPool::take(std::size_t class_bytes, bool mapped) noexcept {
  for (std::size_t b = 0; b < kept_.size(); ++b)
    if (kept_[b].size_class == class_bytes && kept_[b].mapped == mapped) {
      void *p = kept_[b].base;
      kept_[b] = kept_.back();
      kept_.pop_back();
      return p;
    }
  return nullptr;
}

bool LargeMemoryPool::keep(void *p, std::size_t class_bytes, bool mapped) noexcept {
  try {
    kept_.push_back({p, class_bytes, mapped, true});
    return true;
  } catch (const std::bad_alloc &) {
    return false;  // the caller frees it
  }
}

void LargeMemoryPool::free_older() noexcept {
  std::size_t kept = 0;
  for (const Buffer &buffer : kept_)
    if (buffer.from_this_scope)
      kept_[kept++] = {buffer.base, buffer.size_class, buffer.mapped, false};
    else
      free_to_system(buffer.base, buffer.size_class, buffer.mapped);
  kept_.resize(kept);
}

void LargeMemoryPool::release() noexcept {
  for (const Buffer &buffer : kept_) free_to_system(buffer.base, buffer.size_class, buffer.mapped);
  kept_.clear();
}

std::size_t LargeMemoryPool::kept_bytes() const noexcept {
  std::size_t total = 0;
  for (const Buffer &buffer : kept_) total += buffer.size_class;
  return total;
}

LargeMemoryPool::Scope::Scope(LargeMemoryPool &pool) noexcept : previous_(current_pool) {
  current_pool = &pool;
}

LargeMemoryPool::Scope::~Scope() {
  current_pool->free_older();
  current_pool = previous_;
}

}  // namespace ifpm
