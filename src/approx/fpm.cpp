// FPM (Liu, Xie & Liu 2005; the paper's eq. (4)/(5)): a first-order Taylor expansion at x_i,
// tested against the basis phi_1 = W and phi_{1+d} = dW/dx_d over the support (i included):
//   A c = sum_j phi(x_j) f_j V_j,  A_kl = sum_j phi_k(x_j) P_l(x_j - x_i) V_j,  P = [1, x - x_i].
// The system is formed scale-free: offsets divided by h and the derivative rows multiplied by
// h, so c = [f_i, h grad f_i] and A is O(1) whatever the units of x.
// Solved by LU when cond_1(A) <= COND_MAX; otherwise by a truncated-SVD pseudo-inverse
// (ILL_CONDITIONED, and REDUCED_ORDER when a direction of the gradient was dropped). A particle
// alone in its support keeps f_i with gradient 0 (ISOLATED | REDUCED_ORDER).
// The weights reproduce constants, so the plan stores them for f_j - f_i (see method.hpp).
// At a target y that is no particle the same system is formed at y over the sources within the
// support of y, and the weights are stored for f_j - f_ref, ref the nearest of those sources.
//
// Order 2 (IFPM_PARAM_ORDER = 2): the Taylor expansion to second order,
//   P = [1, o, o_a o_b (a < b), o_a^2 / 2],  o = (x - x_i)/h,  c = [f_i, h grad f_i, h^2 H_ab (a <= b)],
// tested against phi = [W, h dW/dx_d, h^2 d2W/dx_a dx_b (a <= b)]: (dim+1)(dim+2)/2 unknowns
// (3, 6, 10), the same LU, condition estimate, fallback and flags. The unknowns are the Hessian's
// entries themselves: the 1/2 of a diagonal Taylor term sits in P, not in c.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include "approx/method.hpp"
#include "approx/row_resolution.hpp"
#include "approx/support_repair.hpp"
#include "core/simd.hpp"
#include "kernels/shape_lanes.hpp"
#include "kernels/shapes.hpp"
#include "linalg/local_solver.hpp"

namespace {

using ifpm::combine_partials;  // every sum over a stencil's entries is in its order (plan.hpp)
using ifpm::sum_lanes;

// Two doubles per operation (the vector extension of GCC and Clang; four in the AVX2 build,
// kernels/shape_lanes.hpp): GCC leaves the loop over the weights' components scalar, so the
// lanes are spelled out. Each lane does the scalar code's multiplications and additions in its
// order, so the results are the same bits.
using double_pair = double __attribute__((vector_size(16)));

// The entry of the stencil nearest to y (the lowest slot among equals).
ifpm::index_t nearest_of(const ifpm_particles &p, const double *y, const ifpm::IndexList &stencil) {
  ifpm::index_t best = stencil[0];
  double best_dist2 = std::numeric_limits<double>::infinity();
  for (ifpm::index_t j : stencil) {
    double dist2 = 0;
    for (std::size_t d = 0; d < p.dim; ++d) {
      const double r = p.positions[j * p.dim + d] - y[d];
      dist2 += r * r;
    }
    if (dist2 < best_dist2 || (dist2 == best_dist2 && j < best)) best = j, best_dist2 = dist2;
  }
  return best;
}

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
[[gnu::always_inline]] inline ifpm::RowSums entry_weights(const double *inverse, const double *basis,
                                                   std::size_t entries, std::size_t reference_slot,
                                                   double inverse_h, double *w) {
  constexpr std::size_t lanes = sizeof(Vector) / sizeof(double), groups = (M + lanes - 1) / lanes;
  Vector column[M][groups] = {};  // column k of the inverse, zeros after its last row
  for (std::size_t k = 0; k < M; ++k)
    for (std::size_t g = 0; g < groups; ++g)
      for (std::size_t l = 0; l < lanes; ++l)
        column[k][g][l] = g * lanes + l < M ? inverse[(g * lanes + l) * M + k] : 0.0;
  ifpm::RowMagnitudes magnitudes(M);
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
// Which of four 32-bit stencil indices (count <= 4 of them) equal `self`: all bits set in those lanes.
__attribute__((target("avx2"))) inline __m256d lanes_equal(const ifpm::index_t *indices, std::size_t count,
                                                           ifpm::index_t self) {
  if (count == 4) {
    const __m128i equal = _mm_cmpeq_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i *>(indices)),
                                          _mm_set1_epi32(static_cast<int>(self)));
    return _mm256_castsi256_pd(_mm256_cvtepi32_epi64(equal));
  }
  alignas(32) long long equal[4] = {};
  for (std::size_t l = 0; l < count; ++l) equal[l] = indices[l] == self ? -1 : 0;
  return _mm256_castsi256_pd(_mm256_load_si256(reinterpret_cast<const __m256i *>(equal)));
}

