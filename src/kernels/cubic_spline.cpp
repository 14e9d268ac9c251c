// Cubic B-spline, Monaghan (1992): support 2h.
#include <cmath>

#include "kernels/kernel.hpp"

namespace {

double cubic_sigma(std::size_t dim) {
  switch (dim) {
    case 1: return 2.0 / 3.0;
    case 2: return 10.0 / (7.0 * M_PI);
    default: return 1.0 / M_PI;
  }
}

void cubic_shape(std::size_t, double q, double *w, double *dwdq) {
  if (q < 1.0) {
    *w = 1.0 - 1.5 * q * q + 0.75 * q * q * q;
    *dwdq = -3.0 * q + 2.25 * q * q;
  } else {
    const double s = 2.0 - q;
    *w = 0.25 * s * s * s;
    *dwdq = -0.75 * s * s;
  }
}

void cubic_shape2(std::size_t dim, double q, double *w, double *dwdq, double *d2wdq2) {
  cubic_shape(dim, q, w, dwdq);
  *d2wdq2 = q < 1.0 ? -3.0 + 4.5 * q : 1.5 * (2.0 - q);
}

const ifpm_kernel_type cubic_spline_type = {"cubic_spline", 2.0, cubic_sigma, cubic_shape, cubic_shape2};

}  // namespace

extern "C" {
IFPM_API const ifpm_kernel_type *ifpm_kernel_cubic_spline = &cubic_spline_type;
}
