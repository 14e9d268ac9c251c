// Quintic B-spline, Morris (1996): support 3h.
#include <cmath>

#include "kernels/kernel.hpp"
#include "kernels/shapes.hpp"

namespace {

double quintic_sigma(std::size_t dim) {
  switch (dim) {
    case 1: return 1.0 / 120.0;
    case 2: return 7.0 / (478.0 * M_PI);
    default: return 1.0 / (120.0 * M_PI);
  }
}

const ifpm_kernel_type quintic_spline_type = {"quintic_spline", 3.0, quintic_sigma, ifpm::shapes::quintic,
                                              ifpm::shapes::quintic2};

}  // namespace

extern "C" {
IFPM_API const ifpm_kernel_type *ifpm_kernel_quintic_spline = &quintic_spline_type;
}
