// Kernel type objects and the kernel handle. A kernel type supplies the dimensionless shape
// w(q), dw/dq and d2w/dq2 on q in [0, support_q) and its normalisation per dimension; the handle fixes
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
  // The same w and dw/dq and the curvature d2w/dq2 (second-order FPM's basis). Every kernel
  // here has dw/dq(0) = 0, which makes its Hessian at r = 0 the isotropic d2w/dq2(0) / h^2.
  void (*shape2)(std::size_t dim, double q, double *w, double *dwdq, double *d2wdq2);
};

namespace ifpm {
// A kernel type's shape called through its pointers: what the kernel handle's shape_in() and
// friends use unless the caller passes a shape it knows (kernels/shapes.hpp inlines the
// built-in ones).
struct IndirectShape {
  static constexpr bool lanes = false;  // no vector form (kernels/shapes.hpp)
  const ifpm_kernel_type *type;
  void of(std::size_t dim, double q, double *w, double *dwdq) const { type->shape(dim, q, w, dwdq); }
  void of2(std::size_t dim, double q, double *w, double *dwdq, double *d2wdq2) const {
    type->shape2(dim, q, w, dwdq, d2wdq2);
  }
};
}  // namespace ifpm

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
    return shape_in<DIM>(ifpm::IndirectShape{type}, r, dshape);
  }
  // shape_in() with the type's shape given as an object (IndirectShape or kernels/shapes.hpp's),
  // which the compiler can inline.
  template <std::size_t DIM, class Shape>
  double shape_in(const Shape &shape_of, const double *r, double *dshape) const {
    double r2 = 0;
    for (std::size_t d = 0; d < DIM; ++d) r2 += r[d] * r[d];
    const double dist = std::sqrt(r2);
    const double q = dist * inverse_h;
    double w = 0, dwdq = 0;
    if (q < type->support_q) shape_of.of(DIM, q, &w, &dwdq);
    if (dshape) {
      const double radial = dist > 0 ? dwdq / dist : 0.0;
      for (std::size_t d = 0; d < DIM; ++d) dshape[d] = radial * r[d];
    }
    return w;
  }
  template <std::size_t DIM>
  double eval_in(const double *r, double *grad) const {
    return eval_in<DIM>(ifpm::IndirectShape{type}, r, grad);
  }
  template <std::size_t DIM, class Shape>
  double eval_in(const Shape &shape_of, const double *r, double *grad) const {
    const double w = shape_in<DIM>(shape_of, r, grad);
    if (grad)
      for (std::size_t d = 0; d < DIM; ++d) grad[d] *= gradient_norm;
    return norm * w;
  }

  // shape_in() with, in d2shape, h^2 times the Hessian of w(|r|/h), upper triangle row by row
  // (DIM(DIM+1)/2 entries: 1D xx; 2D xx xy yy; 3D xx xy xz yy yz zz):
  //   h^2 d2w/dr_a dr_b = w'' u_a u_b + (w'/q) (delta_ab - u_a u_b),  u = r/|r|,
  // and w'' delta_ab at r = 0 (where w'/q tends to w''(0)). dshape may be null.
  template <std::size_t DIM>
  double shape_hessian_in(const double *r, double *dshape, double *d2shape) const {
    return shape_hessian_in<DIM>(ifpm::IndirectShape{type}, r, dshape, d2shape);
  }
  template <std::size_t DIM, class Shape>
  double shape_hessian_in(const Shape &shape_of, const double *r, double *dshape, double *d2shape) const {
    double r2 = 0;
    for (std::size_t d = 0; d < DIM; ++d) r2 += r[d] * r[d];
    const double dist = std::sqrt(r2);
    const double q = dist * inverse_h;
    double w = 0, dwdq = 0, d2wdq2 = 0;
    if (q < type->support_q) shape_of.of2(DIM, q, &w, &dwdq, &d2wdq2);
    double u[DIM];
    for (std::size_t d = 0; d < DIM; ++d) u[d] = dist > 0 ? r[d] / dist : 0.0;
    if (dshape) {  // as shape_in() computes it, to the bit
      const double radial_slope = dist > 0 ? dwdq / dist : 0.0;
      for (std::size_t d = 0; d < DIM; ++d) dshape[d] = radial_slope * r[d];
    }
    const double tangential = q > 0 ? dwdq / q : d2wdq2;
    const double radial = d2wdq2 - tangential;
    std::size_t e = 0;
    for (std::size_t a = 0; a < DIM; ++a)
      for (std::size_t b = a; b < DIM; ++b) d2shape[e++] = radial * u[a] * u[b] + (a == b ? tangential : 0.0);
    return w;
  }
  // W(r), dW/dr (if grad is not null) and the Hessian of W, upper triangle as shape_hessian_in().
  template <std::size_t DIM>
  double eval_hessian_in(const double *r, double *grad, double *hess) const {
    const double w = shape_hessian_in<DIM>(r, grad, hess);
    if (grad)
      for (std::size_t d = 0; d < DIM; ++d) grad[d] *= gradient_norm;
    for (std::size_t e = 0; e < DIM * (DIM + 1) / 2; ++e) hess[e] *= gradient_norm * inverse_h;
    return norm * w;
  }
  double eval_hessian(const double *r, double *grad, double *hess) const {
    switch (dim) {
      case 1: return eval_hessian_in<1>(r, grad, hess);
      case 2: return eval_hessian_in<2>(r, grad, hess);
      default: return eval_hessian_in<3>(r, grad, hess);
    }
  }
};

namespace ifpm {
ifpm_kernel make_kernel(const ifpm_kernel_type *type, std::size_t dim, double h);
}

#endif
