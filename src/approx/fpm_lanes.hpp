// FPM's order-1 moment system in AVX2 lanes, four stencil entries per operation: the basis,
// the moments and the own and neighbours' weights (order1_system_avx2), the weights from them
// (entry_weights_lanes_avx2), and their helpers. Each lane does the scalar code's operations
// in its order (fpm_system.hpp), so the results are the same bits.
#pragma once

#include <algorithm>
#include <cstddef>
#include <limits>

#include "approx/method.hpp"
#include "core/simd.hpp"
#include "kernels/shape_lanes.hpp"

#if IFPM_HAVE_AVX2_BUILD
namespace ifpm {

// Which of four 32-bit stencil indices (count <= 4 of them) equal `self`: all bits set in those lanes.
__attribute__((target("avx2"))) inline __m256d lanes_equal(const index_t *indices, std::size_t count,
                                                           index_t self) {
  if (count == 4) {
    const __m128i equal = _mm_cmpeq_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i *>(indices)),
                                          _mm_set1_epi32(static_cast<int>(self)));
    return _mm256_castsi256_pd(_mm256_cvtepi32_epi64(equal));
  }
  alignas(32) long long equal[4] = {};
  for (std::size_t l = 0; l < count; ++l) equal[l] = indices[l] == self ? -1 : 0;
  return _mm256_castsi256_pd(_mm256_load_si256(reinterpret_cast<const __m256i *>(equal)));
}

// The largest volume of the stencil's entries, four at a time (as exact as the scalar maximum).
__attribute__((target("avx2"))) inline double largest_volume_avx2(const ifpm_particles &p,
                                                                   const IndexList &stencil) {
  const std::size_t entries = stencil.size();
  const bool gather = p.n <= static_cast<std::size_t>(std::numeric_limits<int>::max());
  __m256d largest = _mm256_setzero_pd();
  std::size_t first = 0;
  for (; gather && first + 4 <= entries; first += 4) {
    const __m128i index = _mm_loadu_si128(reinterpret_cast<const __m128i *>(&stencil[first]));
    largest = _mm256_max_pd(largest, _mm256_mask_i32gather_pd(_mm256_setzero_pd(), p.volumes.data(), index,
                                                              _mm256_castsi256_pd(_mm256_set1_epi64x(-1)), 8));
  }
  alignas(32) double lanes[4];
  _mm256_store_pd(lanes, largest);
  double result = std::max(std::max(lanes[0], lanes[1]), std::max(lanes[2], lanes[3]));
  for (; first < entries; ++first) result = std::max(result, p.volumes[stencil[first]]);
  return result;
}

