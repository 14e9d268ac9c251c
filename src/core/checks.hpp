// Argument checks shared by the C API layer. Each returns IFPM_SUCCESS or raises the error with
// a message naming the function, the argument and the first offending index.
#ifndef IFPM_CORE_CHECKS_HPP
#define IFPM_CORE_CHECKS_HPP

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>

#include "core/error.hpp"

namespace ifpm {

inline bool valid_dim(std::size_t dim) { return dim >= 1 && dim <= 3; }

// All n*dim entries finite; names the first bad one as name[dim*i+d], as in "x[2*7+1]".
inline int check_finite_points(const char *function, const char *name, const double *x,
                               std::size_t n, std::size_t dim) {
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t d = 0; d < dim; ++d) {
      const double value = x[i * dim + d];
      if (!std::isfinite(value))
        return IFPM_RAISE(IFPM_EDOM, "%s: %s[%zu*%zu+%zu] is %s", function, name, dim, i, d,
                          std::isnan(value) ? "NaN" : "Inf");
    }
  return IFPM_SUCCESS;
}

// All n entries finite; names the first bad one as name[i].
inline int check_finite(const char *function, const char *name, const double *x, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i)
    if (!std::isfinite(x[i]))
      return IFPM_RAISE(IFPM_EDOM, "%s: %s[%zu] is %s", function, name, i,
                        std::isnan(x[i]) ? "NaN" : "Inf");
  return IFPM_SUCCESS;
}

// All n entries finite (else the message of check_finite) and *largest = max |x[i]|, in one
// pass over x: apply's argument check reads each field once, as the stencil pass does. x * 0
// is NaN exactly for Inf and NaN, and a sum with a NaN in it stays NaN. The simd reductions let
// the compiler reorder max and sum into vector lanes (neither order changes these results);
// the first bad entry is looked up only on failure.
inline int check_finite_largest(const char *function, const char *name, const double *x, std::size_t n,
                                double *largest) {
  double most = 0;
  double probe = 0;
#if defined(__clang__)  // clang warns where instrumentation (TSan, fuzzing) keeps it scalar
#pragma clang diagnostic push
#pragma clang diagnostic ignored "-Wpass-failed"
#endif
#pragma omp simd reduction(max : most) reduction(+ : probe)
  for (std::size_t i = 0; i < n; ++i) {
    most = std::max(most, std::fabs(x[i]));
    probe += x[i] * 0.0;
  }
#if defined(__clang__)
#pragma clang diagnostic pop
#endif
  if (probe != 0) return check_finite(function, name, x, n);
  *largest = most;
  return IFPM_SUCCESS;
}

}  // namespace ifpm

#define IFPM_REQUIRE_NONNULL(function, arg) \
  do {                                      \
    if ((arg) == nullptr) return IFPM_RAISE(IFPM_EINVAL, "%s: %s is NULL", function, #arg); \
  } while (0)

#endif
