#include "neighbours/spatial_order.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <utility>

#include "neighbours/bounding_box.hpp"

namespace ifpm {
namespace {

// Spreads the low bits of v so that `stride - 1` zero bits separate consecutive ones.
std::uint64_t spread_bits(std::uint64_t v, std::size_t stride, std::size_t bits) {
  if (stride == 1) return bits >= 64 ? v : v & ((std::uint64_t{1} << bits) - 1);
  std::uint64_t out = 0;
  for (std::size_t b = 0; b < bits; ++b) out |= ((v >> b) & 1u) << (b * stride);
  return out;
}

}  // namespace

std::vector<index_t> spatial_order(const double *points, std::size_t n, std::size_t dim) {
  const BoundingBox box = bounding_box(points, n, dim);
  const double *lo = box.lo;
  double extent[3];
  for (std::size_t d = 0; d < dim; ++d) extent[d] = box.hi[d] - box.lo[d];
  // About one point per cell, at most 2^(63/dim) cells per axis.
  const double per_axis = std::min(std::ldexp(1.0, static_cast<int>(63 / dim)) - 1,
                                   std::ceil(std::pow(static_cast<double>(n), 1.0 / dim)));
  std::size_t bits = 1;
  while (std::ldexp(1.0, static_cast<int>(bits)) < per_axis) ++bits;
  std::vector<std::pair<std::uint64_t, index_t>> keyed(n);
  for (std::size_t i = 0; i < n; ++i) {
    std::uint64_t key = 0;
    for (std::size_t d = 0; d < dim; ++d) {
      const double t = extent[d] > 0 ? (points[i * dim + d] - lo[d]) / extent[d] : 0.0;
      const auto cell = static_cast<std::uint64_t>(std::min(per_axis - 1, std::floor(t * per_axis)));
      key |= spread_bits(cell, dim, bits) << d;
    }
    keyed[i] = {key, static_cast<index_t>(i)};
  }
  // Ties by index: deterministic. Points already in order (a 1D line from left to right)
  // skip the sort: it was a third of a sorted 1D set's ordering cost.
  if (!std::is_sorted(keyed.begin(), keyed.end())) std::sort(keyed.begin(), keyed.end());
  std::vector<index_t> order(n);
  for (std::size_t i = 0; i < n; ++i) order[i] = keyed[i].second;
  return order;
}

}  // namespace ifpm
