#include "approx/plan_memory.hpp"

#include <algorithm>
#include <cstdint>
#include <new>

#include "core/large_memory.hpp"

namespace ifpm {
namespace {

constexpr std::size_t huge_page = std::size_t{2} << 20;
constexpr std::size_t alignment = 64;  // a cache line: no two blocks share one
// Chunk sizes grow from 1 MB (a small plan stays small) to 64 MB (few chunks for a large one).
constexpr std::size_t first_chunk = std::size_t{1} << 20, largest_chunk = std::size_t{64} << 20;

std::size_t round_up(std::size_t bytes, std::size_t to) {
  return (bytes + to - 1) / to * to;
}

}  // namespace

PlanArena::~PlanArena() {
  for (const Chunk &chunk : chunks_) free_large(chunk.base, chunk.size);
}

void *PlanArena::allocate(std::size_t bytes) {
  bytes = round_up(std::max<std::size_t>(bytes, 1), alignment);
  std::lock_guard<std::mutex> lock(mutex_);
  // The current chunk, or the next kept one with room; a remainder too small is left unused.
  for (; current_ < chunks_.size(); ++current_) {
    Chunk &chunk = chunks_[current_];
    if (chunk.size - chunk.used >= bytes) {
      void *p = chunk.base + chunk.used;
      chunk.used += bytes;
      return p;
    }
  }
  const std::size_t grown = std::min(largest_chunk, first_chunk << std::min<std::size_t>(chunks_.size(), 6));
  const std::size_t size = std::max(grown, bytes >= huge_page ? round_up(bytes, huge_page) : bytes);
  chunks_.reserve(chunks_.size() + 1);  // may throw before the chunk is owned by nothing
  char *base = static_cast<char *>(allocate_large(size));
  chunks_.push_back({base, size, bytes});
  current_ = chunks_.size() - 1;
  return base;
}

void PlanArena::reuse() {
  std::lock_guard<std::mutex> lock(mutex_);
  for (Chunk &chunk : chunks_) chunk.used = 0;
  current_ = 0;
  generation_.store(next_generation(), std::memory_order_relaxed);
}

std::uint64_t PlanArena::next_generation() {
  static std::atomic<std::uint64_t> counter{0};
  return counter.fetch_add(1, std::memory_order_relaxed) + 1;
}

void PlanArena::release_unused() {
  std::lock_guard<std::mutex> lock(mutex_);
  while (!chunks_.empty() && chunks_.back().used == 0) {
    free_large(chunks_.back().base, chunks_.back().size);
    chunks_.pop_back();
  }
  current_ = std::min(current_, chunks_.empty() ? 0 : chunks_.size() - 1);
}

std::size_t PlanArena::reserved_bytes() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::size_t total = 0;
  for (const Chunk &chunk : chunks_) total += chunk.size;
  return total;
}

}  // namespace ifpm
