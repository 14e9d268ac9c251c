// Memory for large arrays that init writes once: 2 MB aligned and advised as transparent huge
// pages (one page fault per 2 MB where the system allows it, instead of one per 4 KB: a fault
// cost 12 us on the benchmark machine, a second for a 500 MB plan). Small sizes come from
// operator new.
//
// A re-init allocates the same temporaries as the init before it (the spatial order's keys, the
// sorted copy of the particles, the cell grid's arrays, the Laplacian's copy of the sources).
// Mapped afresh each time, they were faulted in and zeroed by the kernel again at every time
// step (doc/benchmarks.md, "Init memory"). A LargeMemoryPool keeps what one init freed for the
// next init of the same approximator.
#ifndef IFPM_CORE_LARGE_MEMORY_HPP
#define IFPM_CORE_LARGE_MEMORY_HPP

#include <cstddef>
#include <vector>

namespace ifpm {

// `bytes` aligned to 64 bytes; huge-page advised from 2 MB on where the system has mmap and
// MADV_HUGEPAGE. Throws std::bad_alloc. free_large must be given the same size. While a
// LargeMemoryPool::Scope is open on the calling thread, both go through its pool.
void *allocate_large(std::size_t bytes);
void free_large(void *p, std::size_t bytes) noexcept;

// The buffers of at least pooled_bytes that the calling thread freed while one of its scopes
// was open, kept for the next scope. Such a buffer holds its whole size class (the size rounded
// up to 64 KB, or to 2 MB from 2 MB on; mapped or not as the size asked for), wherever it was
// allocated, so allocate_large may hand it to any request of the class: the next init of the
// same particle count then touches no fresh page for its temporaries. Not thread-safe: an
// approximator's pool serves the thread that calls its init (calls on one approximator are
// never concurrent); allocations and frees on other threads, or outside a scope, go to the
// system.
class LargeMemoryPool {
 public:
  static constexpr std::size_t pooled_bytes = std::size_t{64} << 10;

  LargeMemoryPool() = default;
  LargeMemoryPool(const LargeMemoryPool &) = delete;
  LargeMemoryPool &operator=(const LargeMemoryPool &) = delete;
  ~LargeMemoryPool() { release(); }

  // Frees every kept buffer.
  void release() noexcept;
  std::size_t kept_bytes() const noexcept;

  // Makes `pool` the calling thread's for the scope's life. On closing, the buffers kept from
  // before the scope that it did not take are freed: the pool holds at most what one scope
  // freed.
  class Scope {
   public:
    explicit Scope(LargeMemoryPool &pool) noexcept;
    ~Scope();
    Scope(const Scope &) = delete;
    Scope &operator=(const Scope &) = delete;

   private:
    LargeMemoryPool *previous_;
  };

 private:
  struct Buffer {
    void *base;
    std::size_t size_class;
    bool mapped;  // by mmap, else by operator new
    bool from_this_scope;
  };
  friend void *allocate_large(std::size_t bytes);
  friend void free_large(void *p, std::size_t bytes) noexcept;
  void *take(std::size_t size_class, bool mapped) noexcept;
  bool keep(void *p, std::size_t size_class, bool mapped) noexcept;
  void free_older() noexcept;

  std::vector<Buffer> kept_;
};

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
