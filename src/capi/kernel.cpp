// C API of kernels: lookup by name, alloc with checks, evaluation.
#include <algorithm>
#include <cstring>
#include <initializer_list>

#include "core/checks.hpp"
#include "core/guard.hpp"
#include "kernels/kernel.hpp"

using ifpm::guarded;

namespace ifpm {

ifpm_kernel make_kernel(const ifpm_kernel_type *type, std::size_t dim, double h) {
  // h^dim may underflow to 0 for a tiny h: the norm is then +Inf and ifpm_kernel_alloc refuses it.
  const double volume = std::pow(h, static_cast<double>(dim));
  const double norm = volume > 0 ? type->sigma(dim) / volume : HUGE_VAL;
  return ifpm_kernel{type, dim, h, type->support_q * h, norm, 1.0 / h, norm / h};
}

}  // namespace ifpm

extern "C" {

IFPM_API const ifpm_kernel_type *ifpm_kernel_type_by_name(const char *name) {
  if (name == nullptr) {
    IFPM_RAISE(IFPM_EINVAL, "ifpm_kernel_type_by_name: name is NULL");
    return nullptr;
  }
  for (const ifpm_kernel_type *type : {ifpm_kernel_cubic_spline, ifpm_kernel_quintic_spline,
                                       ifpm_kernel_wendland_c2, ifpm_kernel_gaussian})
    if (std::strcmp(type->name, name) == 0) return type;
  IFPM_RAISE(IFPM_EINVAL,
             "ifpm_kernel_type_by_name: unknown kernel \"%.64s\" (cubic_spline, quintic_spline, "
             "wendland_c2, gaussian)", name);
  return nullptr;
}

IFPM_API ifpm_kernel *ifpm_kernel_alloc(const ifpm_kernel_type *T, size_t dim, double h) {
  static const char *fn = "ifpm_kernel_alloc";
  return ifpm::guarded_alloc<ifpm_kernel>(fn, [&]() -> ifpm_kernel * {
    if (T == nullptr) {
      IFPM_RAISE(IFPM_EINVAL, "%s: T is NULL", fn);
      return nullptr;
    }
    if (!ifpm::valid_dim(dim)) {
      IFPM_RAISE(IFPM_EINVAL, "%s: dim is %zu, must be 1, 2 or 3", fn, dim);
      return nullptr;
    }
    if (!(std::isfinite(h) && h > 0)) {
      IFPM_RAISE(IFPM_EINVAL, "%s: h is %g, must be finite and > 0", fn, h);
      return nullptr;
    }
    ifpm_kernel kernel = ifpm::make_kernel(T, dim, h);
    // W and dW/dr must stay finite over the support: bound the shape and its slope by sampling.
    double shape_max = 0, slope_max = 0;
    for (int s = 0; s < 512; ++s) {
      double w = 0, dwdq = 0;
      T->shape(dim, T->support_q * s / 512.0, &w, &dwdq);
      shape_max = std::max(shape_max, std::fabs(w));
      slope_max = std::max(slope_max, std::fabs(dwdq));
    }
    if (!(std::isfinite(kernel.norm) && kernel.norm > 0 && std::isfinite(kernel.support) &&
          std::isfinite(kernel.inverse_h) && std::isfinite(kernel.gradient_norm) &&
          std::isfinite(2 * kernel.norm * shape_max) && std::isfinite(2 * kernel.norm * slope_max / h))) {
      IFPM_RAISE(IFPM_EINVAL, "%s: h = %g overflows the kernel's normalisation in %zu D", fn, h, dim);
      return nullptr;
    }
    return new ifpm_kernel(kernel);
  });
}

IFPM_API void ifpm_kernel_free(ifpm_kernel *k) { delete k; }

IFPM_API const char *ifpm_kernel_name(const ifpm_kernel *k) { return k ? k->type->name : nullptr; }

IFPM_API double ifpm_kernel_h(const ifpm_kernel *k) { return k ? k->h : 0.0; }

IFPM_API size_t ifpm_kernel_dim(const ifpm_kernel *k) { return k ? k->dim : 0; }

IFPM_API double ifpm_kernel_support(const ifpm_kernel *k) { return k ? k->support : 0.0; }

IFPM_API int ifpm_kernel_eval(const ifpm_kernel *k, const double *r, double *w, double *grad) {
  static const char *fn = "ifpm_kernel_eval";
  return guarded(fn, [&]() -> int {
    IFPM_REQUIRE_NONNULL(fn, k);
    IFPM_REQUIRE_NONNULL(fn, r);
    IFPM_REQUIRE_NONNULL(fn, w);
    if (int rc = ifpm::check_finite(fn, "r", r, k->dim)) return rc;
    double gradient[3];
    *w = k->eval(r, gradient);
    if (grad)
      for (size_t d = 0; d < k->dim; ++d) grad[d] = gradient[d];
    return IFPM_SUCCESS;
  });
}

IFPM_API int ifpm_kernel_eval_hessian(const ifpm_kernel *k, const double *r, double *w, double *grad, double *hess) {
  static const char *fn = "ifpm_kernel_eval_hessian";
  return guarded(fn, [&]() -> int {
    IFPM_REQUIRE_NONNULL(fn, k);
    IFPM_REQUIRE_NONNULL(fn, r);
    IFPM_REQUIRE_NONNULL(fn, hess);
    if (int rc = ifpm::check_finite(fn, "r", r, k->dim)) return rc;
    double gradient[3], hessian[6];
    const double value = k->eval_hessian(r, gradient, hessian);
    const size_t components = k->dim * (k->dim + 1) / 2;
    // W and its gradient are bounded at alloc; the curvature norm / h^2 of a tiny h may not be.
    for (size_t e = 0; e < components; ++e)
      if (!std::isfinite(hessian[e]))
        return IFPM_RAISE(IFPM_EDOM, "%s: the Hessian overflows (h = %g too small in %zu D)", fn, k->h, k->dim);
    if (w) *w = value;
    if (grad)
      for (size_t d = 0; d < k->dim; ++d) grad[d] = gradient[d];
    for (size_t e = 0; e < components; ++e) hess[e] = hessian[e];
    return IFPM_SUCCESS;
  });
}

}  // extern "C"
