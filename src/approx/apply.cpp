// Apply for every method: f (at the sources) is gathered into the plan's spatial order, then one
// pass over the target stencils reads the weights once and sums each stencil in a fixed order
// (deterministic for any thread count). Differenced plans (FPM, IFPM) hold weights for
// f_j - f_ref, ref being the target itself or, at a point that is no particle, its nearest source. The gathered copy lives in a per-thread buffer that grows once and is then
// reused, so apply allocates nothing after its first call in a thread, and concurrent calls
// on one const approximator never share it.
//
// Several fields (apply_many) are taken in chunks of up to max_chunk fields: one pass over the
// weights per chunk, each field summed in the same order as a single apply, so that the
// results equal k separate applies bit for bit.
#include <algorithm>
#include <cstring>
#include <vector>

#include "approx/method.hpp"

namespace ifpm {
namespace {

// Fields summed together in one pass: 4 covers a 3D velocity plus a scalar, and keeps the
// sums (4 x 4 doubles) in registers.
constexpr std::size_t max_chunk = 4;

// The calling thread's gathered copy of f, one buffer whatever the chunk size.
double *gather_buffer(std::size_t size) {
  thread_local std::vector<double> gathered;
  if (gathered.size() < size) gathered.resize(size);
  return gathered.data();
}

// Two doubles in one SSE2 register (GCC and clang vector extension). Lane-wise + and * are the
// scalar IEEE operations, so every field's sums are those of a single apply, bit for bit.
typedef double double2 __attribute__((vector_size(16)));

// Fields are gathered into lanes, padded to a whole number of double2 (3 fields take 4 lanes).
template <std::size_t FIELDS>
constexpr std::size_t lanes_for() {
  return FIELDS == 1 ? 1 : 2 * ((FIELDS + 1) / 2);
}

// One pass over a block for FIELDS fields gathered as sorted_f[slot * LANES + c]; writes
// fields [first_field, first_field + FIELDS) of the k-field outputs.
template <std::size_t DIM, bool DIFFERENCED, std::size_t FIELDS>
void apply_block(const StencilBlock &block, const index_t *target_order, const double *sorted_f, std::size_t k,
                 std::size_t first_field, double *value, double *grad) {
  constexpr std::size_t stride = DIM + 1, lanes = lanes_for<FIELDS>();
  for (std::size_t p = 0; p < block.count; ++p) {
    const std::size_t slot = block.first_slot + p;
    const std::size_t i = target_order[slot];  // the caller's index
    // The source the weights are relative to: the target itself in a full init.
    const std::size_t reference_slot = block.reference.empty() ? slot : block.reference[p];
    double out[stride][lanes];
    if constexpr (FIELDS == 1) {
      const double reference = DIFFERENCED ? sorted_f[reference_slot] : 0.0;
      double sum[stride] = {};
      for (std::size_t e = block.offsets[p]; e < block.offsets[p + 1]; ++e) {
        const double fj = sorted_f[block.neighbours[e]] - reference;
        const double *w = &block.weights[e * stride];
        for (std::size_t s = 0; s < stride; ++s) sum[s] += w[s] * fj;
      }
      out[0][0] = reference + sum[0];
      for (std::size_t s = 1; s < stride; ++s) out[s][0] = sum[s];
    } else {
      // Several fields: the products of a weight with two fields at once (measured: scalar
      // code took 2.6x the instructions of one apply for 3 fields).
      constexpr std::size_t vectors = lanes / 2;
      double2 reference[vectors] = {}, sum[stride][vectors] = {};
      if (DIFFERENCED) std::memcpy(reference, &sorted_f[reference_slot * lanes], sizeof reference);
      for (std::size_t e = block.offsets[p]; e < block.offsets[p + 1]; ++e) {
        double2 difference[vectors];
        std::memcpy(difference, &sorted_f[block.neighbours[e] * lanes], sizeof difference);
        for (std::size_t v = 0; v < vectors; ++v) difference[v] -= reference[v];
        const double *w = &block.weights[e * stride];
        for (std::size_t s = 0; s < stride; ++s) {
          const double2 weight = {w[s], w[s]};
          for (std::size_t v = 0; v < vectors; ++v) sum[s][v] += weight * difference[v];
        }
      }
      for (std::size_t v = 0; v < vectors; ++v) sum[0][v] += reference[v];
      std::memcpy(out, sum, sizeof out);
    }
    for (std::size_t c = 0; c < FIELDS; ++c) {
      const std::size_t row = i * k + first_field + c;
      if (value) value[row] = out[0][c];
      if (grad)
        for (std::size_t d = 0; d < DIM; ++d) grad[row * DIM + d] = out[1 + d][c];
    }
  }
}

template <std::size_t DIM, bool DIFFERENCED, std::size_t FIELDS>
void apply_chunk(const ifpm_approx &a, std::size_t k, std::size_t first_field, const double *f, double *value,
                 double *grad) {
  const std::vector<StencilBlock> &blocks = a.plan.blocks;
  const std::vector<index_t> &order = a.plan.order;
  constexpr std::size_t lanes = lanes_for<FIELDS>();
  double *sorted_f = gather_buffer(order.size() * lanes);
#pragma omp parallel num_threads(thread_count(a.settings, blocks.size()))
  {
#pragma omp for schedule(static)
    for (std::size_t s = 0; s < order.size(); ++s) {
      for (std::size_t c = 0; c < FIELDS; ++c) sorted_f[s * lanes + c] = f[order[s] * k + first_field + c];
      for (std::size_t c = FIELDS; c < lanes; ++c) sorted_f[s * lanes + c] = 0.0;  // padding lanes
    }
#pragma omp for schedule(static)
    for (std::size_t b = 0; b < blocks.size(); ++b)
      apply_block<DIM, DIFFERENCED, FIELDS>(blocks[b], a.plan.targets_order(), sorted_f, k, first_field, value,
                                            grad);
  }
}

template <std::size_t DIM, bool DIFFERENCED>
void apply_fields(const ifpm_approx &a, std::size_t k, const double *f, double *value, double *grad) {
  for (std::size_t first = 0; first < k; first += max_chunk) {
    switch (std::min(max_chunk, k - first)) {
      case 1: apply_chunk<DIM, DIFFERENCED, 1>(a, k, first, f, value, grad); break;
      case 2: apply_chunk<DIM, DIFFERENCED, 2>(a, k, first, f, value, grad); break;
      case 3: apply_chunk<DIM, DIFFERENCED, 3>(a, k, first, f, value, grad); break;
      default: apply_chunk<DIM, DIFFERENCED, 4>(a, k, first, f, value, grad); break;
    }
  }
}

template <bool DIFFERENCED>
void apply_dim(const ifpm_approx &a, std::size_t k, const double *f, double *value, double *grad) {
  switch (a.plan.dim) {
    case 1: apply_fields<1, DIFFERENCED>(a, k, f, value, grad); break;
    case 2: apply_fields<2, DIFFERENCED>(a, k, f, value, grad); break;
    default: apply_fields<3, DIFFERENCED>(a, k, f, value, grad); break;
  }
}

}  // namespace

void apply_plan(const ifpm_approx &a, std::size_t k, const double *f, double *value, double *grad) {
  if (a.type->differenced)
    apply_dim<true>(a, k, f, value, grad);
  else
    apply_dim<false>(a, k, f, value, grad);
}

}  // namespace ifpm
