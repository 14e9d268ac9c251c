// Fixed-radius search on a uniform grid of cells as wide as the radius: each query scans the
// 3^dim cells around it, O(1) per neighbour for quasi-uniform particles, with the particles'
// coordinates copied in cell order so a scan reads contiguous memory. nanoflann's kd-tree
// answers the same queries but several times slower for this fixed radius; the grid is
// refused (and the kd-tree used) when clustering would make its cells crowded or too many.
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "core/large_memory.hpp"
#include "core/simd.hpp"
#include "neighbours/bounding_box.hpp"
#include "neighbours/search.hpp"

#if IFPM_HAVE_AVX2_BUILD
#include <immintrin.h>
#endif

namespace ifpm {
namespace {

#if IFPM_HAVE_AVX2_BUILD
// For each 4-bit mask of kept lanes, the byte shuffle that moves those lanes' 32-bit indices to
// the front, in lane order (the other bytes are zeroed, and never counted).
struct KeepShuffles {
  alignas(16) unsigned char bytes[16][16];
  constexpr KeepShuffles() : bytes() {
    for (int mask = 0; mask < 16; ++mask) {
      int to = 0;
      for (int lane = 0; lane < 4; ++lane) {
        if (!(mask & (1 << lane))) continue;
        for (int b = 0; b < 4; ++b) bytes[mask][4 * to + b] = static_cast<unsigned char>(4 * lane + b);
        ++to;
      }
      for (int rest = 4 * to; rest < 16; ++rest) bytes[mask][rest] = 0x80;
    }
  }
};
constexpr KeepShuffles keep_shuffles;

// CellGrid<2>::within's scan of the sorted slots [first, last), 4 candidates per step: the same
// squared distances as the scalar loop ((x - qx)^2 + (y - qy)^2, no fused multiply-add: the
// target has none), compared in the same way, and the kept indices written in slot order, so
// the stencils are the same. kept must have room for last - first + 4 indices. The scalar loop
// was a large share of a 2D FPM init (doc/benchmarks.md, "Figures behind the code's comments").
__attribute__((target("avx2"))) std::size_t keep_within_2d_avx2(const double *points, const index_t *index,
                                                                 std::size_t first, std::size_t last,
                                                                 const double *query, double radius2,
                                                                 index_t *kept) {
  const __m256d qx = _mm256_set1_pd(query[0]), qy = _mm256_set1_pd(query[1]);
  const __m256d limit = _mm256_set1_pd(radius2);
  std::size_t found = 0, s = first;
  for (; s + 4 <= last; s += 4) {
    const __m256d a = _mm256_loadu_pd(points + 2 * s);        // x0 y0 x1 y1
    const __m256d b = _mm256_loadu_pd(points + 2 * s + 4);    // x2 y2 x3 y3
    const __m256d even = _mm256_permute2f128_pd(a, b, 0x20);  // x0 y0 x2 y2
    const __m256d odd = _mm256_permute2f128_pd(a, b, 0x31);   // x1 y1 x3 y3
    const __m256d dx = _mm256_sub_pd(_mm256_unpacklo_pd(even, odd), qx);  // x0 x1 x2 x3 - qx
    const __m256d dy = _mm256_sub_pd(_mm256_unpackhi_pd(even, odd), qy);
    const __m256d dist2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
    const int mask = _mm256_movemask_pd(_mm256_cmp_pd(dist2, limit, _CMP_LT_OQ));
    const __m128i ids = _mm_loadu_si128(reinterpret_cast<const __m128i *>(index + s));
    const __m128i order = _mm_load_si128(reinterpret_cast<const __m128i *>(keep_shuffles.bytes[mask]));
    _mm_storeu_si128(reinterpret_cast<__m128i *>(kept + found), _mm_shuffle_epi8(ids, order));
    found += static_cast<std::size_t>(__builtin_popcount(static_cast<unsigned>(mask)));
  }
  for (; s < last; ++s) {
    const double rx = points[2 * s] - query[0], ry = points[2 * s + 1] - query[1];
    kept[found] = index[s];
    found += rx * rx + ry * ry < radius2;
  }
  return found;
}
#endif

// The grid's arrays are as large as the points': on huge pages (large_memory.hpp).
template <class T>
using LargeVector = std::vector<T, large_allocator<T>>;

template <int DIM>
class CellGrid final : public GridSearch {
 public:
  // Returns false (grid unusable) for crowded or overly many cells.
  bool build(const double *points, std::size_t n, double radius) {
    cell_ = radius;
    inverse_cell_ = 1.0 / radius;
    // The queries work in cells, by this reciprocal: a cell too small for one (below 2^-1024,
    // where 0 x Inf would make a query's offset NaN) gets the kd-tree.
    if (!std::isfinite(inverse_cell_)) return false;
    std::size_t cells = 1;
    const BoundingBox box = bounding_box(points, n, DIM);
    for (int d = 0; d < DIM; ++d) {
      lo_[d] = box.lo[d];
      hi_[d] = box.hi[d];
      const double count = std::floor((box.hi[d] - box.lo[d]) / cell_) + 1;
      if (!(count <= static_cast<double>(4 * n + 8))) return false;
      count_[d] = static_cast<std::size_t>(count);
      last_cell_[d] = static_cast<long>(count_[d]) - 1;
      margin_[d] = 1e-7 + 1e-13 * count;
      cells *= count_[d];
      if (cells > 4 * n + 64) return false;
    }
    cell_start_.assign(cells + 1, 0);
    LargeVector<std::size_t> cell_of(n);
    for (std::size_t i = 0; i < n; ++i) {
      cell_of[i] = cell_index(&points[i * DIM]);
      ++cell_start_[cell_of[i] + 1];
    }
    std::size_t crowded = 0;
    for (std::size_t c = 0; c < cells; ++c) crowded = std::max(crowded, cell_start_[c + 1]);
    // A cell holding far more than a kernel's worth makes every query around it slow.
    if (crowded > 256 && crowded > 64 * ((n + cells - 1) / cells)) return false;
    for (std::size_t c = 0; c < cells; ++c) cell_start_[c + 1] += cell_start_[c];
    LargeVector<std::size_t> fill(cell_start_.begin(), cell_start_.end() - 1);
    sorted_index_.resize(n);
    sorted_points_.resize(n * DIM);
    for (std::size_t i = 0; i < n; ++i) {  // counting sort, stable: by index within a cell
      const std::size_t slot = fill[cell_of[i]]++;
      sorted_index_[slot] = static_cast<index_t>(i);
      for (int d = 0; d < DIM; ++d) sorted_points_[slot * DIM + d] = points[i * DIM + d];
    }
    return true;
  }

