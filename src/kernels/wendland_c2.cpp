// Wendland C2 (Wendland 1995), support 2h, with r = q/2: 2D and 3D use
// psi_{3,1}(r) = (1-r)^4 (4r+1); 1D uses its own C2 member psi_{1,1}(r) = (1-r)^3 (3r+1).
#include <cmath>

#include "kernels/kernel.hpp"

namespace {

double wendland_sigma(std::size_t dim) {
  switch (dim) {
    case 1: return 5.0 / 8.0;
    case 2: return 7.0 / (4.0 * M_PI);
    default: return 21.0 / (16.0 * M_PI);
  }
}

void wendland_shape(std::size_t dim, double q, double *w, double *dwdq) {
  const double s = 1.0 - 0.5 * q;
  if (dim == 1) {
    *w = s * s * s * (1.5 * q + 1.0);
    *dwdq = -3.0 * q * s * s;
  } else {
    const double s3 = s * s * s;
    *w = s3 * s * (2.0 * q + 1.0);
    *dwdq = -5.0 * q * s3;
  }
}

void wendland_shape2(std::size_t dim, double q, double *w, double *dwdq, double *d2wdq2) {
  wendland_shape(dim, q, w, dwdq);
  const double s = 1.0 - 0.5 * q;
  *d2wdq2 = dim == 1 ? 3.0 * s * (1.5 * q - 1.0) : 5.0 * s * s * (2.0 * q - 1.0);
}

const ifpm_kernel_type wendland_c2_type = {"wendland_c2", 2.0, wendland_sigma, wendland_shape, wendland_shape2};

}  // namespace

extern "C" {
IFPM_API const ifpm_kernel_type *ifpm_kernel_wendland_c2 = &wendland_c2_type;
}
