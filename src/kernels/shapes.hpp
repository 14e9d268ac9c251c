// The built-in kernels' shapes as inline functions, shared by their kernel type objects (which
// take their function pointers) and by the plan builders' inner loops, which call them directly:
// the indirect call through ifpm_kernel_type::shape saved and restored a dozen registers per
// neighbour (about 40 of FPM's 108 instructions per neighbour in 2D, measured with callgrind).
// The same source in both places, so the same results to the bit.
#ifndef IFPM_KERNELS_SHAPES_HPP
#define IFPM_KERNELS_SHAPES_HPP

#include <cmath>
#include <cstddef>
#include <utility>

#include "kernels/kernel.hpp"

namespace ifpm {
namespace shapes {

// The order-1 shapes (NAME_of) are templates over Real: double, or a vector of doubles (the
// vector extension of GCC and Clang) with which the AVX2 builds evaluate four stencil entries
// at once (kernels/shape_lanes.hpp). Every
// piece is computed and the one that applies selected, so the same source gives each lane the
// scalar's operations in the scalar's order: the same bits. Always inlined, so that the lanes'
// code is built for the AVX2 function that calls it; q by reference (a 32-byte vector by value
// draws GCC's note on its ABI). NAME(dim, q, w, dwdq) is the double one, for the kernel types.

// Cubic B-spline, Monaghan (1992): support 2h.
template <class Real>
[[gnu::always_inline]] inline void cubic_of(std::size_t, const Real &q, Real *w, Real *dwdq) {
  const Real s = 2.0 - q;
  *w = q < 1.0 ? 1.0 - 1.5 * q * q + 0.75 * q * q * q : 0.25 * s * s * s;
  *dwdq = q < 1.0 ? -3.0 * q + 2.25 * q * q : -0.75 * s * s;
}
inline void cubic(std::size_t dim, double q, double *w, double *dwdq) { cubic_of<double>(dim, q, w, dwdq); }
inline void cubic2(std::size_t dim, double q, double *w, double *dwdq, double *d2wdq2) {
  cubic(dim, q, w, dwdq);
  *d2wdq2 = q < 1.0 ? -3.0 + 4.5 * q : 1.5 * (2.0 - q);
}

// Quintic B-spline, Morris (1996): support 3h.
template <class Real>
[[gnu::always_inline]] inline void quintic_of(std::size_t, const Real &q, Real *w, Real *dwdq) {
  const Real a = 3.0 - q, b = 2.0 - q, c = 1.0 - q;
  const Real a4 = a * a * a * a, b4 = b * b * b * b, c4 = c * c * c * c;
  Real value = a4 * a, slope = -5.0 * a4;
  value = q < 2.0 ? value - 6.0 * b4 * b : value;
  slope = q < 2.0 ? slope + 30.0 * b4 : slope;
  *w = q < 1.0 ? value + 15.0 * c4 * c : value;
  *dwdq = q < 1.0 ? slope - 75.0 * c4 : slope;
}
inline void quintic(std::size_t dim, double q, double *w, double *dwdq) { quintic_of<double>(dim, q, w, dwdq); }
inline void quintic2(std::size_t dim, double q, double *w, double *dwdq, double *d2wdq2) {
  quintic(dim, q, w, dwdq);
  const double a = 3.0 - q, b = 2.0 - q, c = 1.0 - q;
  *d2wdq2 = 20.0 * a * a * a;
  if (q < 2.0) *d2wdq2 -= 120.0 * b * b * b;
  if (q < 1.0) *d2wdq2 += 300.0 * c * c * c;
}

// Wendland C2 with r = q/2: psi_{3,1}(r) = (1-r)^4 (4r+1) in 2D and 3D, psi_{1,1}(r) =
// (1-r)^3 (3r+1) in 1D.
template <class Real>
[[gnu::always_inline]] inline void wendland_of(std::size_t dim, const Real &q, Real *w, Real *dwdq) {
  const Real s = 1.0 - 0.5 * q;
  if (dim == 1) {
    *w = s * s * s * (1.5 * q + 1.0);
    *dwdq = -3.0 * q * s * s;
  } else {
    const Real s3 = s * s * s;
    *w = s3 * s * (2.0 * q + 1.0);
    *dwdq = -5.0 * q * s3;
  }
}
inline void wendland(std::size_t dim, double q, double *w, double *dwdq) { wendland_of<double>(dim, q, w, dwdq); }
inline void wendland2(std::size_t dim, double q, double *w, double *dwdq, double *d2wdq2) {
  wendland(dim, q, w, dwdq);
  const double s = 1.0 - 0.5 * q;
  *d2wdq2 = dim == 1 ? 3.0 * s * (1.5 * q - 1.0) : 5.0 * s * s * (2.0 * q - 1.0);
}

// The shapes as the plan builders call them (of, of2: ifpm_kernel_type's shape and shape2), one
// type per inlined kernel; IndirectShape (kernel.hpp) serves any other through its pointers.
// of_lanes: the order-1 shape of a vector of q (`lanes` says a shape has it).
#define IFPM_SHAPE(NAME, FIRST, SECOND)                                                                 \
  struct NAME {                                                                                         \
    static constexpr bool lanes = true;                                                                 \
    void of(std::size_t dim, double q, double *w, double *dwdq) const { FIRST(dim, q, w, dwdq); }         \
    template <class Vector>                                                                             \
    [[gnu::always_inline]] void of_lanes(std::size_t dim, const Vector &q, Vector *w, Vector *dwdq) const { \
      FIRST##_of<Vector>(dim, q, w, dwdq);                                                              \
    }                                                                                                   \
    void of2(std::size_t dim, double q, double *w, double *dwdq, double *d2wdq2) const {                \
      SECOND(dim, q, w, dwdq, d2wdq2);                                                                  \
    }                                                                                                   \
  };
IFPM_SHAPE(Cubic, cubic, cubic2)
IFPM_SHAPE(Quintic, quintic, quintic2)
IFPM_SHAPE(Wendland, wendland, wendland2)
#undef IFPM_SHAPE

}  // namespace shapes

// Calls build(shape) with the shape of the kernel type, so that the caller's loops are compiled
// once per polynomial kernel with its shape inlined; the Gaussian (whose exp costs more than the
// call) and any other type go through the type's pointers.
template <class Build>
decltype(auto) with_shape(const ifpm_kernel_type *type, Build &&build) {
  if (type == ifpm_kernel_cubic_spline) return std::forward<Build>(build)(shapes::Cubic{});
  if (type == ifpm_kernel_wendland_c2) return std::forward<Build>(build)(shapes::Wendland{});
  if (type == ifpm_kernel_quintic_spline) return std::forward<Build>(build)(shapes::Quintic{});
  return std::forward<Build>(build)(IndirectShape{type});
}

}  // namespace ifpm

#endif
