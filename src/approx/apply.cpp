// Apply for every method: f (at the sources) is gathered into the plan's spatial order, then one
// pass over the target stencils reads the weights once and sums each stencil in a fixed order
// (deterministic for any thread count). Differenced plans (FPM, IFPM) hold weights for
// f_j - f_ref, ref being the target itself or, at a point that is no particle, its nearest
// source. The gathered copy lives in a per-thread buffer that grows once and is then reused, so
// apply allocates nothing after its first call in a thread, and concurrent calls on one const
// approximator never share it.
//
// Several fields (apply_many) are taken in chunks of up to max_chunk fields: one pass over the
// weights per chunk, each field summed in the same order as a single apply, so that the
// results equal k separate applies bit for bit.
//
// A plan of order 2 stores 1 + dim + dim(dim+1)/2 weights per entry (value, gradient, Hessian
// upper triangle). Its value and gradient are summed exactly as at order 1 (the Hessian weights
// are skipped, not summed), its Hessian or the Hessian's trace in passes of their own.
//
// The pass is bound by instructions, not memory (about 18 entries per particle in 2D), so it is
// built twice: for baseline x86-64 (what the library targets) and for AVX2 (4 doubles per
// register), and its part for several fields a third time for AVX-512VL (still 4 doubles per
// register), chosen at run time once per process (core/simd.hpp; IFPM_SIMD=baseline or avx2
// caps the choice). All do the same multiplications and additions in the same order in every
// lane, and none fuses a multiply with an add (AVX2 has no FMA; the AVX-512 build, which has, is
// compiled with contraction off), so their results are equal bit for bit.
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
    double reference[FIELDS], sum[FIELDS][count] = {};
    for (std::size_t c = 0; c < FIELDS; ++c)
      reference[c] = DIFFERENCED ? sorted_f[reference_slot * FIELDS + c] : 0.0;
    for (std::size_t e = block.offsets[p]; e < block.offsets[p + 1]; ++e) {
      const double *fj = &sorted_f[block.neighbours[e] * FIELDS];
      const double *w = &block.weights[e * stride + first];
      if constexpr (OUT == Output::trace) {
        const double trace = trace_weight<DIM>(w);
        for (std::size_t c = 0; c < FIELDS; ++c) sum[c][0] += trace * (fj[c] - reference[c]);
      } else {
        for (std::size_t c = 0; c < FIELDS; ++c) {
          const double difference = fj[c] - reference[c];
          for (std::size_t s = 0; s < count; ++s) sum[c][s] += w[s] * difference;
        }
      }
    }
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

