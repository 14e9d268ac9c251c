// Quintic B-spline, Morris (1996): support 3h.
#include <cmath>

#include "kernels/kernel.hpp"

namespace {

double quintic_sigma(std::size_t dim) {
  switch (dim) {
    case 1: return 1.0 / 120.0;
    case 2: return 7.0 / (478.0 * M_PI);
    default: return 1.0 / (120.0 * M_PI);
  }
}

void quintic_shape(std::size_t, double q, double *w, double *dwdq) {
  const double a = 3.0 - q, b = 2.0 - q, c = 1.0 - q;
  const double a4 = a * a * a * a, b4 = b * b * b * b, c4 = c * c * c * c;
  *w = a4 * a;
  *dwdq = -5.0 * a4;
  if (q < 2.0) {
    *w -= 6.0 * b4 * b;
    *dwdq += 30.0 * b4;
  }
  if (q < 1.0) {
    *w += 15.0 * c4 * c;
    *dwdq -= 75.0 * c4;
  }
}

void quintic_shape2(std::size_t dim, double q, double *w, double *dwdq, double *d2wdq2) {
  quintic_shape(dim, q, w, dwdq);
  const double a = 3.0 - q, b = 2.0 - q, c = 1.0 - q;
  *d2wdq2 = 20.0 * a * a * a;
  if (q < 2.0) *d2wdq2 -= 120.0 * b * b * b;
  if (q < 1.0) *d2wdq2 += 300.0 * c * c * c;
}

const ifpm_kernel_type quintic_spline_type = {"quintic_spline", 3.0, quintic_sigma, quintic_shape,
                                              quintic_shape2};

}  // namespace

extern "C" {
IFPM_API const ifpm_kernel_type *ifpm_kernel_quintic_spline = &quintic_spline_type;
}
