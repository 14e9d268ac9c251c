// Gaussian exp(-q^2) truncated at q = 3 and renormalised so that the truncated kernel still
// integrates to one (the untruncated constants would leave a 1e-4 deficit).
#include <cmath>

#include "kernels/kernel.hpp"

namespace {

constexpr double cutoff = 3.0;

double gaussian_sigma(std::size_t dim) {
  const double tail = std::exp(-cutoff * cutoff);
  switch (dim) {
    case 1: return 1.0 / (std::sqrt(M_PI) * std::erf(cutoff));
    case 2: return 1.0 / (M_PI * (1.0 - tail));
    default: return 1.0 / (std::pow(M_PI, 1.5) * std::erf(cutoff) - 2.0 * M_PI * cutoff * tail);
  }
}

void gaussian_shape(std::size_t, double q, double *w, double *dwdq) {
  *w = std::exp(-q * q);
  *dwdq = -2.0 * q * *w;
}

void gaussian_shape2(std::size_t dim, double q, double *w, double *dwdq, double *d2wdq2) {
  gaussian_shape(dim, q, w, dwdq);
  *d2wdq2 = (4.0 * q * q - 2.0) * *w;
}

const ifpm_kernel_type gaussian_type = {"gaussian", cutoff, gaussian_sigma, gaussian_shape, gaussian_shape2};

}  // namespace

extern "C" {
IFPM_API const ifpm_kernel_type *ifpm_kernel_gaussian = &gaussian_type;
}