// The largest volume of the stencil's entries, four at a time (as exact as the scalar maximum).
__attribute__((target("avx2"))) inline double largest_volume_avx2(const ifpm_particles &p,
                                                                   const ifpm::IndexList &stencil) {
  const std::size_t entries = stencil.size();
  const bool gather = p.n <= static_cast<std::size_t>(std::numeric_limits<int>::max());
  __m256d largest = _mm256_setzero_pd();
  std::size_t first = 0;
  for (; gather && first + 4 <= entries; first += 4) {
    const __m128i index = _mm_loadu_si128(reinterpret_cast<const __m128i *>(&stencil[first]));
    largest = _mm256_max_pd(largest, _mm256_mask_i32gather_pd(_mm256_setzero_pd(), p.volumes.data(), index,
                                                              _mm256_castsi256_pd(_mm256_set1_epi64x(-1)), 8));
  }
  alignas(32) double lanes[4];
  _mm256_store_pd(lanes, largest);
  double result = std::max(std::max(lanes[0], lanes[1]), std::max(lanes[2], lanes[3]));
  for (; first < entries; ++first) result = std::max(result, p.volumes[stencil[first]]);
  return result;
}

// form_system at order 1 for a shape with a vector form, four stencil entries at a time
// (kernels/shape_lanes.hpp): the basis, the moments and the neighbours' and own weights. Lane l
// of step g holds entry 4g + l, so that a lane's sums are combine_partials' partial sums. The
// basis is stored a step at a time, lane-major: entry 4g + l's phi_k at basis[4m g + 4k + l],
// the lanes past the stencil's end zero.
template <std::size_t DIM, class Shape>
__attribute__((target("avx2"))) void order1_system_avx2(const ifpm_particles &p, const ifpm_kernel &kernel,
                                                        const Shape &shape_of, const double *xi, ifpm::index_t self,
                                                        const ifpm::IndexList &stencil,
                                                        double inverse_volume, double *basis, double *moment,
                                                        double &own_weight, double &neighbour_weight) {
  using ifpm::double_lanes;
  constexpr std::size_t m = DIM + 1;
  const double_lanes zero = {};
  double_lanes sum[m][m], own = zero, neighbours = zero;
  for (std::size_t k = 0; k < m; ++k)
    for (std::size_t l = 0; l < m; ++l) sum[k][l] = zero;
  const std::size_t entries = stencil.size();
  for (std::size_t first = 0; first < entries; first += 4, basis += 4 * m) {
    const std::size_t count = std::min<std::size_t>(4, entries - first);
    double_lanes r[DIM], volume, grad[DIM], phi[m], taylor_terms[m];
    ifpm::gather_offsets<DIM>(p, &stencil[first], count, xi, r, volume);
    volume = volume * inverse_volume;
    phi[0] = ifpm::shape_lanes<DIM>(kernel, shape_of, r, grad) * volume;
    for (std::size_t d = 0; d < DIM; ++d) {
      phi[1 + d] = grad[d] * volume;
      taylor_terms[1 + d] = r[d] * kernel.inverse_h;
    }
    if (count < 4) {  // the lanes past the end (the last entry repeated) hold zeros
      const double_lanes lane = {0.0, 1.0, 2.0, 3.0};
      const auto inside = lane < static_cast<double>(count);
      for (std::size_t k = 0; k < m; ++k) phi[k] = inside ? phi[k] : zero;
    }
#pragma GCC unroll 4
    for (std::size_t k = 0; k < m; ++k) {
      _mm256_storeu_pd(&basis[4 * k], reinterpret_cast<__m256d>(phi[k]));
      sum[k][0] += phi[k];  // P_0 = 1: the scalar's phi * 1 is phi to the bit
#pragma GCC unroll 4
      for (std::size_t l = 1; l < m; ++l) sum[k][l] += phi[k] * taylor_terms[l];
    }
    const __m256d is_self = lanes_equal(&stencil[first], count, self), value = reinterpret_cast<__m256d>(phi[0]);
    own += reinterpret_cast<double_lanes>(_mm256_and_pd(is_self, value));
    neighbours += reinterpret_cast<double_lanes>(_mm256_andnot_pd(is_self, value));
  }
  for (std::size_t k = 0; k < m; ++k)
    for (std::size_t l = 0; l < m; ++l) moment[k * m + l] = ifpm::combine_lanes(sum[k][l]);
  own_weight = ifpm::combine_lanes(own);
  neighbour_weight = ifpm::combine_lanes(neighbours);
}