// Two to four fields of one target: their differences side by side (one 4-double load from the
// gathered copy; lanes past FIELDS hold the next slot's values or the padding, and are not
// written), times each weight broadcast, one register per weight. Separate multiply and add
// instructions, as in the baseline code; the loop over the entries is unrolled twice (a tenth
// fewer instructions; each sum still takes the entries one after the other).
//
// One source for two builds: this function has the AVX2 target and is always inlined, and an
// inlined body is compiled for its caller's target (which must include the callee's). Inlined
// in apply_block_avx2 it is AVX2 code; in apply_block_avx512 it is AVX-512VL code, whose multiply
// takes the broadcast weight as its memory operand (vmulpd's m64{1to4}) instead of after a
// vbroadcastsd: one instruction fewer per weight and entry.
template <std::size_t DIM, std::size_t ORDER, bool DIFFERENCED, std::size_t FIELDS, Output OUT>
__attribute__((target("avx2"), always_inline)) inline void apply_target_fields(
    const StencilBlock &block, const double *sorted_f, std::size_t i, std::size_t reference_slot,
    std::size_t begin, std::size_t end, std::size_t k, std::size_t first_field, double *out, double *out2) {
  static_assert(FIELDS > 1 && FIELDS <= 4, "the fields of a slot are one 4-double load");
  constexpr std::size_t stride = plan_components(DIM, ORDER);
  constexpr std::size_t first = first_component<DIM, OUT>(), count = summed_components<DIM, OUT>();
  const __m256d reference =
      DIFFERENCED ? _mm256_loadu_pd(&sorted_f[reference_slot * FIELDS]) : _mm256_setzero_pd();
  __m256d acc[count];
  for (std::size_t r = 0; r < count; ++r) acc[r] = _mm256_setzero_pd();
#pragma GCC unroll 2
  for (std::size_t e = begin; e < end; ++e) {
    const __m256d fj = _mm256_loadu_pd(&sorted_f[block.neighbours[e] * FIELDS]);
    // f_j - 0 is f_j to the bit, so a plan that is not differenced skips the subtraction.
    const __m256d difference = DIFFERENCED ? _mm256_sub_pd(fj, reference) : fj;
    const double *w = &block.weights[e * stride + first];
    if constexpr (OUT == Output::trace) {
      acc[0] = _mm256_add_pd(acc[0], _mm256_mul_pd(_mm256_set1_pd(trace_weight<DIM>(w)), difference));
    } else {
      // set1 of a double in memory (not the builtin _mm256_broadcast_sd): what AVX-512 folds
      // into the multiply, and a vbroadcastsd on AVX2 as before.
      for (std::size_t s = 0; s < count; ++s)
        acc[s] = _mm256_add_pd(acc[s], _mm256_mul_pd(_mm256_set1_pd(w[s]), difference));
    }
  }
  // write_target's outputs, read from the lanes: the value f_ref + sum added lane by lane.
  if constexpr (OUT == Output::value_gradient) acc[0] = _mm256_add_pd(reference, acc[0]);
  alignas(32) double lanes[count][4];
  for (std::size_t s = 0; s < count; ++s) _mm256_store_pd(lanes[s], acc[s]);
  for (std::size_t c = 0; c < FIELDS; ++c) {
    const std::size_t row = i * k + first_field + c;
    if constexpr (OUT == Output::value_gradient) {
      if (out) out[row] = lanes[0][c];
      if (out2)
        for (std::size_t d = 0; d < DIM; ++d) out2[row * DIM + d] = lanes[1 + d][c];
    } else {
      for (std::size_t s = 0; s < count; ++s) out[row * count + s] = lanes[s][c];
    }
  }
}

// apply_block for AVX2: the same products and sums in the same order, four at a time.
//  - One field: an entry's weights side by side (value and gradient: 2 to 4 lanes, a 3D
//    Hessian's 6 in two registers), times the field's difference broadcast; a trace (one weight
//    per entry) stays scalar.
//  - Two to four fields: apply_target_fields.
// Separate multiply and add instructions (no FMA in the target), as in the baseline code. The
// loops over the entries are unrolled twice (a tenth fewer instructions; each sum still takes
// the entries one after the other).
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
      if constexpr (OUT == Output::trace) {
        for (std::size_t e = begin; e < end; ++e)
          sum[0][0] += trace_weight<DIM>(&block.weights[e * stride + first]) *
                       (sorted_f[block.neighbours[e]] - reference[0]);
      } else {
        __m256d acc[registers];
        for (std::size_t r = 0; r < registers; ++r) acc[r] = _mm256_setzero_pd();
        const std::size_t whole_end = std::min(end, std::max(begin, whole_entries));
#pragma GCC unroll 2
        for (std::size_t e = begin; e < whole_end; ++e)
          add_weights<registers, tail, false>(acc, &block.weights[e * stride + first],
                                              _mm256_set1_pd(sorted_f[block.neighbours[e]] - reference[0]),
                                              tail_mask);
        for (std::size_t e = whole_end; e < end; ++e)
          add_weights<registers, tail, true>(acc, &block.weights[e * stride + first],
                                             _mm256_set1_pd(sorted_f[block.neighbours[e]] - reference[0]),
                                             tail_mask);
        alignas(32) double lanes[4 * registers];
        for (std::size_t r = 0; r < registers; ++r) _mm256_store_pd(&lanes[4 * r], acc[r]);
        for (std::size_t s = 0; s < count; ++s) sum[0][s] = lanes[s];
      }
      write_target<DIM, 1, OUT>(reference, sum, i, k, first_field, out, out2);
    } else {
      apply_target_fields<DIM, ORDER, DIFFERENCED, FIELDS, OUT>(block, sorted_f, i, reference_slot, begin,
                                                                end, k, first_field, out, out2);
    }
  }
}

