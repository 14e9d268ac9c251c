// Kernel type objects and the kernel handle. A kernel type supplies the dimensionless shape
// w(q) and dw/dq on q in [0, support_q) and its normalisation per dimension; the handle fixes
// dim and h so that W(r) = norm * w(|r|/h) with norm = sigma_dim / h^dim.
#ifndef IFPM_KERNELS_KERNEL_HPP
#define IFPM_KERNELS_KERNEL_HPP

#include <cmath>
#include <cstddef>

#include <ifpm/ifpm_kernel.h>

struct ifpm_kernel_type {
  const char *name;
  double support_q;                        // W = 0 for q >= support_q
  double (*sigma)(std::size_t dim);        // normalisation constant for h = 1
  void (*shape)(std::size_t dim, double q, double *w, double *dwdq);  // q in [0, support_q)
};

struct ifpm_kernel {
  const ifpm_kernel_type *type;
  std::size_t dim;
  double h;
  double support;  // support_q * h
  double norm;     // sigma(dim) / h^dim

  // W(r) and, if grad is not null, dW/dr. r has dim entries, assumed finite.
  double eval(const double *r, double *grad) const {
    double r2 = 0;
    for (std::size_t d = 0; d < dim; ++d) r2 += r[d] * r[d];
    const double dist = std::sqrt(r2);
    const double q = dist / h;
    double w = 0, dwdq = 0;
    if (q < type->support_q) type->shape(dim, q, &w, &dwdq);
    if (grad) {
      // dW/dr = (norm dw/dq / h) r/|r|, in that order so that nothing overflows for tiny h;
      // zero at r = 0 where every kernel here is flat.
      const double slope = norm * dwdq / h;
      for (std::size_t d = 0; d < dim; ++d) grad[d] = dist > 0 ? slope * (r[d] / dist) : 0.0;
    }
    return norm * w;
  }
};

namespace ifpm {
ifpm_kernel make_kernel(const ifpm_kernel_type *type, std::size_t dim, double h);
}

#endif
