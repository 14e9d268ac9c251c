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
  double inverse_h;      // 1 / h
  double gradient_norm;  // norm / h

  // The unnormalised shape w(|r|/h) and, if dshape is not null, h times its gradient,
  // dw/dq r/|r| (zero at r = 0, where every kernel here is flat). Both are O(1) whatever h,
  // which is what the moment systems use. r has dim finite entries.
  double shape(const double *r, double *dshape) const {
    switch (dim) {
      case 1: return shape_in<1>(r, dshape);
      case 2: return shape_in<2>(r, dshape);
      default: return shape_in<3>(r, dshape);
    }
  }

  // W(r) and, if grad is not null, dW/dr = (norm / h) dw/dq r/|r|.
  double eval(const double *r, double *grad) const {
    switch (dim) {
      case 1: return eval_in<1>(r, grad);
      case 2: return eval_in<2>(r, grad);
      default: return eval_in<3>(r, grad);
    }
  }

  // shape() and eval() for a dimension DIM == dim known at compile time, so that the plan
  // builders' inner loops unroll (the same arithmetic, so the same results).
  template <std::size_t DIM>
  double shape_in(const double *r, double *dshape) const {
    double r2 = 0;
    for (std::size_t d = 0; d < DIM; ++d) r2 += r[d] * r[d];
    const double dist = std::sqrt(r2);
    const double q = dist * inverse_h;
    double w = 0, dwdq = 0;
    if (q < type->support_q) type->shape(DIM, q, &w, &dwdq);
    if (dshape) {
      const double radial = dist > 0 ? dwdq / dist : 0.0;
      for (std::size_t d = 0; d < DIM; ++d) dshape[d] = radial * r[d];
    }
    return w;
  }
  template <std::size_t DIM>
  double eval_in(const double *r, double *grad) const {
    const double w = shape_in<DIM>(r, grad);
    if (grad)
      for (std::size_t d = 0; d < DIM; ++d) grad[d] *= gradient_norm;
    return norm * w;
  }
};

namespace ifpm {
ifpm_kernel make_kernel(const ifpm_kernel_type *type, std::size_t dim, double h);
}

#endif
