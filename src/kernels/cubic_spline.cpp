// Cubic B-spline, Monaghan (1992): support 2h.
#include <cmath>

#include "kernels/kernel.hpp"
#include "kernels/shapes.hpp"

namespace {

double cubic_sigma(std::size_t dim) {
  switch (dim) {
    case 1: return 2.0 / 3.0;
    case 2: return 10.0 / (7.0 * M_PI);
    default: return 1.0 / M_PI;
  }
}

const ifpm_kernel_type cubic_spline_type = {"cubic_spline", 2.0, cubic_sigma, ifpm::shapes::cubic,
                                            ifpm::shapes::cubic2};

}  // namespace

extern "C" {
IFPM_API const ifpm_kernel_type *ifpm_kernel_cubic_spline = &cubic_spline_type;
}
