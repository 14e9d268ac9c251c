// FPM's support repair, what it tries and when: the widened kernels, the sparse test and its
// thresholds, and one support tried for a target.
#pragma once

#include <cstddef>
#include <limits>
#include <vector>

#include "approx/method.hpp"
#include "approx/support_repair.hpp"
#include "kernels/shapes.hpp"

namespace ifpm {

// The kernel of the support repair's retry `widening` (0: the target's own), h widened by
// repeated multiplication so that a support rebuilt later is the one tried, to the bit.
inline ifpm_kernel widened_kernel(const ifpm_kernel &own, int widening) {
  ifpm_kernel kernel = own;
  for (int w = 0; w < widening; ++w) kernel = make_kernel(kernel.type, kernel.dim, kernel.h * support_widening);
  return kernel;
}

// A support is too sparse when it holds no more points than unknowns (no redundancy: any
// near-degeneracy goes straight into the weights) or when the neighbours together weigh less
// than this fraction of the particle itself, so that the gradient rows rest on faint entries
// at the edge of the support. On 10^6 random 2D points at h = 1.2 dx these hold the worst FPM
// gradients (errors up to 1.6 where the rest stay below 2e-2); a uniform set's boundary
// particles (weight 0.40 in 1D at h = 1.2 dx) are not touched. A support whose system is above
// min(STENCIL_COND, COND_MAX) is retried too: its neighbours nearly lie on a line (2D) or a
// plane (3D) (one interior particle of 10^6 random, cond 123, gradient error 0.039); systems
// of the paper's sets stay below 52.
constexpr double sparse_weight = 0.25;

// At order 2 a system is retried above min(order2_repair_factor STENCIL_COND, COND_MAX). The
// scaled order-2 system of the same support reads 6-7 times the order-1 one (interior medians
// on 20000 random points: 22 against 3.8 in 2D, 25 against 3.6 in 3D; 99th percentiles 306 and
// 88.5), and a uniform grid's boundary nodes reach 376 in 3D. Retried above 100, 18% of 10^4
// random 3D particles were widened, for a gradient error twice that without any repair (max
// 0.108 against 0.056); above 1000, 1.3% are, max error 0.035, in a 13th of the init time.
// In 2D (10^5 random) the maximum error is 0.00022 against 0.00116 at 100, in half the time.
constexpr double order2_repair_factor = 10;

// One support tried for a target: its stencil, basis, system, inverse and their verdicts.
template <std::size_t M>
struct Support {
  IndexList stencil;
  // M per stencil entry, grown as needed: phi_k(x_j) V_j, and the Taylor terms P_l(x_j)
  std::vector<double> basis = std::vector<double>(64 * M), taylor = std::vector<double>(64 * M);
  double moment[M * M], inverse[M * M];
  double cond = std::numeric_limits<double>::infinity();
  double neighbour_weight = 0;  // form_system's
  bool formed = false;          // a system was formed (the stencil holds more than the target)
};

// Whether a tried support is too sparse (sparse_weight).
template <std::size_t M>
bool sparse_support(const Support<M> &support) {
  return !support.formed || support.stencil.size() <= M || support.neighbour_weight < sparse_weight;
}

}  // namespace ifpm
