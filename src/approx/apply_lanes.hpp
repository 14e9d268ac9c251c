// The AVX2 writes of a target's sums kept side by side in 256-bit registers (two to four
// fields, one lane each), which the AVX2 pass and the AVX-512 pass share. Internal to libifpm;
// included only by apply_avx2.cpp and apply_avx512.cpp, where IFPM_HAVE_AVX2_BUILD holds.
#ifndef IFPM_APPROX_APPLY_LANES_HPP
#define IFPM_APPROX_APPLY_LANES_HPP

#include <immintrin.h>

#include "approx/apply_pass.hpp"

namespace ifpm::apply_pass {

namespace {

// The first FIELDS lanes of v to row[0 .. FIELDS): one store, or a 2-double and a 1-double one.
template <std::size_t FIELDS>
__attribute__((target("avx2"))) inline void store_fields(double *row, __m256d v) {
  if constexpr (FIELDS == 4) {
    _mm256_storeu_pd(row, v);
  } else {
    _mm_storeu_pd(row, _mm256_castpd256_pd128(v));
    if constexpr (FIELDS == 3) _mm_store_sd(row + 2, _mm256_extractf128_pd(v, 1));
  }
}

// write_target for the passes that keep the sums of two to four fields side by side in 256-bit
// registers (sum[s] lane c: weight s, field first_field + c); the value is f_ref + sum.
// The fields' values and (in 1D and 2D) their gradients are contiguous rows of the outputs,
// written as such, a few wide stores instead of one per double: the rows of consecutive targets
// lie anywhere in memory (the caller's numbering), and writing them is a large share of a
// several-field pass (doc/benchmarks.md).
template <std::size_t DIM, std::size_t FIELDS, Output OUT, std::size_t COUNT>
__attribute__((target("avx2"))) inline void write_lanes(__m256d reference, __m256d (&sum)[COUNT],
                                                        std::size_t i, std::size_t k, std::size_t first_field,
                                                        double *out, double *out2) {
  const std::size_t first_row = i * k + first_field;
  if constexpr (OUT == Output::value_gradient && DIM <= 2) {
    if (out) store_fields<FIELDS>(&out[first_row], _mm256_add_pd(reference, sum[0]));
    if (out2) {
      if constexpr (DIM == 1) {
        store_fields<FIELDS>(&out2[first_row], sum[1]);
      } else {  // even: (x, y) of fields 0 and 2, odd: of fields 1 and 3; then in field order
        const __m256d even = _mm256_unpacklo_pd(sum[1], sum[2]), odd = _mm256_unpackhi_pd(sum[1], sum[2]);
        const __m256d fields_01 = _mm256_permute2f128_pd(even, odd, 0x20);
        const __m256d fields_23 = _mm256_permute2f128_pd(even, odd, 0x31);
        double *grad = &out2[first_row * 2];
        _mm256_storeu_pd(grad, fields_01);
        if constexpr (FIELDS == 3) _mm_storeu_pd(grad + 4, _mm256_castpd256_pd128(fields_23));
        if constexpr (FIELDS == 4) _mm256_storeu_pd(grad + 4, fields_23);
      }
    }
    return;
  }
  if constexpr (OUT == Output::value_gradient) sum[0] = _mm256_add_pd(reference, sum[0]);
  alignas(32) double lanes[COUNT][4];
  for (std::size_t s = 0; s < COUNT; ++s) _mm256_store_pd(lanes[s], sum[s]);
  for (std::size_t c = 0; c < FIELDS; ++c) {
    const std::size_t row = first_row + c;
    if constexpr (OUT == Output::value_gradient) {
      if (out) out[row] = lanes[0][c];
      if (out2)
        for (std::size_t d = 0; d < DIM; ++d) out2[row * DIM + d] = lanes[1 + d][c];
    } else {
      for (std::size_t s = 0; s < COUNT; ++s) out[row * COUNT + s] = lanes[s][c];
    }
  }
}

}  // namespace

}  // namespace ifpm::apply_pass

#endif