// apply_block for two to four fields on AVX-512VL, on 256-bit registers (apply_target_fields).
// AVX-512F has FMA instructions, and a multiply followed by an add could be contracted into one,
// which rounds once instead of twice: contraction is off for this function (with Clang, to the
// end of the file). With GCC's fp-contract=fast here instead, the library has about 560 vfmadd
// and tests/test_simd_paths.c fails; with off, it has none.
#if defined(__clang__)
#pragma clang fp contract(off)
#else
#pragma GCC push_options
#pragma GCC optimize("fp-contract=off")
#endif
template <std::size_t DIM, std::size_t ORDER, bool DIFFERENCED, std::size_t FIELDS, Output OUT>
__attribute__((target("avx512f,avx512vl"))) void apply_block_avx512(const StencilBlock &block,
                                                                    const index_t *target_order,
                                                                    const double *sorted_f, std::size_t k,
                                                                    std::size_t first_field, double *out,
                                                                    double *out2) {
  for (std::size_t p = 0; p < block.count; ++p) {
    const std::size_t slot = block.first_slot + p;
    const std::size_t reference_slot = block.reference.empty() ? slot : block.reference[p];
    apply_target_fields<DIM, ORDER, DIFFERENCED, FIELDS, OUT>(
        block, sorted_f, target_order[slot], reference_slot, block.offsets[p], block.offsets[p + 1], k,
        first_field, out, out2);
  }
}
#if !defined(__clang__)
#pragma GCC pop_options
#endif
#endif

template <std::size_t DIM, std::size_t ORDER, bool DIFFERENCED, std::size_t FIELDS, Output OUT>
void apply_chunk(const ifpm_approx &a, std::size_t k, std::size_t first_field, const double *f, double *out,
                 double *out2) {
  const std::vector<StencilBlock> &blocks = a.plan.blocks;
  const std::vector<index_t> &order = a.plan.order;
  double *sorted_f = gather_buffer(order.size() * FIELDS);
  [[maybe_unused]] const bool avx2 = use_avx2(), avx512 = FIELDS > 1 && use_avx512();
#pragma omp parallel num_threads(thread_count(a.settings, blocks.size()))
  {
#pragma omp for schedule(static)
    for (std::size_t s = 0; s < order.size(); ++s)
      for (std::size_t c = 0; c < FIELDS; ++c) sorted_f[s * FIELDS + c] = f[order[s] * k + first_field + c];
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
void apply_fields(const ifpm_approx &a, std::size_t k, const double *f, double *out, double *out2) {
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
void apply_order(const ifpm_approx &a, std::size_t k, const double *f, double *out, double *out2) {
  if constexpr (OUT == Output::value_gradient) {
    if (a.plan.taylor_order == 1) return apply_fields<DIM, 1, DIFFERENCED, OUT>(a, k, f, out, out2);
  }
  apply_fields<DIM, 2, DIFFERENCED, OUT>(a, k, f, out, out2);
}

template <bool DIFFERENCED, Output OUT>
void apply_dim(const ifpm_approx &a, std::size_t k, const double *f, double *out, double *out2) {
  switch (a.plan.dim) {
    case 1: apply_order<1, DIFFERENCED, OUT>(a, k, f, out, out2); break;
    case 2: apply_order<2, DIFFERENCED, OUT>(a, k, f, out, out2); break;
    default: apply_order<3, DIFFERENCED, OUT>(a, k, f, out, out2); break;
  }
}

template <Output OUT>
void apply_output(const ifpm_approx &a, std::size_t k, const double *f, double *out, double *out2) {
  if (a.type->differenced)
    apply_dim<true, OUT>(a, k, f, out, out2);
  else
    apply_dim<false, OUT>(a, k, f, out, out2);
}

}  // namespace

void apply_plan(const ifpm_approx &a, std::size_t k, const double *f, double *value, double *grad) {
  apply_output<Output::value_gradient>(a, k, f, value, grad);
}

void apply_plan_hessian(const ifpm_approx &a, std::size_t k, const double *f, double *hess) {
  apply_output<Output::hessian>(a, k, f, hess, nullptr);
}

void apply_plan_hessian_trace(const ifpm_approx &a, std::size_t k, const double *f, double *trace) {
  apply_output<Output::trace>(a, k, f, trace, nullptr);
}

}  // namespace ifpm
