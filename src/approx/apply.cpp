// Apply for every method: f (at the sources) is gathered into the plan's spatial order, then one
// pass over the target stencils reads the weights once and sums each stencil in a fixed order
// (deterministic for any thread count). Differenced plans (FPM, IFPM) hold weights for
// f_j - f_ref, ref being the target itself or, at a point that is no particle, its nearest
// source. The gathered copy lives in a per-thread buffer that grows once and is then reused, so
// apply allocates nothing after its first call in a thread, and concurrent calls on one const
// approximator never share it.
//
// The order of a stencil's sum, on every build and for every output: the entries in pairs from
// the first, the first entry of each pair into one partial sum and the second into another (each
// from +0, in entry order), then the first partial sum plus the second, and for a value f_ref
// plus that. It is the AVX-512 pass's order (one pair per 512-bit register), and it halves the
// chain of dependent additions of the other passes.
//
// Several fields (apply_many) are taken in chunks of up to max_chunk fields: one pass over the
// weights per chunk, each field summed in the same order as a single apply, so that the
// results equal k separate applies bit for bit.
//
// A plan of order 2 stores 1 + dim + dim(dim+1)/2 weights per entry (value, gradient, Hessian
// upper triangle). Its value and gradient are summed exactly as at order 1 (the Hessian weights
// are skipped, not summed), its Hessian or the Hessian's trace in passes of their own.
//
// The pass is bound by instructions and by the writes of the outputs (each target's rows lie
// anywhere in the caller's numbering) more than by reading the weights (about 18 entries per
// particle in 2D), so it is built twice: for baseline x86-64 (what the library targets) and for
// AVX2 (4 doubles per register), and its part for several fields a third time for AVX-512VL
// (two entries of 4 doubles per 512-bit register), chosen at run time once per process
// (core/simd.hpp; IFPM_SIMD=baseline or avx2 caps the choice). All do the same multiplications
// and additions in the same order in every lane, and none fuses a multiply with an add (AVX2 has
// no FMA; the AVX-512 build, which has, is compiled with contraction off), so their results are
// equal bit for bit.
#include <algorithm>
#include <vector>

#include "approx/method.hpp"
#include "core/simd.hpp"

#if IFPM_HAVE_AVX2_BUILD
#include <immintrin.h>
#endif

