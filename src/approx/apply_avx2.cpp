// apply's pass over a stencil block for AVX2 (4 doubles per register, no FMA), for every
// shape: apply_baseline.cpp's products and sums in the same order, four at a time.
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

// acc[r] += (the weights w[4r .. 4r + 3]) * difference for a field summed alone; the last
// register has TAIL weights, read MASKED or as 4 doubles (the caller knows they are readable).
template <std::size_t REGISTERS, std::size_t TAIL, bool MASKED>
__attribute__((target("avx2"))) inline void add_weights(__m256d *acc, const double *w, __m256d difference,
                                                        __m256i tail_mask) {
  for (std::size_t r = 0; r < REGISTERS; ++r) {
    const __m256d weights = MASKED && r + 1 == REGISTERS && TAIL < 4
                                ? _mm256_maskload_pd(w + 4 * r, tail_mask)
                                : _mm256_loadu_pd(w + 4 * r);
    acc[r] = _mm256_add_pd(acc[r], _mm256_mul_pd(weights, difference));
  }
}

// partial[s] += (entry e's weight s) * (its differences, two to four fields side by side): one
// 4-double load from the gathered copy (lanes past FIELDS hold the next slot's values or the
// padding, and are not written), times each weight broadcast.
template <std::size_t DIM, std::size_t ORDER, bool DIFFERENCED, std::size_t FIELDS, Output OUT>
__attribute__((target("avx2"), always_inline)) inline void add_entry_fields(const StencilBlock &block,
                                                                            const double *sorted_f,
                                                                            __m256d reference, std::size_t e,
                                                                            __m256d *partial) {
  constexpr std::size_t stride = plan_components(DIM, ORDER);
  constexpr std::size_t first = first_component<DIM, OUT>(), count = summed_components<DIM, OUT>();
  const __m256d fj = _mm256_loadu_pd(&sorted_f[block.neighbours[e] * FIELDS]);
  // f_j - 0 is f_j to the bit, so a plan that is not differenced skips the subtraction.
  const __m256d difference = DIFFERENCED ? _mm256_sub_pd(fj, reference) : fj;
  const double *w = &block.weights[e * stride + first];
  if constexpr (OUT == Output::trace) {
    partial[0] = _mm256_add_pd(partial[0], _mm256_mul_pd(_mm256_set1_pd(trace_weight<DIM>(w)), difference));
  } else {
    for (std::size_t s = 0; s < count; ++s)
      partial[s] = _mm256_add_pd(partial[s], _mm256_mul_pd(_mm256_set1_pd(w[s]), difference));
  }
}

// Two to four fields of one target on AVX2: one register per weight and partial sum (the even
// and the odd entries, apply_block's order).
template <std::size_t DIM, std::size_t ORDER, bool DIFFERENCED, std::size_t FIELDS, Output OUT>
__attribute__((target("avx2"))) inline void apply_target_fields(
    const StencilBlock &block, const double *sorted_f, std::size_t i, std::size_t reference_slot,
    std::size_t begin, std::size_t end, std::size_t k, std::size_t first_field, double *out, double *out2) {
  static_assert(FIELDS > 1 && FIELDS <= 4, "the fields of a slot are one 4-double load");
  constexpr std::size_t count = summed_components<DIM, OUT>();
  const __m256d reference =
      DIFFERENCED ? _mm256_loadu_pd(&sorted_f[reference_slot * FIELDS]) : _mm256_setzero_pd();
  __m256d sum[count], odd_sum[count];
  for (std::size_t s = 0; s < count; ++s) sum[s] = odd_sum[s] = _mm256_setzero_pd();
  std::size_t e = begin;
  const std::size_t pairs_end = begin + (end - begin) / 2 * 2;
  for (; e < pairs_end; e += 2) {
    add_entry_fields<DIM, ORDER, DIFFERENCED, FIELDS, OUT>(block, sorted_f, reference, e, sum);
    add_entry_fields<DIM, ORDER, DIFFERENCED, FIELDS, OUT>(block, sorted_f, reference, e + 1, odd_sum);
  }
  if (e < end) add_entry_fields<DIM, ORDER, DIFFERENCED, FIELDS, OUT>(block, sorted_f, reference, e, sum);
  for (std::size_t s = 0; s < count; ++s) sum[s] = _mm256_add_pd(sum[s], odd_sum[s]);
  write_lanes<DIM, FIELDS, OUT>(reference, sum, i, k, first_field, out, out2);
}

