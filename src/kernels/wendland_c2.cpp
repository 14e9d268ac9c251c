// Wendland C2 (Wendland 1995), support 2h, with r = q/2: 2D and 3D use
// psi_{3,1}(r) = (1-r)^4 (4r+1); 1D uses its own C2 member psi_{1,1}(r) = (1-r)^3 (3r+1).
#include <cmath>

#include "kernels/kernel.hpp"
#include "kernels/shapes.hpp"

namespace {

double wendland_sigma(std::size_t dim) {
  switch (dim) {
    case 1: return 5.0 / 8.0;
    case 2: return 7.0 / (4.0 * M_PI);
    default: return 21.0 / (16.0 * M_PI);
  }
}

const ifpm_kernel_type wendland_c2_type = {"wendland_c2", 2.0, wendland_sigma, ifpm::shapes::wendland,
                                           ifpm::shapes::wendland2};

}  // namespace

extern "C" {
IFPM_API const ifpm_kernel_type *ifpm_kernel_wendland_c2 = &wendland_c2_type;
}
