// IFPM order 2's stencils: the quadratic fit through the nearest set with its shells of
// equidistant candidates completed, the Hessian gain that screens it, and its least-squares
// repair (doc/methods.md, Second order).
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "approx/ifpm_stencils.hpp"
#include "linalg/cholesky.hpp"

namespace ifpm {
namespace {

// ||C||_1 ||C^+||_1 of a least-squares fit over `rows` scaled rows of C (fill_system()), pinv
// its pseudo-inverse (m x rows, row-major): the 1-norm condition number that
// LocalSolver::invert() estimates for a square system.
double ls_cond(const double *system, const double *pinv, std::size_t rows, std::size_t m) {
  double system_norm = 0, solution_norm = 0;
  for (std::size_t c = 0; c < m; ++c) {
    double sum = 0;
    for (std::size_t r = 0; r < rows; ++r) sum += std::fabs(system[r * m + c]);
    system_norm = std::max(system_norm, sum);
  }
  for (std::size_t r = 0; r < rows; ++r) {
    double sum = 0;
    for (std::size_t c = 0; c < m; ++c) sum += std::fabs(pinv[c * rows + r]);
    solution_norm = std::max(solution_norm, sum);
  }
  const double cond = system_norm * solution_norm;
  return std::isfinite(cond) ? cond : std::numeric_limits<double>::infinity();
}

// The largest 1-norm of a Hessian row of the weights of a fit (solution: m x columns, row-major,
// over the first `rows` columns, offsets over scale), in units of reference^-2. Apply's Hessian
// errs by up to about this gain times eps |f| / reference^2 from the rounding of f alone,
// whatever cond says: a stencil whose points all lie near x_i (random points on a line come
// within 1e-5 spacings of each other at 10^5 points) has a well-conditioned scaled system, but
// its Hessian rows carry 1 / scale^2 with the scale far below the spacing.
double hessian_gain(const double *solution, std::size_t columns, std::size_t rows, std::size_t m,
                    std::size_t dim, double scale, double reference) {
  double gain = 0;
  for (std::size_t e = dim + 1; e < m; ++e) {
    double sum = 0;
    for (std::size_t s = 0; s < rows; ++s) sum += std::fabs(solution[e * columns + s]);
    gain = std::max(gain, sum);
  }
  const double ratio = reference / scale;
  return gain * ratio * ratio;
}

// Order 2 repairs a stencil whose hessian_gain() exceeds this (1D, 2D, 3D; reference: the
// distance to the farthest of the candidate_count(m) nearest). See doc/methods.md (Second order).
// Measured on the nearest sets that pass STENCIL_COND (grids: every interior one): 1D random
// points median 234, 99th percentile 1e4, the largest 6e6 (near-coincident neighbours); 2D random
// median 127, 99th percentile 874; 3D random median 92, 99th percentile 358; a 2D grid's 32 to 72,
// a 3D grid's 22. A gain g bounds apply's rounding of a Hessian by about g eps max|f| / reference^2,
// the reference some 6 spacings in 1D, 2.8 in 2D and 2.1 in 3D: the limits keep that at 0.08
// (1D: half of the particles repaired; at 1000, a third, the largest error of a quadratic came
// within a factor 2 of 100 eps max|f| / spacing^2) and 0.5 (2D, 3D) of that tolerance, and
// leave every grid stencil as it is.
constexpr double hessian_gain_limit[3] = {300, 400, 250};

// Relative difference of distances below which two candidates are equidistant from x_i (a
// shell of a lattice): far above the rounding of grid coordinates, far below what random
// points produce but once in 10^9.
constexpr double shell_tolerance = 1e-9;

// A cut shell is completed by averaging the exact fits through the nearer points and each
// choice of the shell's points, when there are at most this many choices (1D: 2, a 2D grid's
// interior: 6); by least squares over the whole shell otherwise (a 3D grid's interior: 495).
constexpr std::size_t max_shell_choices = 8;

std::size_t binomial(std::size_t n, std::size_t k) {
  std::size_t value = 1;
  for (std::size_t j = 1; j <= k; ++j) value = value * (n - k + j) / j;
  return value;
}

}  // namespace

// Order 2's nearest stencil: the m nearest candidates (scratch.nearest, the candidate_count(m)
// nearest, with their squared distances in scratch.dist2), fitted exactly. When the m-th nearest
// ties with the next (a lattice: its nearest m cut a shell of equidistant particles, and the
// index would pick which of them are taken), the whole shell joins the stencil, which stays
// symmetric: the average of the exact fits over the choices of the shell's points that pass
// repair_above (a choice on a conic is singular), or the least-squares fit over the nearer points
// and the whole shell when there are more than max_shell_choices. Writes its weights and returns
// true when its cond is at most repair_above and its hessian_gain() at most the limit; sets cond
// either way (the largest of the fits averaged; +Inf if singular or too few candidates) and
// rows_out to the size of the stencil.
bool order_two_nearest(const ifpm_particles &p, const double *xi, double repair_above, double fallback_cond,
                       const RowCheck &check, IfpmScratch &scratch, StencilBlock &block, double &cond,
                       std::size_t &rows_out) {
  const std::size_t dim = p.dim, m = (dim + 1) * (dim + 2) / 2;
  const std::vector<index_t> &candidates = scratch.nearest;
  cond = std::numeric_limits<double>::infinity();
  rows_out = 0;
  if (candidates.size() < m) return false;
  std::size_t rows = m, inner = m - 1;
  const double shell = scratch.dist2[m - 1];
  while (rows < candidates.size() && scratch.dist2[rows] <= shell * (1 + 2 * shell_tolerance)) ++rows;
  while (inner > 0 && scratch.dist2[inner - 1] >= shell * (1 - 2 * shell_tolerance)) --inner;
  rows_out = rows;
  std::vector<index_t> &stencil = scratch.chosen;
  stencil.assign(candidates.begin(), candidates.begin() + static_cast<std::ptrdiff_t>(rows));
  double *solution = scratch.chosen_inverse.data();
  double scale = 1;
  if (rows == m) {
    scale = fill_system(p, xi, stencil, m, m, scratch.chosen_system.data());
    cond = scratch.solver.invert(scratch.chosen_system.data(), solution);
  } else if (binomial(rows - inner, m - inner) <= max_shell_choices) {
    // Each choice: the inner points and m - inner of the shell's, nearest first in the stencil.
    // Their scales (the shell's distance) agree to shell_tolerance; each solution is brought to
    // the stencil's scale exactly (gradient rows times scale / its own, Hessian rows squared).
    scale = farthest_distance(p, xi, stencil);
    solution = scratch.inverse.data();
    std::fill(solution, solution + m * rows, 0.0);
    std::vector<index_t> &choice = scratch.chosen_from;
    const std::size_t need = m - inner, shell_size = rows - inner;
    std::size_t pick[10], position[10], fits = 0;
    for (std::size_t j = 0; j < need; ++j) pick[j] = j;
    double largest = 0;
    while (true) {
      choice.assign(stencil.begin(), stencil.begin() + static_cast<std::ptrdiff_t>(inner));
      for (std::size_t s = 0; s < inner; ++s) position[s] = s;
      for (std::size_t j = 0; j < need; ++j) {
        choice.push_back(stencil[inner + pick[j]]);
        position[inner + j] = inner + pick[j];
      }
      const double ratio = scale / fill_system(p, xi, choice, m, m, scratch.chosen_system.data());
      const double choice_cond =
          scratch.solver.invert(scratch.chosen_system.data(), scratch.chosen_inverse.data());
      if (choice_cond <= repair_above) {
        for (std::size_t c = 0; c < m; ++c) {
          const double to_scale = c == 0 ? 1 : c <= dim ? ratio : ratio * ratio;
          for (std::size_t s = 0; s < m; ++s)
            solution[c * rows + position[s]] += to_scale * scratch.chosen_inverse[c * m + s];
        }
        largest = std::max(largest, choice_cond);
        ++fits;
      }
      std::size_t k = need;  // next choice in lexicographic order
      while (k > 0 && pick[k - 1] == shell_size - need + (k - 1)) --k;
      if (k == 0) break;
      ++pick[k - 1];
      for (std::size_t j = k; j < need; ++j) pick[j] = pick[j - 1] + 1;
    }
    if (fits == 0) return false;
    for (std::size_t e = 0; e < m * rows; ++e) solution[e] /= static_cast<double>(fits);
    cond = largest;
  } else {
    scale = fill_system(p, xi, stencil, rows, m, scratch.chosen_system.data());
    if (scratch.solver.pseudo_inverse(scratch.chosen_system.data(), rows, fallback_cond, solution) == m)
      cond = ls_cond(scratch.chosen_system.data(), solution, rows, m);
  }
  if (!(cond <= repair_above)) return false;
  const double reference = std::sqrt(scratch.dist2.back());
  if (!(hessian_gain(solution, rows, rows, m, dim, scale, reference) <= hessian_gain_limit[dim - 1]))
    return false;
  return append_resolved(block, stencil, solution, rows, m, dim, scale, check);
}

// Order 2's repair 1: the least-squares fit over the k nearest candidates (scratch.nearest,
// squared distances in scratch.dist2) for the smallest k above first_rows that cuts no shell
// (shell_tolerance) and whose fit has ls_cond() <= repair_above and hessian_gain() <= the
// limit: the fewest, nearest points that meet both, so that the truncation error of a smooth
// field grows least. The k are screened by the normal equations M X = C^T (M = C^T C accumulated
// one candidate at a time, offsets over the farthest candidate's distance, X = C^+ when M is
// positive definite: a screen with cond <= repair_above loses at most cond^2 eps); the fit
// chosen is solved by the SVD. Writes scratch.chosen and the weights; returns false (nothing
// written) when no k passes.
bool order_two_least_squares(const ifpm_particles &p, const double *xi, double repair_above,
                             double fallback_cond, std::size_t first_rows, const RowCheck &check,
                             IfpmScratch &scratch, StencilBlock &block) {
  const std::size_t dim = p.dim, m = (dim + 1) * (dim + 2) / 2;
  const std::vector<index_t> &candidates = scratch.nearest;
  const std::size_t count = candidates.size();
  if (count <= first_rows) return false;
  const double scale = farthest_distance(p, xi, candidates);
  if (!(scale > 0)) return false;
  const double reference = std::sqrt(scratch.dist2.back());
  double *rows = scratch.system.data(), *solution = scratch.inverse.data();  // count x m, m x count
  for (std::size_t k = 0; k < count; ++k) {
    double o[3] = {};
    for (std::size_t d = 0; d < dim; ++d) o[d] = (p.positions[candidates[k] * dim + d] - xi[d]) / scale;
    taylor_row(o, dim, m, &rows[k * m]);
  }
  // Whether the fit over the `used` nearest passes, given M's lower triangle and C's column sums
  // over them.
  auto passes = [&](std::size_t used, const double *gram, const double *column_sum) {
    const std::size_t last = used - 1;
    if (!(scratch.dist2[last] > 0)) return false;
    double factor[100];
    for (std::size_t a = 0; a < m; ++a)
      for (std::size_t b = 0; b <= a; ++b) factor[a * m + b] = factor[b * m + a] = gram[a * m + b];
    for (std::size_t c = 0; c < m; ++c)
      for (std::size_t s = 0; s < used; ++s) solution[c * used + s] = rows[s * m + c];
    if (!cholesky_solve(factor, m, solution, used)) return false;
    // In the k nearest's own scale (fill_system()) the offsets are `stretch` times longer, the
    // gradient columns of C stretch times larger and the Hessian columns stretch^2 (C^+'s rows
    // the inverse): the cond order_two_nearest() would see.
    const double stretch = scale / std::sqrt(scratch.dist2[last]);
    double column_factor[10];
    for (std::size_t c = 0; c < m; ++c)
      column_factor[c] = c == 0 ? 1 : c <= dim ? stretch : stretch * stretch;
    double system_norm = 0, solution_norm = 0;
    for (std::size_t c = 0; c < m; ++c) system_norm = std::max(system_norm, column_sum[c] * column_factor[c]);
    for (std::size_t s = 0; s < used; ++s) {
      double sum = 0;
      for (std::size_t c = 0; c < m; ++c) sum += std::fabs(solution[c * used + s]) / column_factor[c];
      solution_norm = std::max(solution_norm, sum);
    }
    return system_norm * solution_norm <= repair_above &&
           hessian_gain(solution, used, used, m, dim, scale, reference) <= hessian_gain_limit[dim - 1];
  };
  auto accumulate = [&](std::size_t k, double *gram, double *column_sum) {
    const double *row = &rows[k * m];
    for (std::size_t a = 0; a < m; ++a) {
      column_sum[a] += std::fabs(row[a]);
      for (std::size_t b = 0; b <= a; ++b) gram[a * m + b] += row[a] * row[b];
    }
  };
  double gram[100] = {}, column_sum[10] = {};
  std::size_t chosen_rows = 0;
  for (std::size_t k = 0; k < count; ++k) {
    accumulate(k, gram, column_sum);
    const std::size_t used = k + 1;
    if (used <= first_rows || used < m) continue;
    if (used < count && scratch.dist2[used] <= scratch.dist2[k] * (1 + 2 * shell_tolerance)) continue;
    if (passes(used, gram, column_sum)) {
      chosen_rows = used;
      break;
    }
  }
  if (chosen_rows == 0) return false;
  std::vector<index_t> &stencil = scratch.chosen;
  stencil.assign(candidates.begin(), candidates.begin() + static_cast<std::ptrdiff_t>(chosen_rows));
  const double fit_scale = fill_system(p, xi, stencil, chosen_rows, m, scratch.chosen_system.data());
  if (scratch.solver.pseudo_inverse(scratch.chosen_system.data(), chosen_rows, fallback_cond,
                                    scratch.chosen_inverse.data()) != m)
    return false;
  return append_resolved(block, stencil, scratch.chosen_inverse.data(), chosen_rows, m, dim, fit_scale, check);
}

}  // namespace ifpm
