// apply's pass over a stencil block for AVX-512VL, for two to four fields: two stencil entries
// per 512-bit register, in apply_baseline.cpp's order, compiled without contraction into FMA.
#include <algorithm>

#include "approx/apply_pass.hpp"
#include "core/simd.hpp"

#if IFPM_HAVE_AVX2_BUILD
#include <immintrin.h>

#include "approx/apply_lanes.hpp"
#endif

namespace ifpm::apply_pass {

#if IFPM_HAVE_AVX2_BUILD
namespace {

// apply_block for two to four fields on AVX-512: the entries of a pair in one 512-bit register,
// entry e's differences (one 4-double load) in the low 4 lanes and entry e + 1's in the high 4,
// times its weight s in the low lanes and e + 1's weight s in the high ones (permuted from one
// or two loads of the pair's weights, which lie side by side), so that a pair costs one multiply
// and one add per weight. The low lanes sum the even entries, the high lanes the odd ones, and
// the two halves are added at the end: apply_block's order.
//
// AVX-512F has FMA instructions, and a multiply followed by an add could be contracted into one,
// which rounds once instead of twice: contraction is off for this function (with Clang, to the
// end of the file). With GCC's fp-contract=fast here instead, the library has hundreds of vfmadd
// and tests/test_simd_paths.c fails; with off, it has none.
#if defined(__clang__)
#pragma clang fp contract(off)
#else
#pragma GCC push_options
#pragma GCC optimize("fp-contract=off")
// GCC 12's AVX-512 intrinsics (permute, insert, extract) start from _mm512_undefined_pd(), which
// its -Wmaybe-uninitialized takes for a read of an uninitialised value.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
// The pair's weights: lanes 0-3 weight s of the first entry, lanes 4-7 weight s of the second,
// for the index pair_index[s]. They lie side by side from w: `window` doubles, one 8-double load
// or two. MASKED reads only those (a masked 512-bit load made the pass more than twice as slow
// on this machine, Zen 5, so only a block's last pairs take it); otherwise the loads read up to
// the 16th double from w, which the caller knows to be in the block's weights.
template <std::size_t WINDOW, bool MASKED>
__attribute__((target("avx512f,avx512vl"), always_inline)) inline void load_pair_weights(const double *w,
                                                                                         __m512d &low,
                                                                                         __m512d &high) {
  static_assert(WINDOW <= 16, "a pair's weights are two 8-double loads at most");
  constexpr __mmask8 low_mask = WINDOW >= 8 ? 0xff : static_cast<__mmask8>((1u << WINDOW) - 1);
  constexpr __mmask8 high_mask = WINDOW <= 8 ? 0 : static_cast<__mmask8>((1u << (WINDOW - 8)) - 1);
  low = MASKED && WINDOW < 8 ? _mm512_maskz_loadu_pd(low_mask, w) : _mm512_loadu_pd(w);
  if constexpr (WINDOW > 8)
    high = MASKED && WINDOW < 16 ? _mm512_maskz_loadu_pd(high_mask, w + 8) : _mm512_loadu_pd(w + 8);
  else
    high = low;
}

template <std::size_t WINDOW>
__attribute__((target("avx512f,avx512vl"), always_inline)) inline __m512d pair_weight(__m512i index,
                                                                                      __m512d low,
                                                                                      __m512d high) {
  if constexpr (WINDOW <= 8)
    return _mm512_permutexvar_pd(index, low);
  else
    return _mm512_permutex2var_pd(low, index, high);
}

// pair_sum[s] += (the pair's weight s) * difference (the pair's differences); a trace sums the
// diagonal weights first, in trace_weight's order.
template <std::size_t DIM, Output OUT, std::size_t WINDOW, bool MASKED, std::size_t COUNT, std::size_t READ>
__attribute__((target("avx512f,avx512vl"), always_inline)) inline void add_pair(
    __m512d (&pair_sum)[COUNT], const __m512i (&pair_index)[READ], const double *w, __m512d difference) {
  __m512d low, high;
  load_pair_weights<WINDOW, MASKED>(w, low, high);
  if constexpr (OUT == Output::trace) {
    __m512d trace = _mm512_setzero_pd();
    for (std::size_t s = 0; s < READ; ++s)
      trace = _mm512_add_pd(trace, pair_weight<WINDOW>(pair_index[s], low, high));
    pair_sum[0] = _mm512_add_pd(pair_sum[0], _mm512_mul_pd(trace, difference));
  } else {
    for (std::size_t s = 0; s < COUNT; ++s)
      pair_sum[s] = _mm512_add_pd(pair_sum[s],
                                  _mm512_mul_pd(pair_weight<WINDOW>(pair_index[s], low, high), difference));
  }
}

// write_lanes for the AVX-512 pass: in 1D and 2D, a target's value row and its gradient row
// each as one masked store (2D, 3 fields: 2 stores instead of 4). Nearly every row misses the
// cache (the caller's numbering scatters them), and fewer stores wait on their lines
// (doc/benchmarks.md).
template <std::size_t DIM, std::size_t FIELDS, Output OUT, std::size_t COUNT>
__attribute__((target("avx512f,avx512vl"), always_inline)) inline void write_rows_avx512(
    __m256d reference, __m256d (&sum)[COUNT], std::size_t i, std::size_t k, std::size_t first_field,
    double *out, double *out2) {
  if constexpr (OUT == Output::value_gradient && DIM <= 2) {
    constexpr __mmask8 row_mask = static_cast<__mmask8>((1u << FIELDS) - 1);
    const std::size_t first_row = i * k + first_field;
    if (out) _mm256_mask_storeu_pd(&out[first_row], row_mask, _mm256_add_pd(reference, sum[0]));
    if (out2) {
      if constexpr (DIM == 1) {
        _mm256_mask_storeu_pd(&out2[first_row], row_mask, sum[1]);
      } else {  // write_lanes' (x, y) of fields 0 and 1, then of fields 2 and 3, in one register
        const __m256d even = _mm256_unpacklo_pd(sum[1], sum[2]), odd = _mm256_unpackhi_pd(sum[1], sum[2]);
        const __m256d fields_01 = _mm256_permute2f128_pd(even, odd, 0x20);
        const __m256d fields_23 = _mm256_permute2f128_pd(even, odd, 0x31);
        constexpr __mmask8 gradient_mask = static_cast<__mmask8>((1u << (2 * FIELDS)) - 1);
        _mm512_mask_storeu_pd(&out2[first_row * 2], gradient_mask,
                              _mm512_insertf64x4(_mm512_castpd256_pd512(fields_01), fields_23, 1));
      }
    }
  } else {
    write_lanes<DIM, FIELDS, OUT>(reference, sum, i, k, first_field, out, out2);
  }
}

// The differences of entries e (low 4 lanes) and e + 1 (high 4 lanes), two to four fields each.
template <bool DIFFERENCED, std::size_t FIELDS>
__attribute__((target("avx512f,avx512vl"), always_inline)) inline __m512d pair_differences(
    const double *sorted_f, const StencilBlock &block, std::size_t e, __m512d reference_pair) {
  const __m512d fj =
      _mm512_insertf64x4(_mm512_castpd256_pd512(_mm256_loadu_pd(&sorted_f[block.neighbours[e] * FIELDS])),
                         _mm256_loadu_pd(&sorted_f[block.neighbours[e + 1] * FIELDS]), 1);
  return DIFFERENCED ? _mm512_sub_pd(fj, reference_pair) : fj;
}

template <std::size_t DIM, std::size_t ORDER, bool DIFFERENCED, std::size_t FIELDS, Output OUT>
__attribute__((target("avx512f,avx512vl"))) void apply_block_avx512(const StencilBlock &block,
                                                                    const index_t *target_order,
                                                                    const double *sorted_f, std::size_t k,
                                                                    std::size_t first_field, double *out,
                                                                    double *out2) {
  static_assert(FIELDS > 1 && FIELDS <= 4, "the fields of a slot are one 4-double load");
  constexpr std::size_t stride = plan_components(DIM, ORDER);
  constexpr std::size_t first = first_component<DIM, OUT>(), count = summed_components<DIM, OUT>();
  // The weights read per entry (a trace's are the Hessian's diagonal ones) and the doubles from
  // a pair's first weight to its last.
  constexpr std::size_t read = OUT == Output::trace ? DIM : count;
  constexpr std::size_t window = stride + (OUT == Output::trace ? hessian_components(DIM) : count);
  // pair_index[s]: lanes 0-3 take weight s of the first entry, lanes 4-7 weight s of the second.
  __m512i pair_index[read];
  for (std::size_t s = 0, diagonal = 0; s < read; ++s) {
    const long long component = static_cast<long long>(OUT == Output::trace ? diagonal : s);
    const long long second = component + static_cast<long long>(stride);
    pair_index[s] =
        _mm512_set_epi64(second, second, second, second, component, component, component, component);
    diagonal += DIM - s;  // the upper triangle's next diagonal weight
  }
  // Pairs that begin before whole_entries can read 8 (two loads: 16) doubles from their first weight.
  constexpr std::size_t loaded = window <= 8 ? 8 : 16;
  const std::size_t weights_size = block.neighbours.size() * stride;
  const std::size_t whole_entries =
      weights_size >= first + loaded ? (weights_size - first - loaded) / stride + 1 : 0;
  for (std::size_t p = 0; p < block.count; ++p) {
    const std::size_t slot = block.first_slot + p;
    const std::size_t reference_slot = block.reference.empty() ? slot : block.reference[p];
    const std::size_t begin = block.offsets[p], end = block.offsets[p + 1];
    const __m256d reference =
        DIFFERENCED ? _mm256_loadu_pd(&sorted_f[reference_slot * FIELDS]) : _mm256_setzero_pd();
    const __m512d reference_pair = _mm512_broadcast_f64x4(reference);
    __m512d pair_sum[count];
    for (std::size_t s = 0; s < count; ++s) pair_sum[s] = _mm512_setzero_pd();
    std::size_t e = begin;
    const std::size_t pairs_end = begin + (end - begin) / 2 * 2;
    // The pairs before whole_end read their weights unmasked, the block's last ones masked.
    const std::size_t whole_end = std::min(pairs_end, std::max(begin, whole_entries));
    for (; e < whole_end; e += 2)
      add_pair<DIM, OUT, window, false>(
          pair_sum, pair_index, &block.weights[e * stride + first],
          pair_differences<DIFFERENCED, FIELDS>(sorted_f, block, e, reference_pair));
    for (; e < pairs_end; e += 2)
      add_pair<DIM, OUT, window, true>(
          pair_sum, pair_index, &block.weights[e * stride + first],
          pair_differences<DIFFERENCED, FIELDS>(sorted_f, block, e, reference_pair));
    if (e < end) {  // the last entry of an odd count: the low lanes alone
      const __m512d fj = _mm512_zextpd256_pd512(_mm256_loadu_pd(&sorted_f[block.neighbours[e] * FIELDS]));
      const __m512d difference = DIFFERENCED ? _mm512_sub_pd(fj, reference_pair) : fj;
      const double *w = &block.weights[e * stride + first];
      if constexpr (OUT == Output::trace) {
        pair_sum[0] = _mm512_mask_add_pd(pair_sum[0], 0x0f, pair_sum[0],
                                         _mm512_mul_pd(_mm512_set1_pd(trace_weight<DIM>(w)), difference));
      } else {
        for (std::size_t s = 0; s < count; ++s)
          pair_sum[s] = _mm512_mask_add_pd(pair_sum[s], 0x0f, pair_sum[s],
                                           _mm512_mul_pd(_mm512_set1_pd(w[s]), difference));
      }
    }
    __m256d sum[count];  // the even entries' sums plus the odd ones'
    for (std::size_t s = 0; s < count; ++s)
      sum[s] = _mm256_add_pd(_mm512_castpd512_pd256(pair_sum[s]), _mm512_extractf64x4_pd(pair_sum[s], 1));
    write_rows_avx512<DIM, FIELDS, OUT>(reference, sum, target_order[slot], k, first_field, out, out2);
  }
}

struct Avx512 {
  static constexpr std::size_t min_fields = 2;
  template <std::size_t DIM, std::size_t ORDER, bool DIFFERENCED, std::size_t FIELDS, Output OUT>
  static constexpr BlockPass pass = &apply_block_avx512<DIM, ORDER, DIFFERENCED, FIELDS, OUT>;
};

}  // namespace
#if !defined(__clang__)
#pragma GCC diagnostic pop
#pragma GCC pop_options
#endif

BlockPass avx512_pass(const PassShape &shape) { return select_pass<Avx512>(shape); }
#else
BlockPass avx512_pass(const PassShape &) { return nullptr; }
#endif

}  // namespace ifpm::apply_pass
