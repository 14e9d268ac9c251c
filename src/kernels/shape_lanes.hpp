// A kernel's shape at four stencil entries at once, for the plan builders' AVX2 builds
// (core/simd.hpp): the operations of ifpm_kernel::shape_in(), lane by lane and in its order
// (squared distance, square root, q, the shape where q is within the support, the radial slope
// where the distance is not 0), so every lane holds the scalar's bits. For the shapes with a
// vector form (kernels/shapes.hpp: `Shape::lanes`). A stencil's kernel evaluations were a third
// of FPM's init at order 1, their branch on q < 1 taken at random from neighbour to neighbour.
#ifndef IFPM_KERNELS_SHAPE_LANES_HPP
#define IFPM_KERNELS_SHAPE_LANES_HPP

#include <algorithm>
#include <cstddef>
#include <limits>
#include <vector>

#include "core/index_list.hpp"
#include "core/particles.hpp"
#include "core/simd.hpp"
#include "kernels/kernel.hpp"

#if IFPM_HAVE_AVX2_BUILD
#include <immintrin.h>

namespace ifpm {

using double_lanes = double __attribute__((vector_size(32)));  // four doubles (GCC and Clang)

// The offsets x_j - from (or, Reversed, from - x_j) of the count <= 4 stencil entries at
// stencil, one vector per coordinate, and their volumes V_j: gathered by 32-bit index where the
// set's coordinates fit one, else loaded one by one. Lanes past count repeat the last entry.
template <std::size_t DIM, bool Reversed = false>
__attribute__((target("avx2"))) inline void gather_offsets(const ifpm_particles &p, const index_t *stencil,
                                                           std::size_t count, const double *from,
                                                           double_lanes *r, double_lanes &volume) {
  if (count == 4 && p.n * DIM <= static_cast<std::size_t>(std::numeric_limits<int>::max())) {
    const __m128i index = _mm_loadu_si128(reinterpret_cast<const __m128i *>(stencil));
    const __m128i coordinate = _mm_mullo_epi32(index, _mm_set1_epi32(static_cast<int>(DIM)));
    // the masked form with every lane set: GCC 12 warns of the plain one's undefined source
    const __m256d none = _mm256_setzero_pd(), every = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
    for (std::size_t d = 0; d < DIM; ++d) {
      const auto x = reinterpret_cast<double_lanes>(_mm256_mask_i32gather_pd(none, &p.positions[d], coordinate, every, 8));
      r[d] = Reversed ? from[d] - x : x - from[d];
    }
    volume = reinterpret_cast<double_lanes>(_mm256_mask_i32gather_pd(none, p.volumes.data(), index, every, 8));
    return;
  }
  for (std::size_t l = 0; l < 4; ++l) {
    const index_t j = stencil[std::min(l, count - 1)];
    for (std::size_t d = 0; d < DIM; ++d) {
      const double x = p.positions[j * DIM + d];
      r[d][l] = Reversed ? from[d] - x : x - from[d];
    }
    volume[l] = p.volumes[j];
  }
}

// kernel.shape_in<DIM>(shape_of, r, dshape) at four offsets r (one vector per coordinate).
template <std::size_t DIM, class Shape>
__attribute__((target("avx2"))) inline double_lanes shape_lanes(const ifpm_kernel &kernel, const Shape &shape_of,
                                                                const double_lanes *r, double_lanes *dshape) {
  const double_lanes zero = {}, one = zero + 1.0;
  double_lanes r2 = r[0] * r[0];  // the scalar's 0 + r_0^2 is r_0^2 to the bit
  for (std::size_t d = 1; d < DIM; ++d) r2 += r[d] * r[d];
  const double_lanes dist = reinterpret_cast<double_lanes>(_mm256_sqrt_pd(reinterpret_cast<__m256d>(r2)));
  const double_lanes q = dist * kernel.inverse_h;
  double_lanes w, dwdq;
  shape_of.of_lanes(DIM, q, &w, &dwdq);
  const auto within = q < kernel.type->support_q, apart = dist > 0.0;
  w = within ? w : zero;
  dwdq = within ? dwdq : zero;
  const double_lanes radial = apart ? dwdq / (apart ? dist : one) : zero;  // no lane divides by 0
  for (std::size_t d = 0; d < DIM; ++d) dshape[d] = radial * r[d];
  return w;
}

// Four stencil entries' M components (v[k], lane l: entry l's component k) stored entry after
// entry, M doubles each, at out: a transpose in registers (M = 2, 3, 4: order 1 in 1D to 3D).
template <std::size_t M>
__attribute__((target("avx2"))) inline void store_four_entries(const double_lanes *lanes, double *out) {
  __m256d v[M];
  for (std::size_t k = 0; k < M; ++k) v[k] = reinterpret_cast<__m256d>(lanes[k]);
  const __m256d ab_even = _mm256_unpacklo_pd(v[0], v[1]), ab_odd = _mm256_unpackhi_pd(v[0], v[1]);
  if constexpr (M == 2) {  // [a0 b0 a2 b2], [a1 b1 a3 b3]
    _mm256_storeu_pd(out, _mm256_permute2f128_pd(ab_even, ab_odd, 0x20));
    _mm256_storeu_pd(out + 4, _mm256_permute2f128_pd(ab_even, ab_odd, 0x31));
  } else if constexpr (M == 3) {  // entry l: [a_l b_l], then c_l
    _mm_storeu_pd(out, _mm256_castpd256_pd128(ab_even));
    _mm_storeu_pd(out + 3, _mm256_castpd256_pd128(ab_odd));
    _mm_storeu_pd(out + 6, _mm256_extractf128_pd(ab_even, 1));
    _mm_storeu_pd(out + 9, _mm256_extractf128_pd(ab_odd, 1));
    const __m128d c_low = _mm256_castpd256_pd128(v[2]), c_high = _mm256_extractf128_pd(v[2], 1);
    _mm_store_sd(out + 2, c_low);
    _mm_storeh_pd(out + 5, c_low);
    _mm_store_sd(out + 8, c_high);
    _mm_storeh_pd(out + 11, c_high);
  } else {
    static_assert(M == 4, "order 1: 2, 3 or 4 components");
    const __m256d cd_even = _mm256_unpacklo_pd(v[2], v[3]), cd_odd = _mm256_unpackhi_pd(v[2], v[3]);
    _mm256_storeu_pd(out, _mm256_permute2f128_pd(ab_even, cd_even, 0x20));
    _mm256_storeu_pd(out + 4, _mm256_permute2f128_pd(ab_odd, cd_odd, 0x20));
    _mm256_storeu_pd(out + 8, _mm256_permute2f128_pd(ab_even, cd_even, 0x31));
    _mm256_storeu_pd(out + 12, _mm256_permute2f128_pd(ab_odd, cd_odd, 0x31));
  }
}

// The first count <= 4 entries of store_four_entries: all four at once, the rest one by one.
template <std::size_t M>
__attribute__((target("avx2"))) inline void store_entries(const double_lanes *lanes, std::size_t count,
                                                          double *out) {
  if (count == 4) return store_four_entries<M>(lanes, out);
  for (std::size_t l = 0; l < count; ++l)
    for (std::size_t k = 0; k < M; ++k) out[l * M + k] = lanes[k][l];
}

// combine_partials (approx/plan.hpp) of the four partial sums in a vector's lanes.
__attribute__((target("avx2"))) inline double combine_lanes(const double_lanes &partial) {
  return (partial[0] + partial[1]) + (partial[2] + partial[3]);
}

// |v| in every lane (the sign bit cleared, as std::fabs does).
__attribute__((target("avx2"))) inline double_lanes absolute(const double_lanes &v) {
  return reinterpret_cast<double_lanes>(_mm256_andnot_pd(_mm256_set1_pd(-0.0), reinterpret_cast<__m256d>(v)));
}

}  // namespace ifpm

#endif
#endif