  void within(const double *query, double radius, IndexList &out) const override {
#if IFPM_HAVE_AVX2_BUILD
    if (use_avx2()) return within_avx2(query, radius, out);
#endif
    within_rows<false>(query, radius, out);
  }

  std::size_t collect_within(const double *query, double radius, std::size_t exclude, IndexList &index,
                             std::vector<double> &dist2) const override {
    // Branch-free as within_rows: every candidate is written, and kept if within.
    const double radius2 = radius * radius;
    std::size_t found = 0;
    for_each_row(query, radius, [&](std::size_t first, std::size_t last) {
      if (index.size() < found + (last - first)) {
        index.resize(2 * (found + (last - first)));
        dist2.resize(index.size());
      }
      for (std::size_t s = first; s < last; ++s) {
        const double d2 = squared_distance(s, query);
        index[found] = sorted_index_[s];
        dist2[found] = d2;
        found += (d2 < radius2) & (sorted_index_[s] != exclude);
      }
    });
    return found;
  }

  void bounds(double *lo, double *hi) const override {
    for (int d = 0; d < DIM; ++d) lo[d] = lo_[d], hi[d] = hi_[d];
  }

  void squared_distances_within(const double *query, double radius, std::size_t exclude,
                                std::vector<double> &out) const override {
    out.clear();
    const double radius2 = radius * radius;
    for_each_row(query, radius, [&](std::size_t first, std::size_t last) {
      for (std::size_t s = first; s < last; ++s) {
        const double dist2 = squared_distance(s, query);
        if (dist2 < radius2 && sorted_index_[s] != exclude) out.push_back(dist2);
      }
    });
  }

