// Cholesky solves of small symmetric positive definite systems (IFPM's normal equations, 2 to
// 10 unknowns), unrolled where the size is known at compile time.
#pragma once

#include <cmath>
#include <cstddef>

namespace ifpm {

// Solves the m x m symmetric positive definite system A X = B (B: m x columns, row-major) in
// place by Cholesky (A's lower triangle becomes the factor, B becomes X); false when a pivot
// is not positive. M is m where the caller knows it at compile time (0: m at run time): the
// loops over the systems' 3 to 10 rows then unroll, the same operations in the same order (doc/benchmarks.md,
// "Figures behind the code's comments").
template <std::size_t M>
bool cholesky_solve_of(double *a, std::size_t m, double *b, std::size_t columns) {
  const std::size_t size = M > 0 ? M : m;
  for (std::size_t j = 0; j < size; ++j) {
    double pivot = a[j * size + j];
    for (std::size_t k = 0; k < j; ++k) pivot -= a[j * size + k] * a[j * size + k];
    if (!(pivot > 0)) return false;
    a[j * size + j] = std::sqrt(pivot);
    for (std::size_t i = j + 1; i < size; ++i) {
      double v = a[i * size + j];
      for (std::size_t k = 0; k < j; ++k) v -= a[i * size + k] * a[j * size + k];
      a[i * size + j] = v / a[j * size + j];
    }
  }
  for (std::size_t c = 0; c < columns; ++c) {
    for (std::size_t i = 0; i < size; ++i) {  // L y = b
      double v = b[i * columns + c];
      for (std::size_t k = 0; k < i; ++k) v -= a[i * size + k] * b[k * columns + c];
      b[i * columns + c] = v / a[i * size + i];
    }
    for (std::size_t i = size; i-- > 0;) {  // L^T x = y
      double v = b[i * columns + c];
      for (std::size_t k = i + 1; k < size; ++k) v -= a[k * size + i] * b[k * columns + c];
      b[i * columns + c] = v / a[i * size + i];
    }
  }
  return true;
}

// The sizes IFPM solves: dim + 1 unknowns at order 1, (dim + 1)(dim + 2) / 2 at order 2.
inline bool cholesky_solve(double *a, std::size_t m, double *b, std::size_t columns) {
  switch (m) {
    case 2: return cholesky_solve_of<2>(a, m, b, columns);
    case 3: return cholesky_solve_of<3>(a, m, b, columns);
    case 4: return cholesky_solve_of<4>(a, m, b, columns);
    case 6: return cholesky_solve_of<6>(a, m, b, columns);
    case 10: return cholesky_solve_of<10>(a, m, b, columns);
    default: return cholesky_solve_of<0>(a, m, b, columns);
  }
}

}  // namespace ifpm
