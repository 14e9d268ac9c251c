// Apply for every method: f is gathered into the plan's spatial order, then one pass over the
// stencils reads the weights once and sums each particle's stencil in a fixed order
// (deterministic for any thread count). Differenced plans (FPM, IFPM) hold weights for
// f_j - f_i. The gathered copy lives in a per-thread buffer that grows once and is then
// reused, so apply allocates nothing after its first call in a thread, and concurrent calls
// on one const approximator never share it.
#include <vector>

#include "approx/method.hpp"

namespace ifpm {
namespace {

template <std::size_t DIM, bool DIFFERENCED>
void apply_block(const StencilBlock &block, const index_t *order, const double *sorted_f,
                 double *value, double *grad) {
  constexpr std::size_t stride = DIM + 1;
  for (std::size_t k = 0; k < block.count; ++k) {
    const std::size_t i = order[block.first_slot + k];  // the caller's index
    const double reference = DIFFERENCED ? sorted_f[block.first_slot + k] : 0.0;
    double sum[stride] = {};
    for (std::size_t e = block.offsets[k]; e < block.offsets[k + 1]; ++e) {
      const double fj = sorted_f[block.neighbours[e]] - reference;
      const double *w = &block.weights[e * stride];
      for (std::size_t c = 0; c < stride; ++c) sum[c] += w[c] * fj;
    }
    if (value) value[i] = reference + sum[0];
    if (grad)
      for (std::size_t d = 0; d < DIM; ++d) grad[i * DIM + d] = sum[1 + d];
  }
}

template <std::size_t DIM, bool DIFFERENCED>
void apply_all(const ifpm_approx &a, const double *f, double *value, double *grad) {
  const std::vector<StencilBlock> &blocks = a.plan.blocks;
  const std::vector<index_t> &order = a.plan.order;
  thread_local std::vector<double> gathered;
  if (gathered.size() < order.size()) gathered.resize(order.size());
  double *sorted_f = gathered.data();
#pragma omp parallel num_threads(thread_count(a.settings, blocks.size()))
  {
#pragma omp for schedule(static)
    for (std::size_t s = 0; s < order.size(); ++s) sorted_f[s] = f[order[s]];
#pragma omp for schedule(static)
    for (std::size_t b = 0; b < blocks.size(); ++b)
      apply_block<DIM, DIFFERENCED>(blocks[b], order.data(), sorted_f, value, grad);
  }
}

template <bool DIFFERENCED>
void apply_dim(const ifpm_approx &a, const double *f, double *value, double *grad) {
  switch (a.plan.dim) {
    case 1: apply_all<1, DIFFERENCED>(a, f, value, grad); break;
    case 2: apply_all<2, DIFFERENCED>(a, f, value, grad); break;
    default: apply_all<3, DIFFERENCED>(a, f, value, grad); break;
  }
}

}  // namespace

void apply_plan(const ifpm_approx &a, const double *f, double *value, double *grad) {
  if (a.type->differenced)
    apply_dim<true>(a, f, value, grad);
  else
    apply_dim<false>(a, f, value, grad);
}

}  // namespace ifpm