// entry_weights on order1_system_avx2's basis, four entries at a time: the same products and
// sums per entry, the magnitudes' partials in the lanes (the reference's lane left out).
template <std::size_t M, std::size_t DIM>
__attribute__((target("avx2"))) ifpm::RowSums entry_weights_lanes_avx2(const double *inverse, const double *basis,
                                                                std::size_t slots, std::size_t reference_slot,
                                                                double inverse_h, double *w) {
  using ifpm::double_lanes;
  const double_lanes zero = {}, lane = {0.0, 1.0, 2.0, 3.0};
  double_lanes magnitude[M];
  for (std::size_t c = 0; c < M; ++c) magnitude[c] = zero;
  for (std::size_t first = 0; first < slots; first += 4, basis += 4 * M) {
    const std::size_t count = std::min<std::size_t>(4, slots - first);
    double_lanes phi[M], weight[M];
#pragma GCC unroll 4
    for (std::size_t k = 0; k < M; ++k) phi[k] = reinterpret_cast<double_lanes>(_mm256_loadu_pd(&basis[4 * k]));
#pragma GCC unroll 4
    for (std::size_t c = 0; c < M; ++c) {
      double_lanes lane_sum = zero;
#pragma GCC unroll 4
      for (std::size_t k = 0; k < M; ++k) lane_sum += inverse[c * M + k] * phi[k];
      weight[c] = c == 0 ? lane_sum : lane_sum * inverse_h;
    }
    const bool holds_reference = first <= reference_slot && reference_slot < first + 4;
    if (count == 4 && !holds_reference) {
#pragma GCC unroll 4
      for (std::size_t c = 0; c < M; ++c)
        magnitude[c] += ifpm::absolute(weight[c]);
      ifpm::store_four_entries<M>(weight, &w[(first > reference_slot ? first - 1 : first) * M]);
      continue;
    }
    // the reference's lane adds nothing (the lanes past the end hold weights 0)
    const auto kept = lane != static_cast<double>(reference_slot - first);
#pragma GCC unroll 4
    for (std::size_t c = 0; c < M; ++c)
      magnitude[c] += kept ? ifpm::absolute(weight[c]) : zero;
    for (std::size_t l = 0; l < count; ++l) {
      const std::size_t slot = first + l;
      if (slot == reference_slot) continue;
      for (std::size_t c = 0; c < M; ++c) w[(slot > reference_slot ? slot - 1 : slot) * M + c] = weight[c][l];
    }
  }
  double sums[M];
  for (std::size_t c = 0; c < M; ++c) sums[c] = ifpm::combine_lanes(magnitude[c]);
  return ifpm::row_sums(sums, M, DIM);
}

