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
#include <algorithm>
#include <vector>

#include "approx/method.hpp"

namespace ifpm {
namespace {

// Fields summed together in one pass: 4 covers a 3D velocity plus a scalar, and keeps the
// sums (4 x 4 doubles) in registers.
constexpr std::size_t max_chunk = 4;

// What a pass writes: value and gradient (out = value, out2 = grad), the Hessian's upper
// triangle (out), or its trace (out).
enum class Output { value_gradient, hessian, trace };

// The calling thread's gathered copy of f, one buffer whatever the chunk size.
double *gather_buffer(std::size_t size) {
  thread_local std::vector<double> gathered;
  if (gathered.size() < size) gathered.resize(size);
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

// One pass over a block for FIELDS fields gathered as sorted_f[slot * FIELDS + c]; writes
// fields [first_field, first_field + FIELDS) of the k-field outputs.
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
        double trace_weight = 0;  // the diagonal of the upper triangle: xx, yy, zz
        for (std::size_t a = 0, diagonal = 0; a < DIM; diagonal += DIM - a, ++a) trace_weight += w[diagonal];
        for (std::size_t c = 0; c < FIELDS; ++c) sum[c][0] += trace_weight * (fj[c] - reference[c]);
      } else {
        for (std::size_t c = 0; c < FIELDS; ++c) {
          const double difference = fj[c] - reference[c];
          for (std::size_t s = 0; s < count; ++s) sum[c][s] += w[s] * difference;
        }
      }
    }
    for (std::size_t c = 0; c < FIELDS; ++c) {
      const std::size_t row = i * k + first_field + c;
      if constexpr (OUT == Output::value_gradient) {
        if (out) out[row] = reference[c] + sum[c][0];
        if (out2)
          for (std::size_t d = 0; d < DIM; ++d) out2[row * DIM + d] = sum[c][1 + d];
      } else {
        for (std::size_t s = 0; s < count; ++s) out[row * count + s] = sum[c][s];
      }
    }
  }
}

template <std::size_t DIM, std::size_t ORDER, bool DIFFERENCED, std::size_t FIELDS, Output OUT>
void apply_chunk(const ifpm_approx &a, std::size_t k, std::size_t first_field, const double *f, double *out,
                 double *out2) {
  const std::vector<StencilBlock> &blocks = a.plan.blocks;
  const std::vector<index_t> &order = a.plan.order;
  double *sorted_f = gather_buffer(order.size() * FIELDS);
#pragma omp parallel num_threads(thread_count(a.settings, blocks.size()))
  {
#pragma omp for schedule(static)
    for (std::size_t s = 0; s < order.size(); ++s)
      for (std::size_t c = 0; c < FIELDS; ++c) sorted_f[s * FIELDS + c] = f[order[s] * k + first_field + c];
#pragma omp for schedule(static)
    for (std::size_t b = 0; b < blocks.size(); ++b)
      apply_block<DIM, ORDER, DIFFERENCED, FIELDS, OUT>(blocks[b], a.plan.targets_order(), sorted_f, k,
                                                        first_field, out, out2);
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
