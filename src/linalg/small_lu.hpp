// LU factorisation with partial pivoting of a small dense matrix (FPM/IFPM's m <= 10 systems,
// the positive stencils' <= 19 moments), in place and without allocating.
//
// Written here rather than called from GSL: gsl_linalg_LU_decomp (GSL 2.7) allocates its
// pivot workspace on every call (3 allocations, measured with valgrind) and reports a failed
// allocation through GSL's global error handler, which aborts the caller's program by default;
// for matrices this small the textbook algorithm (Golub & Van Loan, Alg. 3.4.1, the one GSL
// documents) is a dozen lines and several times cheaper than the call.
#ifndef IFPM_LINALG_SMALL_LU_HPP
#define IFPM_LINALG_SMALL_LU_HPP

#include <cmath>
#include <cstddef>
#include <utility>

namespace ifpm {

// Factorises the row-major m x m matrix a as P a = L U (L unit lower triangular below the
// diagonal, U on and above it); row r of P a is row permutation[r] of a. Returns false, with a
// partly factorised, if a pivot is not above pivot_floor in magnitude (or is not a number).
inline bool lu_factorise(double *a, std::size_t m, std::size_t *permutation, double pivot_floor) {
  for (std::size_t r = 0; r < m; ++r) permutation[r] = r;
  for (std::size_t k = 0; k < m; ++k) {
    std::size_t pivot = k;
    for (std::size_t r = k + 1; r < m; ++r)
      if (std::fabs(a[r * m + k]) > std::fabs(a[pivot * m + k])) pivot = r;
    if (!(std::fabs(a[pivot * m + k]) > pivot_floor)) return false;
    if (pivot != k) {
      for (std::size_t c = 0; c < m; ++c) std::swap(a[k * m + c], a[pivot * m + c]);
      std::swap(permutation[k], permutation[pivot]);
    }
    for (std::size_t r = k + 1; r < m; ++r) {
      const double factor = a[r * m + k] /= a[k * m + k];
      for (std::size_t c = k + 1; c < m; ++c) a[r * m + c] -= factor * a[k * m + c];
    }
  }
  return true;
}

// Solves a x = b from lu_factorise's factors; x may be b.
inline void lu_solve(const double *lu, std::size_t m, const std::size_t *permutation, const double *b,
                     double *x) {
  double y[32];                          // m <= 32
  for (std::size_t r = 0; r < m; ++r) {  // L y = P b
    double sum = b[permutation[r]];
    for (std::size_t c = 0; c < r; ++c) sum -= lu[r * m + c] * y[c];
    y[r] = sum;
  }
  for (std::size_t r = m; r-- > 0;) {  // U x = y
    double sum = y[r];
    for (std::size_t c = r + 1; c < m; ++c) sum -= lu[r * m + c] * x[c];
    x[r] = sum / lu[r * m + r];
  }
}

}  // namespace ifpm

#endif