 private:
  // within's scan, rows of cells in order. Branch-free: every candidate's index is written and
  // kept only if it is within (the test is true for about a third of the candidates, in no
  // pattern a branch predictor learns). The vector is used to its capacity, which it keeps from
  // query to query. Avx2: the 2D scan four candidates at a time (keep_within_2d_avx2).
  template <bool Avx2>
  [[gnu::always_inline]] inline void within_rows(const double *query, double radius, IndexList &out) const {
    const double radius2 = radius * radius;
    std::size_t found = 0;
    out.resize(std::max<std::size_t>(out.capacity(), 64));
#if IFPM_HAVE_AVX2_BUILD
    if constexpr (Avx2 && DIM == 2) {
      for_each_row(query, radius, [&](std::size_t first, std::size_t last) {
        if (out.size() < found + (last - first) + 4) out.resize(2 * (found + (last - first) + 4));
        found += keep_within_2d_avx2(sorted_points_.data(), sorted_index_.data(), first, last, query, radius2,
                                     out.data() + found);
      });
      out.resize(found);
      return;
    }
#endif
    for_each_row(query, radius, [&](std::size_t first, std::size_t last) {
      if (out.size() < found + (last - first)) out.resize(2 * (found + (last - first)));
      index_t *kept = out.data();
      for (std::size_t s = first; s < last; ++s) {
        kept[found] = sorted_index_[s];
        found += squared_distance(s, query) < radius2;
      }
    });
    out.resize(found);
  }

#if IFPM_HAVE_AVX2_BUILD
  // within built for AVX2 (core/simd.hpp): the cell range's floors are one instruction each.
  __attribute__((target("avx2"))) void within_avx2(const double *query, double radius,
                                                   IndexList &out) const {
    within_rows<true>(query, radius, out);
  }
#endif

  // |x_s - query|^2 of the point in sorted slot s: the kd-tree's value too (its differences
  // have the other sign, whose squares are the same).
  double squared_distance(std::size_t s, const double *query) const {
    double dist2 = 0;
    for (int d = 0; d < DIM; ++d) {
      const double r = sorted_points_[s * DIM + d] - query[d];
      dist2 += r * r;
    }
    return dist2;
  }

  // floor(v) as a cell index clamped to [lowest, highest], clamped before the conversion: a
  // query far from the grid (a target at 1e80) gives cell coordinates no long holds.
  static long cell_floor(double v, long lowest, long highest) {
    const double cell = std::floor(v);
    if (!(cell > static_cast<double>(lowest))) return lowest;
    if (cell >= static_cast<double>(highest)) return highest;
    return static_cast<long>(cell);
  }

