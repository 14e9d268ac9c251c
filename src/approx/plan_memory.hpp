// The memory a plan lives in. A first touch of fresh anonymous memory costs a page fault per
// 4 KB page (measured 12 us each on the benchmark machine: about a second for the 500 MB plan
// of FPM at 10^6 2D particles, as much as the arithmetic). So the plan's arrays are carved,
// sized exactly, out of a few large chunks that are 2 MB aligned and advised as transparent
// huge pages (one fault per 2 MB where the system allows it), and an approximator keeps the
// chunks of its previous plan to build the next one in (Approximator::spare_arena, method.hpp).
#ifndef IFPM_APPROX_PLAN_MEMORY_HPP
#define IFPM_APPROX_PLAN_MEMORY_HPP

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <mutex>
#include <vector>

namespace ifpm {

// Chunks from which the blocks of one plan take their arrays, each block in one piece.
class PlanArena {
 public:
  PlanArena() = default;
  PlanArena(const PlanArena &) = delete;
  PlanArena &operator=(const PlanArena &) = delete;
  ~PlanArena();

  // `bytes` of storage aligned to 64 bytes, valid until reuse() or the arena's end. Safe to call
  // from several threads at once. Throws std::bad_alloc.
  void *allocate(std::size_t bytes);
  // Forgets every allocation: the chunks are filled again from the first, without new faults.
  // Only when no plan points into the arena any more.
  void reuse();
  // Frees the chunks that no allocation has used since reuse(), so that an arena kept for the
  // next plan holds no more than its last plan needed.
  void release_unused();

  std::size_t reserved_bytes() const;  // the chunks' total size
  // Which use of the arena allocations belong to: changed by reuse(), and unique across arenas,
  // so that a thread's piece of an arena (WeightRun in plan.hpp) is never taken for another's.
  std::uint64_t generation() const { return generation_.load(std::memory_order_relaxed); }

 private:
  static std::uint64_t next_generation();
  struct Chunk {
    char *base;
    std::size_t size, used;
  };
  std::vector<Chunk> chunks_;
  std::size_t current_ = 0;  // the chunk allocations are taken from
  std::atomic<std::uint64_t> generation_{next_generation()};
  mutable std::mutex mutex_;
};

// A block's array in the plan's arena: a pointer and a size (the storage is the arena's).
template <class T>
class PlanArray {
 public:
  PlanArray() = default;
  PlanArray(T *data, std::size_t size) : data_(data), size_(size) {}
  T &operator[](std::size_t i) { return data_[i]; }
  const T &operator[](std::size_t i) const { return data_[i]; }
  T *data() { return data_; }
  const T *data() const { return data_; }
  std::size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }
  T *begin() { return data_; }
  T *end() { return data_ + size_; }
  const T *begin() const { return data_; }
  const T *end() const { return data_ + size_; }

 private:
  T *data_ = nullptr;
  std::size_t size_ = 0;
};

}  // namespace ifpm

#endif