// apply_block for AVX2: the same products and sums in the same order, four at a time.
//  - One field: an entry's weights side by side (value and gradient: 2 to 4 lanes, a 3D
//    Hessian's 6 in two registers), times the field's difference broadcast, in two sets of
//    registers (the even and the odd entries); a trace (one weight per entry) stays scalar.
//  - Two to four fields: apply_target_fields.
// Separate multiply and add instructions (no FMA in the target), as in the baseline code.
template <std::size_t DIM, std::size_t ORDER, bool DIFFERENCED, std::size_t FIELDS, Output OUT>
__attribute__((target("avx2"))) void apply_block_avx2(const StencilBlock &block, const index_t *target_order,
                                                      const double *sorted_f, std::size_t k,
                                                      std::size_t first_field, double *out, double *out2) {
  constexpr std::size_t stride = plan_components(DIM, ORDER);
  constexpr std::size_t first = first_component<DIM, OUT>(), count = summed_components<DIM, OUT>();
  constexpr std::size_t registers = (count + 3) / 4;  // one field
  // One field: the lanes of the last register of weights that are loaded (the next entry's
  // weights and the end of the array stay unread).
  constexpr std::size_t tail = count - 4 * (registers - 1);
  [[maybe_unused]] const __m256i tail_mask =
      _mm256_setr_epi64x(tail > 0 ? -1 : 0, tail > 1 ? -1 : 0, tail > 2 ? -1 : 0, tail > 3 ? -1 : 0);
  // One field: the entries before whole_entries have 4 doubles readable in their last register
  // (the next entry's weights), so only the block's last one or two take the masked load, which
  // made the whole pass slower than the baseline one on this machine (Zen 5).
  constexpr std::size_t read_past_entry = first + 4 * registers;
  const std::size_t weights_size = block.neighbours.size() * stride;
  [[maybe_unused]] const std::size_t whole_entries =
      weights_size >= read_past_entry ? (weights_size - read_past_entry) / stride + 1 : 0;
  for (std::size_t p = 0; p < block.count; ++p) {
    const std::size_t slot = block.first_slot + p;
    const std::size_t i = target_order[slot];
    const std::size_t reference_slot = block.reference.empty() ? slot : block.reference[p];
    const std::size_t begin = block.offsets[p], end = block.offsets[p + 1];
    if constexpr (FIELDS == 1) {
      const double reference[1] = {DIFFERENCED ? sorted_f[reference_slot] : 0.0};
      double sum[1][count] = {};
      const auto difference = [&](std::size_t e) { return sorted_f[block.neighbours[e]] - reference[0]; };
      if constexpr (OUT == Output::trace) {
        double odd_sum = 0;
        const auto product = [&](std::size_t e) {
          return trace_weight<DIM>(&block.weights[e * stride + first]) * difference(e);
        };
        std::size_t e = begin;
        const std::size_t pairs_end = begin + (end - begin) / 2 * 2;
        for (; e < pairs_end; e += 2) {
          sum[0][0] += product(e);
          odd_sum += product(e + 1);
        }
        if (e < end) sum[0][0] += product(e);
        sum[0][0] += odd_sum;
      } else {
        __m256d acc[registers], odd_acc[registers];
        for (std::size_t r = 0; r < registers; ++r) acc[r] = odd_acc[r] = _mm256_setzero_pd();
        const std::size_t whole_end = std::min(end, std::max(begin, whole_entries));
        std::size_t e = begin;
        const std::size_t pairs_end = begin + (whole_end - begin) / 2 * 2;
        for (; e < pairs_end; e += 2) {
          add_weights<registers, tail, false>(acc, &block.weights[e * stride + first],
                                              _mm256_set1_pd(difference(e)), tail_mask);
          add_weights<registers, tail, false>(odd_acc, &block.weights[(e + 1) * stride + first],
                                              _mm256_set1_pd(difference(e + 1)), tail_mask);
        }
        if (e < whole_end) {  // the last entry of an odd count (a first one of a pair)
          add_weights<registers, tail, false>(acc, &block.weights[e * stride + first],
                                              _mm256_set1_pd(difference(e)), tail_mask);
          ++e;
        }
        for (; e < end; ++e) {  // the block's last entries: the masked load
          const double *w = &block.weights[e * stride + first];
          const __m256d d = _mm256_set1_pd(difference(e));
          if ((e - begin) % 2 == 0)
            add_weights<registers, tail, true>(acc, w, d, tail_mask);
          else
            add_weights<registers, tail, true>(odd_acc, w, d, tail_mask);
        }
        alignas(32) double lanes[4 * registers];
        for (std::size_t r = 0; r < registers; ++r)
          _mm256_store_pd(&lanes[4 * r], _mm256_add_pd(acc[r], odd_acc[r]));
        for (std::size_t s = 0; s < count; ++s) sum[0][s] = lanes[s];
      }
      write_target<DIM, 1, OUT>(reference, sum, i, k, first_field, out, out2);
    } else {
      apply_target_fields<DIM, ORDER, DIFFERENCED, FIELDS, OUT>(block, sorted_f, i, reference_slot, begin,
                                                                end, k, first_field, out, out2);
    }
  }
}

struct Avx2 {
  static constexpr std::size_t min_fields = 1;
  template <std::size_t DIM, std::size_t ORDER, bool DIFFERENCED, std::size_t FIELDS, Output OUT>
  static constexpr BlockPass pass = &apply_block_avx2<DIM, ORDER, DIFFERENCED, FIELDS, OUT>;
};

}  // namespace

BlockPass avx2_pass(const PassShape &shape) { return select_pass<Avx2>(shape); }
#else
BlockPass avx2_pass(const PassShape &) { return nullptr; }
#endif

}  // namespace ifpm::apply_pass