  // Calls row(first, last) for the sorted slots [first, last) of every row of cells that may hold
  // points within radius of query, rows in increasing order (z, then y), so that the points are
  // visited in the grid's order: by cell, then by index within a cell.
  template <class Row>
  [[gnu::always_inline]] inline void for_each_row(const double *query, double radius, Row &&row) const {
    // In cells: the query's offset from the grid's corner and the radius, by the cell's
    // reciprocal (a division per coordinate and per row was the query's latency). The cells
    // [x - r, x + r] meets, with a margin far above the rounding of these steps (margin_): an
    // extra cell costs a scan and no result, since every point is tested; a missing one would
    // lose a neighbour. At the radius the grid was sized for that is the query's cell and one
    // either side. A range that misses the grid comes out empty (from > to).
    const double reach = radius * inverse_cell_;
    double offset[3] = {0, 0, 0};
    long from[3] = {0, 0, 0}, to[3] = {0, 0, 0};
    for (int d = 0; d < DIM; ++d) {
      offset[d] = (query[d] - lo_[d]) * inverse_cell_;
      from[d] = cell_floor(offset[d] - reach - margin_[d], 0, last_cell_[d] + 1);
      to[d] = cell_floor(offset[d] + reach + margin_[d], -1, last_cell_[d]);
    }
    // The distance from the query to a band of cells along axis d (0 inside it), less the
    // margin: a row's cells along x are cut to the chord the sphere leaves at its nearest point
    // (the corner cells of the 3^dim hold no neighbour for most queries).
    auto band_gap = [&](int d, long cell) {
      const double gap = std::max(static_cast<double>(cell) - offset[d], offset[d] - static_cast<double>(cell + 1));
      return std::max(gap - margin_[d], 0.0);
    };
    for (long z = DIM > 2 ? from[2] : 0; z <= (DIM > 2 ? to[2] : 0); ++z) {
      const double gap_z = DIM > 2 ? band_gap(2, z) : 0.0;
      for (long y = DIM > 1 ? from[1] : 0; y <= (DIM > 1 ? to[1] : 0); ++y) {
        long row_from = from[0], row_to = to[0];
        if (DIM > 1) {
          const double gap_y = band_gap(1, y);
          // Never Inf - Inf (NaN, a row skipped) for a query the library makes: a radius of
          // many cells is asked for at sources only, whose gaps are at most the cell count
          // (4n + 8), and a target's reach is at most the widest support (a far target's gap
          // squared may be Inf: no row, rightly).
          const double chord2 = reach * reach - gap_y * gap_y - gap_z * gap_z;
          if (!(chord2 > 0)) continue;
          const double chord = std::sqrt(chord2);
          row_from = cell_floor(offset[0] - chord - margin_[0], from[0], to[0] + 1);
          row_to = cell_floor(offset[0] + chord + margin_[0], from[0] - 1, to[0]);
          if (row_from > row_to) continue;
        }
        const std::size_t row_start = (static_cast<std::size_t>(z) * (DIM > 1 ? count_[1] : 1) +
                                       static_cast<std::size_t>(y)) * count_[0];
        // cells row_from..row_to of a row are contiguous in the sorted arrays
        row(cell_start_[row_start + static_cast<std::size_t>(row_from)],
            cell_start_[row_start + static_cast<std::size_t>(row_to) + 1]);
      }
    }
  }

  std::size_t cell_index(const double *x) const {
    std::size_t index = 0;
    for (int d = DIM - 1; d >= 0; --d) {
      auto c = static_cast<std::size_t>(std::floor((x[d] - lo_[d]) / cell_));
      c = std::min(c, count_[d] - 1);
      index = index * count_[d] + c;
    }
    return index;
  }

  double cell_ = 0, inverse_cell_ = 0, lo_[3] = {0, 0, 0}, hi_[3] = {0, 0, 0};
  std::size_t count_[3] = {1, 1, 1};
  long last_cell_[3] = {0, 0, 0};
  // Per axis, the margin in cells of for_each_row's ranges: 1e-7, and more where a grid so long
  // that the offsets' rounding (relative 1e-16) could approach it.
  double margin_[3] = {0, 0, 0};
  LargeVector<std::size_t> cell_start_;
  LargeVector<index_t> sorted_index_;
  LargeVector<double> sorted_points_;
};

template <int DIM>
std::unique_ptr<GridSearch> try_grid(const double *points, std::size_t n, double radius) {
  auto grid = std::make_unique<CellGrid<DIM>>();
  if (!grid->build(points, n, radius)) return nullptr;
  return grid;
}

}  // namespace

std::unique_ptr<GridSearch> make_cell_grid(const double *points, std::size_t n, std::size_t dim, double cell) {
  if (!(cell > 0 && std::isfinite(cell))) return nullptr;
  switch (dim) {
    case 1: return try_grid<1>(points, n, cell);
    case 2: return try_grid<2>(points, n, cell);
    default: return try_grid<3>(points, n, cell);
  }
}

std::unique_ptr<RadiusSearch> make_variable_radius_search(const double *points, std::size_t n, std::size_t dim,
                                                          double smallest, double largest) {
  if (largest <= 2 * smallest) return make_radius_search(points, n, dim, largest);
  return make_neighbour_search(points, n, dim);
}

std::unique_ptr<RadiusSearch> make_radius_search(const double *points, std::size_t n, std::size_t dim,
                                                 double radius) {
  if (std::unique_ptr<RadiusSearch> grid = make_cell_grid(points, n, dim, radius)) return grid;
  return make_neighbour_search(points, n, dim);
}

}  // namespace ifpm