// accumulate_moments and entry_weights built for AVX2 (core/simd.hpp), four doubles per operation.
template <std::size_t M>
__attribute__((target("avx2"))) void accumulate_moments_avx2(const double *phi, const double *taylor,
                                                             std::size_t entries, double *moment) {
  accumulate_moments<M>(phi, taylor, entries, moment);
}
template <std::size_t M, std::size_t DIM>
__attribute__((target("avx2"))) ifpm::RowSums entry_weights_avx2(const double *inverse, const double *basis,
                                                          std::size_t entries, std::size_t reference_slot,
                                                          double inverse_h, double *w) {
  return entry_weights<M, DIM, ifpm::double_lanes>(inverse, basis, entries, reference_slot, inverse_h, w);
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
inline double neighbours_relative(ifpm::index_t self, double own_weight, double neighbour_weight) {
  if (self == ifpm::no_source || !(own_weight > 0)) return std::numeric_limits<double>::infinity();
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
double form_system(const ifpm_particles &p, const ifpm_kernel &kernel, const Shape &shape_of, bool avx2,
                   const double *xi, ifpm::index_t self, const ifpm::IndexList &stencil,
                   std::vector<double> &basis, std::vector<double> &taylor, double *moment) {
  constexpr std::size_t dim = DIM, m = ifpm::plan_components(DIM, ORDER);
  const double inverse_h = kernel.inverse_h;
  // A c = B is homogeneous in the basis, so the kernel's norm and the largest volume of the
  // stencil are left out of phi: every entry is then O(1), whatever h and the volumes.
  double largest_volume = 0;
  if (system_in_lanes<ORDER, Shape>(avx2)) {
#if IFPM_HAVE_AVX2_BUILD
    largest_volume = largest_volume_avx2(p, stencil);
#endif
  } else {
    for (ifpm::index_t j : stencil) largest_volume = std::max(largest_volume, p.volumes[j]);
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
      double curvature[ifpm::hessian_components(DIM)];  // h^2 d2W/dx_a dx_b / norm
      phi[0] = kernel.shape_hessian_in<DIM>(shape_of, r, grad, curvature) * volume;
      for (std::size_t d = 0; d < dim; ++d) phi[1 + d] = grad[d] * volume;
      for (std::size_t e = 0; e < ifpm::hessian_components(DIM); ++e) phi[1 + dim + e] = curvature[e] * volume;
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
ifpm::RowSums write_weights(bool avx2, const double *inverse, const double *basis, std::size_t slots,
                     std::size_t reference_slot, double inverse_h, double *w) {
  constexpr std::size_t m = ifpm::plan_components(DIM, ORDER);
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

// The kernel of the support repair's retry `widening` (0: the target's own), h widened by
// repeated multiplication so that a support rebuilt later is the one tried, to the bit.
ifpm_kernel widened_kernel(const ifpm_kernel &own, int widening) {
  ifpm_kernel kernel = own;
  for (int w = 0; w < widening; ++w) kernel = ifpm::make_kernel(kernel.type, kernel.dim, kernel.h * ifpm::support_widening);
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
  ifpm::IndexList stencil;
  // M per stencil entry, grown as needed: phi_k(x_j) V_j, and the Taylor terms P_l(x_j)
  std::vector<double> basis = std::vector<double>(64 * M), taylor = std::vector<double>(64 * M);
  double moment[M * M], inverse[M * M];
  double cond = std::numeric_limits<double>::infinity();
  double neighbour_weight = 0;  // form_system's
  bool formed = false;          // a system was formed (the stencil holds more than the target)
};

// Targets whose first supports are formed before any is inverted, so that their systems are
// inverted together (LocalSolver::invert_several).
constexpr std::size_t targets_together = 4;

// FPM's rows of one block: for each group of targets_together targets, their first supports
// formed and inverted together, then target by target the support repair and the weights.
template <std::size_t DIM, std::size_t ORDER, class Shape>
class FpmBlockBuilder {
 public:
  static constexpr std::size_t m = ifpm::plan_components(DIM, ORDER);

  FpmBlockBuilder(const ifpm::BuildInput &input, const Shape &shape_of, ifpm::StencilBlock &block)
      : input_(input),
        p_(input.particles),
        shape_of_(shape_of),
        block_(block),
        repair_(input.settings.support_repair),
        repair_cond_(std::min(input.settings.stencil_cond * (ORDER == 2 ? order2_repair_factor : 1.0),
                              input.settings.cond_max)),
        avx2_(ifpm::use_avx2()),  // decided once per process; asked once per block
        limits_(input.settings.cond_max),
        solver_(m, m, DIM) {}

  void build() {
    block_.start(m, 20);
    const std::size_t end = block_.first_slot + block_.count;
    for (std::size_t group = block_.first_slot; group < end; group += targets_together) {
      const std::size_t members = std::min(targets_together, end - group);
      form_first_supports(group, members);
      for (std::size_t g = 0; g < members; ++g) finish_row(group + g, supports_[g], own_kernels_[g]);
    }
  }

 private:
  // The target's own entry in its stencil: 1 for a particle, 0 for a point that is no particle.
  static std::size_t own_entries(ifpm::index_t self) { return self == ifpm::no_source ? 0 : 1; }

  // A support's stencil and system, within radius `kernel.support` of xi (not inverted).
  void form(Support<m> &support, const ifpm_kernel &kernel, const double *xi, ifpm::index_t self) {
    input_.radius_search->within(xi, kernel.support, support.stencil);
    support.cond = std::numeric_limits<double>::infinity();
    support.formed = support.stencil.size() > own_entries(self);
    if (support.formed)
      support.neighbour_weight = form_system<DIM, ORDER>(p_, kernel, shape_of_, avx2_, xi, self, support.stencil,
                                                         support.basis, support.taylor, support.moment);
  }
  // One support tried again (the first is form_first_supports'): its stencil, system and inverse.
  void attempt(Support<m> &support, const ifpm_kernel &kernel, const double *xi, ifpm::index_t self) {
    form(support, kernel, xi, self);
    if (support.formed) support.cond = solver_.invert(support.moment, support.inverse);
  }
  // Whether the repair may try the support `widening` times wider: at most max_support_widenings,
  // and on a periodic set no wider than the images reach (Settings::widest_support).
  bool may_widen(const ifpm_kernel &own_kernel, int widening) const {
    return widening <= ifpm::max_support_widenings &&
           (input_.settings.widest_support == std::numeric_limits<double>::infinity() ||
            widened_kernel(own_kernel, widening).support < input_.settings.widest_support);
  }
  // Whether a tried support is too sparse.
  static bool sparse(const Support<m> &support) {
    return !support.formed || support.stencil.size() <= m || support.neighbour_weight < sparse_weight;
  }

  // The first support of each of the group's targets, their systems inverted together.
  void form_first_supports(std::size_t group, std::size_t members) {
    const double *moments[targets_together];
    double *inverses[targets_together], conds[targets_together];
    std::size_t systems = 0, member_of[targets_together];
    for (std::size_t g = 0; g < members; ++g) {
      own_kernels_[g] = input_.kernel_of(group + g);  // the target's own h: made once
      form(supports_[g], own_kernels_[g], input_.target(group + g), input_.self_of(group + g));
      if (!supports_[g].formed) continue;
      moments[systems] = supports_[g].moment;
      inverses[systems] = supports_[g].inverse;
      member_of[systems++] = g;
    }
    solver_.invert_several(systems, moments, inverses, conds);
    for (std::size_t k = 0; k < systems; ++k) supports_[member_of[k]].cond = conds[k];
  }

  // The support repair on target t's first support: a support that is too sparse or too
  // ill-conditioned is retried 1.25x wider, up to 8 times; the first that passes is kept, else
  // the best tried (a support that is not sparse before one that is, then the lowest cond).
  // Best, not widest: a boundary particle is one-sided whatever its support, and widening it
  // only adds O(h) error. Leaves the kept support in `support`; returns its widening.
  int repair_support(std::size_t t, Support<m> &support, const ifpm_kernel &own_kernel) {
    const double *xi = input_.target(t);
    const ifpm::index_t self = input_.self_of(t);
    int widening = 0, best = 0;
    bool best_sparse = true, passed = false;
    double best_cond = std::numeric_limits<double>::infinity();
    for (;; ++widening) {
      if (widening > 0) attempt(support, widened_kernel(own_kernel, widening), xi, self);
      const bool too_sparse = sparse(support);
      passed = !too_sparse && support.cond <= repair_cond_;
      if (!repair_ || passed) break;
      if (widening == 0 || (best_sparse && !too_sparse) || (best_sparse == too_sparse && support.cond < best_cond))
        best = widening, best_sparse = too_sparse, best_cond = support.cond;
      if (!may_widen(own_kernel, widening + 1)) break;
    }
    if (repair_ && !passed && widening != best) {  // none passed, and the best was an earlier one
      widening = best;
      attempt(support, widened_kernel(own_kernel, widening), xi, self);
    }
    return widening;
  }

  // Target t's row: the repaired support, its solve and its weights. A row whose gradient is not
  // resolved (row_resolution.hpp) is treated as a degenerate system: retried on wider supports
  // (with the support repair), else the truncated solve (ILL_CONDITIONED | REDUCED_ORDER).
  void finish_row(std::size_t t, Support<m> &support, const ifpm_kernel &own_kernel) {
    const double *xi = input_.target(t);
    const ifpm::index_t self = input_.self_of(t);
    int widening = repair_support(t, support, own_kernel);
    unsigned flags = widening > 0 ? IFPM_FLAG_SUPPORT_WIDENED : IFPM_FLAG_OK;
    if (support.stencil.size() <= own_entries(self)) {  // empty stencil: value f_i, gradient 0
      ifpm::index_t reference = self;
      if (self == ifpm::no_source) {  // a point that is no particle: the nearest source's value
        input_.nearest_search->nearest(xi, 1, SIZE_MAX, support.stencil, nearest_dist2_);
        reference = support.stencil[0];
      }
      ifpm::finish_target(input_, block_, std::numeric_limits<double>::infinity(),
                          flags | IFPM_FLAG_ISOLATED | IFPM_FLAG_REDUCED_ORDER, reference);
      return;
    }
    double cond = support.cond;
    ifpm::index_t reference = ifpm::no_source;
    bool written = false;  // a row of full order
    if (cond <= input_.settings.cond_max) {
      reference = write_row(xi, self, support, own_kernel, widening);
      written = resolved_;
      for (int wider = widening + 1; !written && repair_ && may_widen(own_kernel, wider); ++wider) {
        block_.discard_row();
        attempt(support, widened_kernel(own_kernel, wider), xi, self);
        if (sparse(support) || !(support.cond <= repair_cond_)) continue;
        reference = write_row(xi, self, support, own_kernel, wider);
        if (resolved_) written = true, cond = support.cond, flags = IFPM_FLAG_SUPPORT_WIDENED;
      }
      if (!written) {
        block_.discard_row();
        attempt(support, widened_kernel(own_kernel, widening), xi, self);  // the kept support, again
      }
    }
    if (!written) {  // ill-conditioned or unresolved: the truncated solve
      flags |= IFPM_FLAG_ILL_CONDITIONED;
      if (solver_.pseudo_inverse(support.moment, m, input_.settings.fallback_cond(), support.inverse) < m)
        flags |= IFPM_FLAG_REDUCED_ORDER;
      reference = write_row(xi, self, support, own_kernel, widening);
      if (!resolved_) flags |= IFPM_FLAG_REDUCED_ORDER;
    }
    ifpm::finish_target(input_, block_, cond, flags, reference);
  }

  // The weights of the support's solution (support.inverse) as a row of the block, for f_j - f_ref:
  // c = A^-1 phi(x_j), the gradient rows carrying the factor h back out. The reference is the
  // particle itself, or at a point that is no particle the nearest source of the stencil; it
  // contributes f_ref - f_ref = 0 and is left out of the stencil (which loses it). Sets
  // resolved_; returns the reference.
  [[gnu::always_inline]] ifpm::index_t write_row(const double *xi, ifpm::index_t self, Support<m> &support,
                                                 const ifpm_kernel &own_kernel,
                          int widening) {
    ifpm::IndexList &stencil = support.stencil;
    const ifpm_kernel kernel = widening == 0 ? own_kernel : widened_kernel(own_kernel, widening);
    const ifpm::index_t reference = self != ifpm::no_source ? self : nearest_of(p_, xi, stencil);
    const auto reference_entry = std::find(stencil.begin(), stencil.end(), reference);
    const std::size_t reference_slot = static_cast<std::size_t>(reference_entry - stencil.begin());
    const std::size_t slots = stencil.size();  // the basis's entries, the reference's included
    if (reference_entry != stencil.end()) stencil.erase(reference_entry);
    double *w = block_.append(stencil.data(), stencil.size());
    const ifpm::RowSums sums = write_weights<DIM, ORDER, Shape>(avx2_, support.inverse, support.basis.data(), slots,
                                                                reference_slot, kernel.inverse_h, w);
    block_.set_row_bound(sums.bound);
    resolved_ = limits_.resolved(sums.gradient, kernel.support, xi, DIM);
    return reference;
  }

  const ifpm::BuildInput &input_;
  const ifpm_particles &p_;
  const Shape &shape_of_;
  ifpm::StencilBlock &block_;
  const bool repair_;
  const double repair_cond_;
  const bool avx2_;
  const ifpm::GradientLimits limits_;
  bool resolved_ = false;  // write_row's verdict on the row it wrote
  ifpm::LocalSolver solver_;
  Support<m> supports_[targets_together];
  ifpm_kernel own_kernels_[targets_together];  // each target's kernel of its own h
  std::vector<double> nearest_dist2_;
};

template <std::size_t DIM, std::size_t ORDER, class Shape>
void fpm_build(const ifpm::BuildInput &input, const Shape &shape_of, ifpm::StencilBlock &block) {
  FpmBlockBuilder<DIM, ORDER, Shape>(input, shape_of, block).build();
}

void fpm_build_block(const ifpm::BuildInput &input, ifpm::StencilBlock &block) {
  const bool second = input.settings.order == 2;
  ifpm::with_shape(input.kernel->type, [&](const auto &shape) {  // the kernel's shape inlined
    switch (input.particles.dim) {
      case 1: second ? fpm_build<1, 2>(input, shape, block) : fpm_build<1, 1>(input, shape, block); break;
      case 2: second ? fpm_build<2, 2>(input, shape, block) : fpm_build<2, 1>(input, shape, block); break;
      default: second ? fpm_build<3, 2>(input, shape, block) : fpm_build<3, 1>(input, shape, block); break;
    }
  });
}

const ifpm_approx_type fpm_type = {"fpm", true, true, fpm_build_block};

}  // namespace

extern "C" {
IFPM_API const ifpm_approx_type *ifpm_approx_fpm = &fpm_type;
}
