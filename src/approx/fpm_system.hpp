// FPM's moment system of one target over its stencil and the weights from its inverse: the
// moments accumulated in combine_partials' order (plan.hpp), scalar, in two lanes or in AVX2's
// four (fpm_lanes.hpp), every build the same bits.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstring>
#include <limits>
#include <vector>

#include "approx/fpm_lanes.hpp"
#include "approx/method.hpp"
#include "core/simd.hpp"
#include "kernels/shape_lanes.hpp"
#include "kernels/shapes.hpp"

namespace ifpm {

// Two doubles per operation (the vector extension of GCC and Clang; four in the AVX2 build,
// kernels/shape_lanes.hpp): GCC leaves the loop over the weights' components scalar, so the
// lanes are spelled out. Each lane does the scalar code's multiplications and additions in its
// order, so the results are the same bits.
using double_pair = double __attribute__((vector_size(16)));

// moment = sum_s phi_s P_s^T over the stencil's entries (phi and P m per entry), in
// combine_partials' order: each partial a few rows at a time, in local sums the compiler keeps
// in registers.
template <std::size_t M>
[[gnu::always_inline]] inline void accumulate_moments(const double *phi, const double *taylor,
                                                      std::size_t entries, double *moment) {
  constexpr std::size_t rows = M % 3 == 0 ? 3 : M % 2 == 0 ? 2 : 1;  // m = 2, 3, 4 (order 1), 3, 6, 10
  double partial[M * M][sum_lanes];
  for (std::size_t lane = 0; lane < sum_lanes; ++lane)
    for (std::size_t first_row = 0; first_row < M; first_row += rows) {
      double sum[rows][M] = {};
      for (std::size_t s = lane; s < entries; s += sum_lanes)
        for (std::size_t r = 0; r < rows; ++r) {
          const double coefficient = phi[s * M + first_row + r];
          for (std::size_t l = 0; l < M; ++l) sum[r][l] += coefficient * taylor[s * M + l];
        }
      for (std::size_t r = 0; r < rows; ++r)
        for (std::size_t l = 0; l < M; ++l) partial[(first_row + r) * M + l][lane] = sum[r][l];
    }
  for (std::size_t e = 0; e < M * M; ++e) moment[e] = combine_partials(partial[e]);
}

// The weights of the stencil's entries, m per entry (w, after the reference's entry is left
// out): w_c = sum_k A^-1_ck phi_k, summed over k in order from 0 as a dot product would be, but
// LANES components c at a time from the inverse's columns (the same bits as c by c); the
// gradient rows carry the factor h back out. Returns the row's RowSums (plan.hpp):
// each component's |w| summed (RowMagnitudes) as the weights are written, entry s at its slot in
// the basis (the reference's included).
template <std::size_t M, std::size_t DIM, class Vector>
[[gnu::always_inline]] inline RowSums entry_weights(const double *inverse, const double *basis,
                                                   std::size_t entries, std::size_t reference_slot,
                                                   double inverse_h, double *w) {
  constexpr std::size_t lanes = sizeof(Vector) / sizeof(double), groups = (M + lanes - 1) / lanes;
  Vector column[M][groups] = {};  // column k of the inverse, zeros after its last row
  for (std::size_t k = 0; k < M; ++k)
    for (std::size_t g = 0; g < groups; ++g)
      for (std::size_t l = 0; l < lanes; ++l)
        column[k][g][l] = g * lanes + l < M ? inverse[(g * lanes + l) * M + k] : 0.0;
  RowMagnitudes magnitudes(M);
  for (std::size_t s = 0; s < entries; ++s, w += M) {
    const std::size_t slot = s < reference_slot ? s : s + 1;
    const double *phi = &basis[slot * M];
    Vector lane_sum[groups] = {};
    for (std::size_t k = 0; k < M; ++k)
      for (std::size_t g = 0; g < groups; ++g) lane_sum[g] += column[k][g] * phi[k];
    double sum[groups * lanes];
    std::memcpy(sum, lane_sum, sizeof sum);
    w[0] = sum[0];
    for (std::size_t c = 1; c <= DIM; ++c) w[c] = sum[c] * inverse_h;
    for (std::size_t c = DIM + 1; c < M; ++c) w[c] = sum[c] * inverse_h * inverse_h;
    magnitudes.add(slot, w);
  }
  return magnitudes.sums(DIM);
}

#if IFPM_HAVE_AVX2_BUILD
// accumulate_moments and entry_weights built for AVX2 (core/simd.hpp), four doubles per operation.
template <std::size_t M>
__attribute__((target("avx2"))) void accumulate_moments_avx2(const double *phi, const double *taylor,
                                                             std::size_t entries, double *moment) {
  accumulate_moments<M>(phi, taylor, entries, moment);
}
template <std::size_t M, std::size_t DIM>
__attribute__((target("avx2"))) RowSums entry_weights_avx2(const double *inverse, const double *basis,
                                                          std::size_t entries, std::size_t reference_slot,
                                                          double inverse_h, double *w) {
  return entry_weights<M, DIM, double_lanes>(inverse, basis, entries, reference_slot, inverse_h, w);
}
#endif

// Whether FPM's order-1 system of this shape is formed four entries at a time
// (order1_system_avx2, its basis lane-major) in a process whose CPU has AVX2.
template <std::size_t ORDER, class Shape>
constexpr bool system_in_lanes(bool avx2) {
  if constexpr (IFPM_HAVE_AVX2_BUILD && ORDER == 1 && Shape::lanes) return avx2;
  return false;
}

// form_system's result: the neighbours' weight relative to the target's own. A particle is in
// its own stencil (at distance 0), with w(0) > 0 for every kernel here, unless its support's
// square underflows or its weight does (fuzz_api: h and volumes far out of range). Then no ratio
// is formed (a float division by zero): +Inf, which the sparse test reads as the IEEE quotient
// would have been read, not sparse. +Inf too at a target that is no particle.
inline double neighbours_relative(index_t self, double own_weight, double neighbour_weight) {
  if (self == no_source || !(own_weight > 0)) return std::numeric_limits<double>::infinity();
  return neighbour_weight / own_weight;
}

// The moment system of one target over its stencil: moment (m x m) and, per stencil entry, the
// basis phi(x_j) V_j / (norm V_max) (and in taylor P(x_j)), entry after entry, or lane-major
// where system_in_lanes. Returns the neighbours' weight relative to the target's own,
// sum_{j != self} w(x_j) V_j / (w(0) V_self) (all entries at a target that is no particle): the
// support repair's measure of how much the gradient rows rest on. Every sum over the entries is
// in the order of combine_partials. shape_of is the kernel type's shape (kernels/shapes.hpp);
// avx2: use the AVX2 build of the sums.
template <std::size_t DIM, std::size_t ORDER, class Shape>
inline double form_system(const ifpm_particles &p, const ifpm_kernel &kernel, const Shape &shape_of, bool avx2,
                   const double *xi, index_t self, const IndexList &stencil,
                   std::vector<double> &basis, std::vector<double> &taylor, double *moment) {
  constexpr std::size_t dim = DIM, m = plan_components(DIM, ORDER);
  const double inverse_h = kernel.inverse_h;
  // A c = B is homogeneous in the basis, so the kernel's norm and the largest volume of the
  // stencil are left out of phi: every entry is then O(1), whatever h and the volumes.
  double largest_volume = 0;
  if (system_in_lanes<ORDER, Shape>(avx2)) {
#if IFPM_HAVE_AVX2_BUILD
    largest_volume = largest_volume_avx2(p, stencil);
#endif
  } else {
    for (index_t j : stencil) largest_volume = std::max(largest_volume, p.volumes[j]);
  }
  const double inverse_volume = 1.0 / largest_volume;
  const std::size_t padded = (stencil.size() + sum_lanes - 1) / sum_lanes * sum_lanes;  // whole steps
  if (basis.size() < padded * m) basis.resize(2 * padded * m);
  double own_weight = 0, neighbour_weight = 0;
#if IFPM_HAVE_AVX2_BUILD
  if constexpr (system_in_lanes<ORDER, Shape>(true)) {
    if (avx2) {
      order1_system_avx2<DIM>(p, kernel, shape_of, xi, self, stencil, inverse_volume, basis.data(), moment,
                              own_weight, neighbour_weight);
      return neighbours_relative(self, own_weight, neighbour_weight);
    }
  }
#endif
  if (taylor.size() < stencil.size() * m) taylor.resize(2 * stencil.size() * m);
  for (std::size_t s = 0; s < stencil.size(); ++s) {
    const double *xj = &p.positions[stencil[s] * dim];
    double r[3], grad[3];
    double *phi = &basis[s * m], *P = &taylor[s * m];  // P(x_j) = [1, o, (o_a o_b, o_a^2 / 2)]
    P[0] = 1.0;
    for (std::size_t d = 0; d < dim; ++d) {
      r[d] = xj[d] - xi[d];
      P[1 + d] = r[d] * inverse_h;
    }
    const double volume = p.volumes[stencil[s]] * inverse_volume;
    if constexpr (ORDER == 1) {
      phi[0] = kernel.shape_in<DIM>(shape_of, r, grad) * volume;  // W / norm, and h dW/dx_d / norm
      for (std::size_t d = 0; d < dim; ++d) phi[1 + d] = grad[d] * volume;
    } else {
      double curvature[hessian_components(DIM)];  // h^2 d2W/dx_a dx_b / norm
      phi[0] = kernel.shape_hessian_in<DIM>(shape_of, r, grad, curvature) * volume;
      for (std::size_t d = 0; d < dim; ++d) phi[1 + d] = grad[d] * volume;
      for (std::size_t e = 0; e < hessian_components(DIM); ++e) phi[1 + dim + e] = curvature[e] * volume;
      const double *offset = &P[1];
      for (std::size_t a = 0, e = 1 + dim; a < dim; ++a)
        for (std::size_t b = a; b < dim; ++b, ++e)
          P[e] = a == b ? 0.5 * offset[a] * offset[a] : offset[a] * offset[b];
    }
  }
  double own_partial[sum_lanes] = {}, neighbour_partial[sum_lanes] = {};
  for (std::size_t s = 0; s < stencil.size(); ++s) {
    double *partial = stencil[s] == self ? own_partial : neighbour_partial;
    partial[s % sum_lanes] += basis[s * m];
  }
  own_weight = combine_partials(own_partial);
  neighbour_weight = combine_partials(neighbour_partial);
  // P_0 = 1: the first column sums phi itself (phi * 1 is phi to the bit).
#if IFPM_HAVE_AVX2_BUILD
  if (avx2)
    accumulate_moments_avx2<m>(basis.data(), taylor.data(), stencil.size(), moment);
  else
#else
  (void)avx2;
#endif
    accumulate_moments<m>(basis.data(), taylor.data(), stencil.size(), moment);
  return neighbours_relative(self, own_weight, neighbour_weight);
}

// entry_weights of the slots - 1 entries of a basis form_system formed (slots with the
// reference's, at reference_slot; none left out if reference_slot = slots), in the build it
// was formed for. Returns the row's sums of |weight| (RowSums).
template <std::size_t DIM, std::size_t ORDER, class Shape>
inline RowSums write_weights(bool avx2, const double *inverse, const double *basis, std::size_t slots,
                     std::size_t reference_slot, double inverse_h, double *w) {
  constexpr std::size_t m = plan_components(DIM, ORDER);
  const std::size_t entries = reference_slot < slots ? slots - 1 : slots;
#if IFPM_HAVE_AVX2_BUILD
  if constexpr (system_in_lanes<ORDER, Shape>(true))
    if (avx2) return entry_weights_lanes_avx2<m, DIM>(inverse, basis, slots, reference_slot, inverse_h, w);
  if (avx2) return entry_weights_avx2<m, DIM>(inverse, basis, entries, reference_slot, inverse_h, w);
#else
  (void)avx2;
#endif
  return entry_weights<m, DIM, double_pair>(inverse, basis, entries, reference_slot, inverse_h, w);
}

}  // namespace ifpm