// form_system at order 1 for a shape with a vector form, four stencil entries at a time
// (kernels/shape_lanes.hpp): the basis, the moments and the neighbours' and own weights. Lane l
// of step g holds entry 4g + l, so that a lane's sums are combine_partials' partial sums. The
// basis is stored a step at a time, lane-major: entry 4g + l's phi_k at basis[4m g + 4k + l],
// the lanes past the stencil's end zero.
template <std::size_t DIM, class Shape>
__attribute__((target("avx2"))) void order1_system_avx2(const ifpm_particles &p, const ifpm_kernel &kernel,
                                                        const Shape &shape_of, const double *xi, index_t self,
                                                        const IndexList &stencil,
                                                        double inverse_volume, double *basis, double *moment,
                                                        double &own_weight, double &neighbour_weight) {
  constexpr std::size_t m = DIM + 1;
  const double_lanes zero = {};
  double_lanes sum[m][m], own = zero, neighbours = zero;
  for (std::size_t k = 0; k < m; ++k)
    for (std::size_t l = 0; l < m; ++l) sum[k][l] = zero;
  const std::size_t entries = stencil.size();
  for (std::size_t first = 0; first < entries; first += 4, basis += 4 * m) {
    const std::size_t count = std::min<std::size_t>(4, entries - first);
    double_lanes r[DIM], volume, grad[DIM], phi[m], taylor_terms[m];
    gather_offsets<DIM>(p, &stencil[first], count, xi, r, volume);
    volume = volume * inverse_volume;
    phi[0] = shape_lanes<DIM>(kernel, shape_of, r, grad) * volume;
    for (std::size_t d = 0; d < DIM; ++d) {
      phi[1 + d] = grad[d] * volume;
      taylor_terms[1 + d] = r[d] * kernel.inverse_h;
    }
    if (count < 4) {  // the lanes past the end (the last entry repeated) hold zeros
      const double_lanes lane = {0.0, 1.0, 2.0, 3.0};
      const auto inside = lane < static_cast<double>(count);
      for (std::size_t k = 0; k < m; ++k) phi[k] = inside ? phi[k] : zero;
    }
#pragma GCC unroll 4
    for (std::size_t k = 0; k < m; ++k) {
      _mm256_storeu_pd(&basis[4 * k], reinterpret_cast<__m256d>(phi[k]));
      sum[k][0] += phi[k];  // P_0 = 1: the scalar's phi * 1 is phi to the bit
#pragma GCC unroll 4
      for (std::size_t l = 1; l < m; ++l) sum[k][l] += phi[k] * taylor_terms[l];
    }
    const __m256d is_self = lanes_equal(&stencil[first], count, self), value = reinterpret_cast<__m256d>(phi[0]);
    own += reinterpret_cast<double_lanes>(_mm256_and_pd(is_self, value));
    neighbours += reinterpret_cast<double_lanes>(_mm256_andnot_pd(is_self, value));
  }
  for (std::size_t k = 0; k < m; ++k)
    for (std::size_t l = 0; l < m; ++l) moment[k * m + l] = combine_lanes(sum[k][l]);
  own_weight = combine_lanes(own);
  neighbour_weight = combine_lanes(neighbours);
}

// entry_weights on order1_system_avx2's basis, four entries at a time: the same products and
// sums per entry, the magnitudes' partials in the lanes (the reference's lane left out).
template <std::size_t M, std::size_t DIM>
__attribute__((target("avx2"))) RowSums entry_weights_lanes_avx2(const double *inverse, const double *basis,
                                                                std::size_t slots, std::size_t reference_slot,
                                                                double inverse_h, double *w) {
  const double_lanes zero = {}, lane = {0.0, 1.0, 2.0, 3.0};
  double_lanes magnitude[M];
  for (std::size_t c = 0; c < M; ++c) magnitude[c] = zero;
  for (std::size_t first = 0; first < slots; first += 4, basis += 4 * M) {
    const std::size_t count = std::min<std::size_t>(4, slots - first);
    double_lanes phi[M], weight[M];
#pragma GCC unroll 4
    for (std::size_t k = 0; k < M; ++k) phi[k] = reinterpret_cast<double_lanes>(_mm256_loadu_pd(&basis[4 * k]));
#pragma GCC unroll 4
    for (std::size_t c = 0; c < M; ++c) {
      double_lanes lane_sum = zero;
#pragma GCC unroll 4
      for (std::size_t k = 0; k < M; ++k) lane_sum += inverse[c * M + k] * phi[k];
      weight[c] = c == 0 ? lane_sum : lane_sum * inverse_h;
    }
    const bool holds_reference = first <= reference_slot && reference_slot < first + 4;
    if (count == 4 && !holds_reference) {
#pragma GCC unroll 4
      for (std::size_t c = 0; c < M; ++c)
        magnitude[c] += absolute(weight[c]);
      store_four_entries<M>(weight, &w[(first > reference_slot ? first - 1 : first) * M]);
      continue;
    }
    // the reference's lane adds nothing (the lanes past the end hold weights 0)
    const auto kept = lane != static_cast<double>(reference_slot - first);
#pragma GCC unroll 4
    for (std::size_t c = 0; c < M; ++c)
      magnitude[c] += kept ? absolute(weight[c]) : zero;
    for (std::size_t l = 0; l < count; ++l) {
      const std::size_t slot = first + l;
      if (slot == reference_slot) continue;
      for (std::size_t c = 0; c < M; ++c) w[(slot > reference_slot ? slot - 1 : slot) * M + c] = weight[c][l];
    }
  }
  double sums[M];
  for (std::size_t c = 0; c < M; ++c) sums[c] = combine_lanes(magnitude[c]);
  return row_sums(sums, M, DIM);
}


}  // namespace ifpm
#endif