namespace ifpm {
namespace {

// Fields summed together in one pass: 4 covers a 3D velocity plus a scalar, and keeps the
// sums (4 x 4 doubles) in registers.
constexpr std::size_t max_chunk = 4;

// What a pass writes: value and gradient (out = value, out2 = grad), the Hessian's upper
// triangle (out), or its trace (out).
enum class Output { value_gradient, hessian, trace };

// Doubles after the gathered copy of f that the AVX2 pass may read: it loads the FIELDS values
// of a slot as one 4-double register, so the last slot's load reaches up to 3 doubles past it.
constexpr std::size_t gather_padding = 4;

// The calling thread's gathered copy of f, one buffer whatever the chunk size, with
// gather_padding zeros after its `size` values.
double *gather_buffer(std::size_t size) {
  thread_local std::vector<double> gathered;
  if (gathered.size() < size + gather_padding) gathered.resize(size + gather_padding);
  std::fill(gathered.begin() + static_cast<std::ptrdiff_t>(size),
            gathered.begin() + static_cast<std::ptrdiff_t>(size + gather_padding), 0.0);
  return gathered.data();
}

// How many slots ahead of the one it copies the gather asks for the caller's row of f (a read
// prefetch). The rows of consecutive slots lie anywhere in f (the caller's numbering), and the
// out-of-order window alone keeps too few of them in flight: at 10^6 random 2D points, three
// fields (24 MB of f, out of cache after a pass has streamed the plan's 500 MB) took 6 to 7 ms to
// gather, 3.3 ms with this (one field, 8 MB: 1.8 ms either way), so apply_many of 3 fields went
// from 56.4 to 52.0 ms against 32 ms for one (doc/benchmarks.md). 64 and 128 did as well; 16,
// half as well.
constexpr std::size_t gather_prefetch_distance = 64;

inline void prefetch_read(const double *p) {
#if defined(__GNUC__)
  __builtin_prefetch(p, 0, 0);
#else
  (void)p;
#endif
}

// Weights read per entry for each output: [FIRST, FIRST + COUNT) of the stride.
template <std::size_t DIM, Output OUT>
constexpr std::size_t first_component() {
  return OUT == Output::value_gradient ? 0 : DIM + 1;
}
template <std::size_t DIM, Output OUT>
constexpr std::size_t summed_components() {
  return OUT == Output::value_gradient ? DIM + 1 : OUT == Output::hessian ? hessian_components(DIM) : 1;
}

// Writes target i's sums (sum[c][s] for field first_field + c) into the k-field outputs.
template <std::size_t DIM, std::size_t FIELDS, Output OUT, std::size_t COUNT>
inline void write_target(const double (&reference)[FIELDS], const double (&sum)[FIELDS][COUNT], std::size_t i,
                         std::size_t k, std::size_t first_field, double *out, double *out2) {
  for (std::size_t c = 0; c < FIELDS; ++c) {
    const std::size_t row = i * k + first_field + c;
    if constexpr (OUT == Output::value_gradient) {
      if (out) out[row] = reference[c] + sum[c][0];
      if (out2)
        for (std::size_t d = 0; d < DIM; ++d) out2[row * DIM + d] = sum[c][1 + d];
    } else {
      for (std::size_t s = 0; s < COUNT; ++s) out[row * COUNT + s] = sum[c][s];
    }
  }
}

// The sum of the diagonal weights of an upper triangle (xx, yy, zz), in this order from 0.
template <std::size_t DIM>
inline double trace_weight(const double *w) {
  double trace = 0;
  for (std::size_t a = 0, diagonal = 0; a < DIM; diagonal += DIM - a, ++a) trace += w[diagonal];
  return trace;
}

// One pass over a block for FIELDS fields gathered as sorted_f[slot * FIELDS + c]; writes
// fields [first_field, first_field + FIELDS) of the k-field outputs. Baseline x86-64.
//
// Every pass, on every build, sums a stencil in pairs: the entries begin, begin + 2, ... into one
// partial sum and begin + 1, begin + 3, ... into another, each in entry order from +0, then the
// first partial sum plus the second (and, for the value of a differenced plan, f_ref plus that).
// The AVX-512 pass keeps the two entries of a pair in the two halves of one 512-bit register;
// the other passes follow its order, so that every pass and every field count give the same bits.
template <std::size_t DIM, std::size_t ORDER, bool DIFFERENCED, std::size_t FIELDS, Output OUT>
void apply_block(const StencilBlock &block, const index_t *target_order, const double *sorted_f,
                 std::size_t k, std::size_t first_field, double *out, double *out2) {
  constexpr std::size_t stride = plan_components(DIM, ORDER);
  constexpr std::size_t first = first_component<DIM, OUT>(), count = summed_components<DIM, OUT>();
  for (std::size_t p = 0; p < block.count; ++p) {
    const std::size_t slot = block.first_slot + p;
    const std::size_t i = target_order[slot];  // the caller's index
    // The source the weights are relative to: the target itself in a full init.
    const std::size_t reference_slot = block.reference.empty() ? slot : block.reference[p];
    double reference[FIELDS], sum[FIELDS][count] = {}, odd_sum[FIELDS][count] = {};
    for (std::size_t c = 0; c < FIELDS; ++c)
      reference[c] = DIFFERENCED ? sorted_f[reference_slot * FIELDS + c] : 0.0;
    // Entry e's products added to partial (the even or the odd entries' sums).
    const auto add_entry = [&](std::size_t e, double(&partial)[FIELDS][count]) {
      const double *fj = &sorted_f[block.neighbours[e] * FIELDS];
      const double *w = &block.weights[e * stride + first];
      if constexpr (OUT == Output::trace) {
        const double trace = trace_weight<DIM>(w);
        for (std::size_t c = 0; c < FIELDS; ++c) partial[c][0] += trace * (fj[c] - reference[c]);
      } else {
        for (std::size_t c = 0; c < FIELDS; ++c) {
          const double difference = fj[c] - reference[c];
          for (std::size_t s = 0; s < count; ++s) partial[c][s] += w[s] * difference;
        }
      }
    };
    const std::size_t begin = block.offsets[p], end = block.offsets[p + 1];
    std::size_t e = begin;
    const std::size_t pairs_end = begin + (end - begin) / 2 * 2;
    for (; e < pairs_end; e += 2) {
      add_entry(e, sum);
      add_entry(e + 1, odd_sum);
    }
    if (e < end) add_entry(e, sum);
    for (std::size_t c = 0; c < FIELDS; ++c)
      for (std::size_t s = 0; s < count; ++s) sum[c][s] += odd_sum[c][s];
    write_target<DIM, FIELDS, OUT>(reference, sum, i, k, first_field, out, out2);
  }
}

#if IFPM_HAVE_AVX2_BUILD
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
// lie anywhere in memory (the caller's numbering), and at 10^6 random 2D points writing them is
// about 40 % of the time of three fields in one pass (doc/benchmarks.md).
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
// cache (the caller's numbering scatters them), and fewer stores waiting on their lines took
// apply_many of 3 fields from 52.9 to 50.7 ms at 10^6 random 2D points (doc/benchmarks.md).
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
#if !defined(__clang__)
#pragma GCC diagnostic pop
#pragma GCC pop_options
#endif
#endif

template <std::size_t DIM, std::size_t ORDER, bool DIFFERENCED, std::size_t FIELDS, Output OUT>
void apply_chunk(const Approximator &a, std::size_t k, std::size_t first_field, const double *f, double *out,
                 double *out2) {
  const std::vector<StencilBlock> &blocks = a.plan.blocks;
  const std::vector<index_t> &order = a.plan.order;
  double *sorted_f = gather_buffer(order.size() * FIELDS);
  [[maybe_unused]] const bool avx2 = use_avx2(), avx512 = FIELDS > 1 && use_avx512();
#pragma omp parallel num_threads(thread_count(a.settings, blocks.size()))
  {
#pragma omp for schedule(static)
    for (std::size_t s = 0; s < order.size(); ++s) {
      if (s + gather_prefetch_distance < order.size()) {  // the row's first and last double
        const double *ahead = &f[order[s + gather_prefetch_distance] * k + first_field];
        prefetch_read(ahead);
        if constexpr (FIELDS > 1) prefetch_read(ahead + FIELDS - 1);
      }
      for (std::size_t c = 0; c < FIELDS; ++c) sorted_f[s * FIELDS + c] = f[order[s] * k + first_field + c];
    }
#pragma omp for schedule(static)
    for (std::size_t b = 0; b < blocks.size(); ++b) {
#if IFPM_HAVE_AVX2_BUILD
      if constexpr (FIELDS > 1) {
        if (avx512) {
          apply_block_avx512<DIM, ORDER, DIFFERENCED, FIELDS, OUT>(blocks[b], a.plan.targets_order(),
                                                                   sorted_f, k, first_field, out, out2);
          continue;
        }
      }
      if (avx2) {
        apply_block_avx2<DIM, ORDER, DIFFERENCED, FIELDS, OUT>(blocks[b], a.plan.targets_order(), sorted_f, k,
                                                               first_field, out, out2);
        continue;
      }
#endif
      apply_block<DIM, ORDER, DIFFERENCED, FIELDS, OUT>(blocks[b], a.plan.targets_order(), sorted_f, k,
                                                        first_field, out, out2);
    }
  }
}

template <std::size_t DIM, std::size_t ORDER, bool DIFFERENCED, Output OUT>
void apply_fields(const Approximator &a, std::size_t k, const double *f, double *out, double *out2) {
  for (std::size_t first = 0; first < k; first += max_chunk) {
    switch (std::min(max_chunk, k - first)) {
      case 1: apply_chunk<DIM, ORDER, DIFFERENCED, 1, OUT>(a, k, first, f, out, out2); break;
      case 2: apply_chunk<DIM, ORDER, DIFFERENCED, 2, OUT>(a, k, first, f, out, out2); break;
      case 3: apply_chunk<DIM, ORDER, DIFFERENCED, 3, OUT>(a, k, first, f, out, out2); break;
      default: apply_chunk<DIM, ORDER, DIFFERENCED, 4, OUT>(a, k, first, f, out, out2); break;
    }
  }
}

template <std::size_t DIM, bool DIFFERENCED, Output OUT>
void apply_order(const Approximator &a, std::size_t k, const double *f, double *out, double *out2) {
  if constexpr (OUT == Output::value_gradient) {
    if (a.plan.taylor_order == 1) return apply_fields<DIM, 1, DIFFERENCED, OUT>(a, k, f, out, out2);
  }
  apply_fields<DIM, 2, DIFFERENCED, OUT>(a, k, f, out, out2);
}

template <bool DIFFERENCED, Output OUT>
void apply_dim(const Approximator &a, std::size_t k, const double *f, double *out, double *out2) {
  switch (a.plan.dim) {
    case 1: apply_order<1, DIFFERENCED, OUT>(a, k, f, out, out2); break;
    case 2: apply_order<2, DIFFERENCED, OUT>(a, k, f, out, out2); break;
    default: apply_order<3, DIFFERENCED, OUT>(a, k, f, out, out2); break;
  }
}

template <Output OUT>
void apply_output(const Approximator &a, std::size_t k, const double *f, double *out, double *out2) {
  if (a.type->differenced)
    apply_dim<true, OUT>(a, k, f, out, out2);
  else
    apply_dim<false, OUT>(a, k, f, out, out2);
}

}  // namespace

void apply_plan(const Approximator &a, std::size_t k, const double *f, double *value, double *grad) {
  apply_output<Output::value_gradient>(a, k, f, value, grad);
}

void apply_plan_hessian(const Approximator &a, std::size_t k, const double *f, double *hess) {
  apply_output<Output::hessian>(a, k, f, hess, nullptr);
}

void apply_plan_hessian_trace(const Approximator &a, std::size_t k, const double *f, double *trace) {
  apply_output<Output::trace>(a, k, f, trace, nullptr);
}

}  // namespace ifpm

// The choice of build is apply's above all (FPM's init follows it): the query lives here.
extern "C" IFPM_API const char *ifpm_simd_path(void) {
  return ifpm::simd_level_name(ifpm::simd_level());
}
