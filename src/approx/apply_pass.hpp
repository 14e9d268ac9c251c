// apply's passes over the stencil blocks, one file per instruction set (apply_baseline.cpp,
// apply_avx2.cpp, apply_avx512.cpp), as apply.cpp (the dispatch) sees them: what a pass writes,
// which weights of an entry it reads, the scalar write of a target's sums, and how the dispatch
// asks each file for its pass of a given shape (dimension, order, differenced or not, fields,
// output). Internal to libifpm.
#ifndef IFPM_APPROX_APPLY_PASS_HPP
#define IFPM_APPROX_APPLY_PASS_HPP

#include <cstddef>

#include "approx/method.hpp"

namespace ifpm::apply_pass {

// What a pass writes: value and gradient (out = value, out2 = grad), the Hessian's upper
// triangle (out), or its trace (out).
enum class Output { value_gradient, hessian, trace };

// Internal linkage, as when the passes were one file: each pass's file inlines these as it did.
namespace {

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
// Always inlined: once the baseline pass sat alone in its file GCC called it instead.
template <std::size_t DIM, std::size_t FIELDS, Output OUT, std::size_t COUNT>
[[gnu::always_inline]] inline void write_target(const double (&reference)[FIELDS],
                                                const double (&sum)[FIELDS][COUNT], std::size_t i, std::size_t k,
                                                std::size_t first_field, double *out, double *out2) {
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

}  // namespace

// One pass over a block for FIELDS fields gathered as sorted_f[slot * FIELDS + c]; writes
// fields [first_field, first_field + FIELDS) of the k-field outputs (apply_baseline.cpp).
using BlockPass = void (*)(const StencilBlock &block, const index_t *target_order, const double *sorted_f,
                           std::size_t k, std::size_t first_field, double *out, double *out2);

// The compile-time shape of a pass, as the dispatch's templates know it.
struct PassShape {
  std::size_t dim, order;
  bool differenced;
  std::size_t fields;
  Output output;
};

// Each instruction set's pass of that shape: baseline x86-64; AVX2 (null unless
// IFPM_HAVE_AVX2_BUILD); AVX-512VL, for two to four fields only (null for one, or without the
// AVX2 build). The dispatch asks once per chunk of fields, not per block.
BlockPass baseline_pass(const PassShape &shape);
BlockPass avx2_pass(const PassShape &shape);
BlockPass avx512_pass(const PassShape &shape);

// For the three above: PASS::pass<DIM, ORDER, DIFFERENCED, FIELDS, OUT> for shape, the
// file's pass function instantiated for every shape apply runs (order 1 for value and
// gradient only), and for no FIELDS below PASS::min_fields.
template <class PASS, std::size_t DIM, std::size_t ORDER, bool DIFFERENCED, Output OUT>
BlockPass select_fields(std::size_t fields) {
  switch (fields) {
    case 1:
      if constexpr (PASS::min_fields <= 1)
        return PASS::template pass<DIM, ORDER, DIFFERENCED, 1, OUT>;
      else
        return nullptr;
    case 2: return PASS::template pass<DIM, ORDER, DIFFERENCED, 2, OUT>;
    case 3: return PASS::template pass<DIM, ORDER, DIFFERENCED, 3, OUT>;
    default: return PASS::template pass<DIM, ORDER, DIFFERENCED, 4, OUT>;
  }
}

template <class PASS, std::size_t DIM, bool DIFFERENCED, Output OUT>
BlockPass select_order(const PassShape &shape) {
  if constexpr (OUT == Output::value_gradient) {
    if (shape.order == 1) return select_fields<PASS, DIM, 1, DIFFERENCED, OUT>(shape.fields);
  }
  return select_fields<PASS, DIM, 2, DIFFERENCED, OUT>(shape.fields);
}

template <class PASS, bool DIFFERENCED, Output OUT>
BlockPass select_dim(const PassShape &shape) {
  switch (shape.dim) {
    case 1: return select_order<PASS, 1, DIFFERENCED, OUT>(shape);
    case 2: return select_order<PASS, 2, DIFFERENCED, OUT>(shape);
    default: return select_order<PASS, 3, DIFFERENCED, OUT>(shape);
  }
}

template <class PASS, Output OUT>
BlockPass select_differenced(const PassShape &shape) {
  return shape.differenced ? select_dim<PASS, true, OUT>(shape) : select_dim<PASS, false, OUT>(shape);
}

template <class PASS>
BlockPass select_pass(const PassShape &shape) {
  switch (shape.output) {
    case Output::value_gradient: return select_differenced<PASS, Output::value_gradient>(shape);
    case Output::hessian: return select_differenced<PASS, Output::hessian>(shape);
    default: return select_differenced<PASS, Output::trace>(shape);
  }
}

}  // namespace ifpm::apply_pass

#endif
