/**
 * @file ifpm_kernel.h
 * @brief Smoothing kernels W(r, h): type objects in the GSL style and kernel handles.
 *
 * All kernels are radial, normalised so that their integral over R^dim is 1, and have compact
 * support. The gradient returned is dW/dr with respect to the argument vector r.
 */
#ifndef IFPM_KERNEL_H
#define IFPM_KERNEL_H

#include <stddef.h>
#include <ifpm/ifpm_export.h>

IFPM_BEGIN_DECLS

/** Opaque kernel type (a table of functions, like gsl_interp_type). */
typedef struct ifpm_kernel_type ifpm_kernel_type;

/** Cubic B-spline (Monaghan 1992), support 2h, 1D norm 2/(3h), 2D 10/(7 pi h^2), 3D 1/(pi h^3). */
IFPM_API extern const ifpm_kernel_type *ifpm_kernel_cubic_spline;
/** Quintic B-spline (Morris 1996), support 3h. */
IFPM_API extern const ifpm_kernel_type *ifpm_kernel_quintic_spline;
/** Wendland C2 (Wendland 1995; 1D uses the C2 function of Wendland's 1D family), support 2h. */
IFPM_API extern const ifpm_kernel_type *ifpm_kernel_wendland_c2;
/** Gaussian exp(-q^2), truncated at q = 3 and renormalised over the truncated ball. */
IFPM_API extern const ifpm_kernel_type *ifpm_kernel_gaussian;

/**
 * @brief Look a kernel type up by name: "cubic_spline", "quintic_spline", "wendland_c2", "gaussian".
 * @return the type, or NULL if name is NULL or unknown (IFPM_EINVAL in ifpm_last_error()).
 */
IFPM_API const ifpm_kernel_type *ifpm_kernel_type_by_name(const char *name);

/** Opaque kernel: a type with a dimension and a smoothing length. */
typedef struct ifpm_kernel ifpm_kernel;

/**
 * @brief Allocate a kernel of type T in dim dimensions with smoothing length h.
 * @param T a kernel type (not NULL)
 * @param dim 1, 2 or 3
 * @param h smoothing length, finite and > 0
 * @return the kernel, or NULL with the reason in ifpm_last_error().
 */
IFPM_API ifpm_kernel *ifpm_kernel_alloc(const ifpm_kernel_type *T, size_t dim, double h);

/** @brief Free a kernel; NULL is a no-op. */
IFPM_API void ifpm_kernel_free(ifpm_kernel *k);

/** @brief Name of the kernel's type, e.g. "cubic_spline" (NULL if k is NULL). */
IFPM_API const char *ifpm_kernel_name(const ifpm_kernel *k);

/** @brief Smoothing length h (0 if k is NULL). */
IFPM_API double ifpm_kernel_h(const ifpm_kernel *k);

/** @brief Dimension of the kernel (0 if k is NULL). */
IFPM_API size_t ifpm_kernel_dim(const ifpm_kernel *k);

/** @brief Support radius: W(r) = 0 for |r| >= support (0 if k is NULL). */
IFPM_API double ifpm_kernel_support(const ifpm_kernel *k);

/**
 * @brief Evaluate W(r) and optionally its gradient.
 * @param k the kernel
 * @param r dim finite doubles
 * @param w output: W(r)
 * @param grad output, dim doubles: dW/dr (may be NULL)
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL k, r or w; IFPM_EDOM if r is not finite.
 *         Nothing is written on failure. Complexity O(dim).
 */
IFPM_API int ifpm_kernel_eval(const ifpm_kernel *k, const double *r, double *w, double *grad);

/**
 * @brief Evaluate W(r), its gradient and its Hessian (second-order FPM's basis).
 * @param k the kernel
 * @param r dim finite doubles
 * @param w output: W(r) (may be NULL)
 * @param grad output, dim doubles: dW/dr (may be NULL)
 * @param hess output, dim(dim+1)/2 doubles: d2W/dr_a dr_b, upper triangle row by row
 *        (1D xx; 2D xx xy yy; 3D xx xy xz yy yz zz). Continuous in r for the splines and
 *        Wendland C2; the truncated Gaussian's jumps to 0 at its cutoff |r| = 3h.
 * @return IFPM_SUCCESS; IFPM_EINVAL for NULL k, r or hess; IFPM_EDOM if r is not finite or h is
 *         so small that the Hessian overflows. Nothing is written on failure. Complexity O(dim^2).
 */
IFPM_API int ifpm_kernel_eval_hessian(const ifpm_kernel *k, const double *r, double *w, double *grad, double *hess);

IFPM_END_DECLS

#endif /* IFPM_KERNEL_H */
