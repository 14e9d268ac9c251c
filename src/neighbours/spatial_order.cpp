#include "neighbours/spatial_order.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <utility>
#include <vector>

#include "core/large_memory.hpp"
#include "neighbours/bounding_box.hpp"

namespace ifpm {
namespace {

using Words = std::vector<std::uint64_t, large_allocator<std::uint64_t>>;

// Spreads the low bits of v so that `stride - 1` zero bits separate consecutive ones. In 2D and
// 3D by shifts and masks (a loop over the bits showed in a 2D FPM init's profile).
std::uint64_t spread_bits(std::uint64_t v, std::size_t stride, std::size_t bits) {
  if (bits < 64) v &= (std::uint64_t{1} << bits) - 1;
  if (stride == 1) return v;
  if (stride == 2 && bits <= 32) {
    v = (v | v << 16) & 0x0000ffff0000ffffu;
    v = (v | v << 8) & 0x00ff00ff00ff00ffu;
    v = (v | v << 4) & 0x0f0f0f0f0f0f0f0fu;
    v = (v | v << 2) & 0x3333333333333333u;
    return (v | v << 1) & 0x5555555555555555u;
  }
  if (stride == 3 && bits <= 21) {
    v = (v | v << 32) & 0x001f00000000ffffu;
    v = (v | v << 16) & 0x001f0000ff0000ffu;
    v = (v | v << 8) & 0x100f00f00f00f00fu;
    v = (v | v << 4) & 0x10c30c30c30c30c3u;
    return (v | v << 2) & 0x1249249249249249u;
  }
  std::uint64_t out = 0;
  for (std::size_t b = 0; b < bits; ++b) out |= ((v >> b) & 1u) << (b * stride);
  return out;
}

// Sorts words whose low 32 bits are in increasing order already (the index) by their bits
// 32 .. 32 + key_bits: a stable least-significant-digit radix sort, so the result is the words'
// full order.
void radix_sort_high_bits(Words &words, std::size_t key_bits) {
  constexpr std::size_t digit_bits = 11, digits = std::size_t{1} << digit_bits;
  Words other(words.size());
  std::vector<std::size_t> start(digits);
  for (std::size_t shift = 32; shift < 32 + key_bits; shift += digit_bits) {
    std::fill(start.begin(), start.end(), 0);
    for (std::uint64_t w : words) ++start[(w >> shift) & (digits - 1)];
    std::size_t sum = 0;
    for (std::size_t &s : start) sum += std::exchange(s, sum);
    for (std::uint64_t w : words) other[start[(w >> shift) & (digits - 1)]++] = w;
    words.swap(other);
  }
}

}  // namespace

std::vector<index_t> spatial_order(const double *points, std::size_t n, std::size_t dim, int threads) {
  (void)threads;  // unused without OpenMP
  const BoundingBox box = bounding_box(points, n, dim);
  const double *lo = box.lo;
  double extent[3];
  for (std::size_t d = 0; d < dim; ++d) extent[d] = box.hi[d] - box.lo[d];
  // About one point per cell, at most 2^(63/dim) cells per axis.
  const double per_axis = std::min(std::ldexp(1.0, static_cast<int>(63 / dim)) - 1,
                                   std::ceil(std::pow(static_cast<double>(n), 1.0 / dim)));
  std::size_t bits = 1;
  while (std::ldexp(1.0, static_cast<int>(bits)) < per_axis) ++bits;
  auto key_of = [&](std::size_t i) {
    std::uint64_t key = 0;
    for (std::size_t d = 0; d < dim; ++d) {
      const double t = extent[d] > 0 ? (points[i * dim + d] - lo[d]) / extent[d] : 0.0;
      const auto cell = static_cast<std::uint64_t>(std::min(per_axis - 1, std::floor(t * per_axis)));
      key |= spread_bits(cell, dim, bits) << d;
    }
    return key;
  };
  // Ties by index: deterministic. Points already in order (a 1D line from left to right)
  // skip the sort: it was a third of a sorted 1D set's ordering cost.
  std::vector<index_t> order(n);
  const std::size_t key_bits = bits * dim;
  if (key_bits <= 32) {
    // Key and index packed in one word sort as the pair (key, index); a radix sort on the key's
    // bits is a few times faster than std::sort of the pairs (doc/benchmarks.md): that much
    // less of init that one thread does alone.
    Words packed(n);
#pragma omp parallel for schedule(static) num_threads(threads)
    for (std::size_t i = 0; i < n; ++i) packed[i] = key_of(i) << 32 | static_cast<std::uint64_t>(i);
    if (!std::is_sorted(packed.begin(), packed.end())) radix_sort_high_bits(packed, key_bits);
    for (std::size_t i = 0; i < n; ++i) order[i] = static_cast<index_t>(packed[i]);
    return order;
  }
  std::vector<std::pair<std::uint64_t, index_t>> keyed(n);
  for (std::size_t i = 0; i < n; ++i) keyed[i] = {key_of(i), static_cast<index_t>(i)};
  if (!std::is_sorted(keyed.begin(), keyed.end())) std::sort(keyed.begin(), keyed.end());
  for (std::size_t i = 0; i < n; ++i) order[i] = keyed[i].second;
  return order;
}

}  // namespace ifpm
