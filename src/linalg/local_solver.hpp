// Small dense solves for the per-particle systems of FPM and IFPM, on storage preallocated
// once per thread (no allocation per particle).
//
// GSL's error handler is global to the caller's program and aborts by default, and GSL's
// routines for these solves can reach it: gsl_linalg_LU_decomp (GSL 2.7) allocates on every
// call and reports a failed allocation there; the SVDs can fail to converge. So the LU
// (small_lu.hpp) and the SVD of these at most 10-column systems (order 2 in 3D) are small ones
// of our own.
#ifndef IFPM_LINALG_LOCAL_SOLVER_HPP
#define IFPM_LINALG_LOCAL_SOLVER_HPP

#include <cstddef>
#include <vector>

namespace ifpm {

class LocalSolver {
 public:
  // m: order of the square systems (1..4 at order 1; 3, 6, 10 at order 2); max_rows: most rows a
  // least-squares system may have; gradient_columns: the columns after the value that share the
  // gradient's scale in pseudo_inverse (m - 1 by default); the columns after them (an order-2
  // system's Hessian) share a scale of their own.
  LocalSolver(std::size_t m, std::size_t max_rows,
              std::size_t gradient_columns = static_cast<std::size_t>(-1));

  // Inverts the m x m row-major matrix into inverse (m x m, row-major) by LU with partial
  // pivoting, after equilibrating rows and columns by powers of two (exact): A' = R A C,
  // A^-1 = C A'^-1 R. Returns the 1-norm condition number of A', so that a system that is
  // only badly scaled (spacing 1 in x and 1e-6 in y) is not mistaken for a degenerate one;
  // +Inf (inverse not written) when a pivot vanishes to working precision.
  double invert(const double *matrix, double *inverse);

  // invert() of count <= 4 matrices: conds[i] = invert(matrices[i], inverses[i]), the same bits,
  // four at a time (one per lane) on AVX2 CPUs for m <= 4.
  void invert_several(std::size_t count, const double *const *matrices, double *const *inverses, double *conds);

  // Pseudo-inverse of the rows x m row-major matrix (rows >= m) by SVD of the row- and column-
  // equilibrated matrix (for least squares: rows weighted by their largest entry; columns
  // 1..m-1 are gradient components and share one scale, so that the minimum-norm answer of
  // a rank-deficient system sets the unseen gradient direction to 0; the Hessian columns
  // likewise), dropping singular values below s_max / cond_max. Writes pinv
  // (m x rows, row-major) and returns the rank kept (0 when the matrix is zero or not finite,
  // pinv then all zero).
  std::size_t pseudo_inverse(const double *matrix, std::size_t rows, double cond_max, double *pinv);

 private:
  void jacobi_svd(std::size_t rows);
  // jacobi_svd with m_ = M known at compile time (0: at run time), so that its loops unroll.
  template <std::size_t M>
  void jacobi_svd_of(std::size_t rows);

  std::size_t m_, max_rows_, hessian_first_;
  std::vector<double> u_, v_, s_, row_scale_, column_scale_;  // pseudo_inverse's work arrays
};

}  // namespace ifpm

#endif
