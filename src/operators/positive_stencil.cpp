// Second-order positive stencils for the Laplacian (after B. Seibold, "Minimal positive
// stencils in meshfree finite difference methods for the Poisson equation", CMAME 198, 2008):
//   lap u_i ~ sum_j w_j (u_j - u_i),   w_j >= 0,
// with weights that reproduce the Laplacian of every quadratic, i.e. the moment conditions
//   sum_j w_j r_j = 0,   sum_j w_j r_j r_j^T = 2 I     (r_j = x_j - x_i),
// and, where the neighbours allow it, of every cubic too (sum_j w_j r_j r_j r_j = 0), which
// cancels the leading error of a one-sided stencil (near faces, on disordered particles).
// Positivity is what div(grad) lacks: it makes the operator stable (pair_laplacian.hpp).
//
// Of the positive weights satisfying the moments we take the closest to the candidates' own
// weights omega_j: the quadratic program
//   min sum_j w_j^2 / omega_j   subject to   sum_j w_j p_j = b,  w >= 0
// (p_j the monomials of r_j), whose dual is the smooth concave problem
//   max_lambda  b . lambda - 1/2 sum_j omega_j max(0, p_j . lambda)^2,
//   w_j = omega_j max(0, p_j . lambda).
// Its few unknowns (5 or 9 in 2D, 9 or 19 in 3D) are found by Newton's method on the dual
// with a backtracking line search (the dual is piecewise quadratic, so this ends in a handful of
// steps). A tiny ridge on lambda keeps the dual bounded where no positive stencil exists (all
// neighbours on one side of the particle, or within a disc through it, as next to a face with
// few particles): the weights are then the positive ones closest to meeting the moments, still
// stable but not consistent there; such particles are counted.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <memory>
#include <new>

#include "linalg/small_lu.hpp"
#include "operators/pair_laplacian.hpp"

namespace ifpm {
namespace {

// IFPM's positive stencil looks for its weights among this many nearest particles per
// dimension (1D, 2D, 3D): enough to surround a particle of a disordered set (measured in
// doc/scenes.md), few enough to stay local like IFPM's gradient. Rows without a consistent
// stencil widen from this count, whatever the method.
constexpr std::size_t nearest_candidate_count[] = {6, 30, 60};

// Below this pivot of the unit-diagonal Gram matrix the moments cannot be told apart.
constexpr double pivot_floor = 1e-13;
// The moments are met when every residual (of targets 0 and 2) is below this.
constexpr double moment_tolerance = 1e-8;
// The dual's ridge relative to the largest diagonal entry of its Hessian, and its optimality.
constexpr double relative_ridge = 1e-12;
constexpr double converged_gradient = 1e-12;
constexpr int max_newton_steps = 30;
// A particle without a consistent stencil among its candidates tries again among its
// widening_factor times, then widening_factor^2 times more nearest particles.
constexpr std::size_t widening_rounds = 2, widening_factor = 4;

// The moment conditions of one degree (2: exact for quadratics; 3: also for cubics) over the
// scaled offsets s = r / R: monomials s_a, s_a s_b (a <= b), s_a s_b s_c (a <= b <= c), and the
// Newton step of the dual, solved by LU with partial pivoting (small_lu.hpp: GSL's LU
// allocates on every call and reports failure through its aborting error handler).
class MomentSystem {
 public:
  MomentSystem(std::size_t dim, std::size_t degree)
      : dim_(dim),
        degree_(degree),
        q_(dim + dim * (dim + 1) / 2 + (degree == 3 ? dim * (dim + 1) * (dim + 2) / 6 : 0)),
        scale_(q_),
        target_(q_, 0.0),
        upper_(q_ * q_),
        lu_(q_ * q_),
        rhs_(q_),
        solution_(q_),
        permutation_(q_) {
    // b: 2 for the s_a^2 monomials, 0 for every other one.
    std::size_t k = dim_;
    for (std::size_t a = 0; a < dim_; ++a)
      for (std::size_t b = a; b < dim_; ++b, ++k) target_[k] = a == b ? 2.0 : 0.0;
  }
  std::size_t unknowns() const { return q_; }
  const std::vector<double> &target() const { return target_; }

  void monomials(const double *s, double *p) const {
    std::size_t k = 0;
    for (std::size_t a = 0; a < dim_; ++a) p[k++] = s[a];
    for (std::size_t a = 0; a < dim_; ++a)
      for (std::size_t b = a; b < dim_; ++b) p[k++] = s[a] * s[b];
    if (degree_ == 3)
      for (std::size_t a = 0; a < dim_; ++a)
        for (std::size_t b = a; b < dim_; ++b)
          for (std::size_t c = b; c < dim_; ++c) p[k++] = s[a] * s[b] * s[c];
  }

  // Solves (sum_{j active} omega_j p_j p_j^T + ridge I) step = gradient, the dual's Newton
  // step; false if that matrix is singular to working precision.
  bool newton_step(const std::vector<double> &p, const std::vector<double> &omega,
                   const std::vector<char> &active, double ridge, const std::vector<double> &gradient,
                   std::vector<double> &step) {
    std::fill(upper_.begin(), upper_.end(), 0.0);
    for (std::size_t j = 0; j < omega.size(); ++j) {
      if (!active[j]) continue;
      const double *pj = &p[j * q_];
      double *row = upper_.data();
      for (std::size_t a = 0; a < q_; ++a, row += q_) {
        const double wa = omega[j] * pj[a];
        for (std::size_t b = a; b < q_; ++b) row[b] += wa * pj[b];
      }
    }
    for (std::size_t a = 0; a < q_; ++a) upper_[a * q_ + a] += ridge;
    // Symmetric scaling to a unit diagonal, so that one pivot floor fits every monomial.
    for (std::size_t a = 0; a < q_; ++a) {
      const double diagonal = upper_[a * q_ + a];
      if (!(diagonal > 0)) return false;
      scale_[a] = 1.0 / std::sqrt(diagonal);
    }
    for (std::size_t a = 0; a < q_; ++a) {
      for (std::size_t b = a; b < q_; ++b)
        lu_[a * q_ + b] = lu_[b * q_ + a] = upper_[a * q_ + b] * scale_[a] * scale_[b];
      rhs_[a] = gradient[a] * scale_[a];
    }
    if (!lu_factorise(lu_.data(), q_, permutation_.data(), pivot_floor)) return false;
    lu_solve(lu_.data(), q_, permutation_.data(), rhs_.data(), solution_.data());
    for (std::size_t a = 0; a < q_; ++a) step[a] = solution_[a] * scale_[a];
    return true;
  }

 private:
  std::size_t dim_, degree_, q_;
  std::vector<double> scale_, target_;
  std::vector<double> upper_;  // the Hessian's upper triangle, row-major, before scaling
  std::vector<double> lu_, rhs_, solution_;
  std::vector<std::size_t> permutation_;
};

// Scratch of one particle's solve, reused from particle to particle.
struct DualScratch {
  std::vector<double> p, projection, lambda, trial, gradient, step;
  std::vector<char> active;
};

// The dual objective b . lambda - 1/2 sum_j omega_j max(0, p_j . lambda)^2 - 1/2 mu |lambda|^2,
// and the projections p_j . lambda it needs.
double dual_value(const MomentSystem &system, const std::vector<double> &omega, double ridge,
                  const std::vector<double> &lambda, DualScratch &scratch) {
  const std::size_t q = system.unknowns();
  double value = 0;
  for (std::size_t a = 0; a < q; ++a)
    value += system.target()[a] * lambda[a] - 0.5 * ridge * lambda[a] * lambda[a];
  for (std::size_t j = 0; j < omega.size(); ++j) {
    double dot = 0;
    for (std::size_t a = 0; a < q; ++a) dot += scratch.p[j * q + a] * lambda[a];
    scratch.projection[j] = dot;
    if (dot > 0) value -= 0.5 * omega[j] * dot * dot;
  }
  return value;
}

// One particle's positive weights for `system`, always written; true if they meet the moments.
bool positive_weights(MomentSystem &system, const std::vector<double> &offsets, std::size_t dim,
                      const std::vector<double> &omega, DualScratch &scratch, std::vector<double> &weights) {
  const std::size_t m = omega.size(), q = system.unknowns();
  weights.assign(m, 0.0);
  if (m < q) return false;
  scratch.p.resize(m * q);
  for (std::size_t k = 0; k < m; ++k) system.monomials(&offsets[k * dim], &scratch.p[k * q]);
  // The ridge, relative to the moments' scale, keeps the dual bounded when no positive stencil
  // exists; the weights are then the positive ones closest to meeting the moments.
  double largest_diagonal = 0;
  for (std::size_t j = 0; j < m; ++j)
    for (std::size_t a = 0; a < q; ++a)
      largest_diagonal = std::max(largest_diagonal, omega[j] * scratch.p[j * q + a] * scratch.p[j * q + a]);
  const double ridge = relative_ridge * largest_diagonal;
  scratch.projection.assign(m, 0.0);
  scratch.lambda.assign(q, 0.0), scratch.trial.assign(q, 0.0), scratch.step.assign(q, 0.0);
  scratch.gradient = system.target();
  scratch.active.assign(m, 1);  // the first step: the unconstrained minimum
  double value = 0;
  for (int newton = 0; newton < max_newton_steps; ++newton) {
    if (!system.newton_step(scratch.p, omega, scratch.active, ridge, scratch.gradient, scratch.step)) break;
    // Backtracking (Armijo) along the ascent direction; the first step is taken whole.
    double slope = 0;
    for (std::size_t a = 0; a < q; ++a) slope += scratch.gradient[a] * scratch.step[a];
    double t = 1, trial_value = 0;
    bool improved = false;
    for (int halving = 0; halving < 50; ++halving, t *= 0.5) {
      for (std::size_t a = 0; a < q; ++a) scratch.trial[a] = scratch.lambda[a] + t * scratch.step[a];
      trial_value = dual_value(system, omega, ridge, scratch.trial, scratch);
      if ((improved = newton == 0 || trial_value >= value + 1e-4 * t * slope)) break;
    }
    if (!improved) break;
    scratch.lambda.swap(scratch.trial);
    value = trial_value;
    // w = omega max(0, p . lambda); the dual's gradient is b - sum_j w_j p_j - mu lambda.
    scratch.gradient = system.target();
    for (std::size_t j = 0; j < m; ++j) {
      scratch.active[j] = scratch.projection[j] > 0;
      weights[j] = scratch.active[j] ? omega[j] * scratch.projection[j] : 0.0;
      for (std::size_t a = 0; a < q; ++a) scratch.gradient[a] -= weights[j] * scratch.p[j * q + a];
    }
    double largest_gradient = 0;
    for (std::size_t a = 0; a < q; ++a) {
      scratch.gradient[a] -= ridge * scratch.lambda[a];
      largest_gradient = std::max(largest_gradient, std::fabs(scratch.gradient[a]));
    }
    if (largest_gradient <= converged_gradient) break;
  }
  // Whether the moments hold: b - sum_j w_j p_j.
  double largest_residual = 0;
  for (std::size_t a = 0; a < q; ++a) {
    double residual = system.target()[a];
    for (std::size_t j = 0; j < m; ++j) residual -= weights[j] * scratch.p[j * q + a];
    largest_residual = std::max(largest_residual, std::fabs(residual));
  }
  return largest_residual <= moment_tolerance;
}

}  // namespace

PairLaplacian nearest_candidates(const LaplacianPoints &points, const NeighbourSearch &search,
                                 std::size_t count, const std::vector<bool> *only) {
  const std::size_t rows = points.rows;
  PairLaplacian candidates;
  candidates.offsets.reserve(rows + 1);
  IndexList nearest;
  std::vector<double> distance2;
  for (std::size_t i = 0; i < rows; ++i) {
    if (only && !(*only)[i]) {
      candidates.offsets.push_back(candidates.neighbours.size());
      continue;
    }
    search.nearest_of(static_cast<index_t>(i), count, nearest, distance2);
    // (1 - r^2 / (1.1 r_count)^2)^2: bounded as r -> 0, so a close pair gets no outsized weight
    // (its offset's monomials are small) and does not stiffen the Laplacian.
    const double reach2 = nearest.empty() ? 0 : 1.21 * distance2.back();
    for (std::size_t k = 0; k < nearest.size(); ++k) {
      if (!(distance2[k] > 0)) continue;  // coincident: no difference to take
      const double taper = 1 - distance2[k] / reach2;
      candidates.neighbours.push_back(nearest[k]);
      candidates.weights.push_back(taper * taper);
    }
    candidates.offsets.push_back(candidates.neighbours.size());
  }
  return candidates;
}

PairLaplacian ifpm_candidates(const LaplacianPoints &points, const NeighbourSearch *search) {
  std::unique_ptr<NeighbourSearch> own_search;
  if (!search) {
    own_search = make_neighbour_search(points.positions, points.n, points.dim);
    search = own_search.get();
  }
  return nearest_candidates(points, *search, nearest_candidate_count[points.dim - 1]);
}

namespace {

// One thread's solvers and scratch, reused from particle to particle.
struct RowSolver {
  explicit RowSolver(std::size_t dim) : dim(dim), cubic(dim, 3), quadratic(dim, 2) {}

  // Particle i's weights over its candidates into all_weights (x units); true if consistent.
  bool solve(const LaplacianPoints &points, const PairLaplacian &candidates, std::size_t i,
             std::vector<double> &all_weights) {
    const std::size_t first = candidates.offsets[i], m = candidates.offsets[i + 1] - first;
    const double *xi = &points.positions[i * dim];
    // Offsets scaled by the farthest candidate, so the monomials are O(1) at every spacing.
    double radius2 = 0;
    offsets.assign(m * dim, 0.0), s2.assign(m, 0.0);
    for (std::size_t k = 0; k < m; ++k) {
      const double *xj = &points.positions[candidates.neighbours[first + k] * dim];
      for (std::size_t d = 0; d < dim; ++d) {
        offsets[k * dim + d] = xj[d] - xi[d];
        s2[k] += offsets[k * dim + d] * offsets[k * dim + d];
      }
      radius2 = std::max(radius2, s2[k]);
    }
    for (std::size_t k = 0; k < m; ++k) {
      s2[k] /= radius2;
      for (std::size_t d = 0; d < dim; ++d) offsets[k * dim + d] /= std::sqrt(radius2);
    }
    omega.assign(candidates.weights.begin() + first, candidates.weights.begin() + first + m);

    // Exact for cubics where the neighbours allow it, else for quadratics, else the positive
    // weights closest to that.
    const bool consistent = positive_weights(cubic, offsets, dim, omega, scratch, weights) ||
                            positive_weights(quadratic, offsets, dim, omega, scratch, weights);
    double weight_sum = 0;
    for (double w : weights) weight_sum += w;
    if (!(weight_sum > 0)) {  // fewer candidates than moments: lap |s|^2 = 2 dim only
      double moment = 0;
      for (std::size_t k = 0; k < m; ++k) moment += omega[k] * s2[k];
      for (std::size_t k = 0; k < m; ++k)
        weights[k] = moment > 0 ? 2.0 * static_cast<double>(dim) * omega[k] / moment : 0;
    }
    for (std::size_t k = 0; k < m; ++k) all_weights[first + k] = weights[k] / radius2;  // s to x units
    return consistent;
  }

  std::size_t dim;
  MomentSystem cubic, quadratic;
  std::vector<double> offsets, omega, weights, s2;
  DualScratch scratch;
};

// The stencils of the rows with want[i], from their candidates: weights in candidate order
// (0 where unused) and whether each is consistent. Rows are independent (parallel).
void solve_rows(const LaplacianPoints &points, const PairLaplacian &candidates, const std::vector<bool> &want,
                int threads, std::vector<double> &all_weights, std::vector<char> &consistent) {
  const std::size_t rows = points.rows;
  all_weights.assign(candidates.weights.size(), 0.0);
  consistent.assign(rows, 0);
  std::atomic<bool> out_of_memory{false};
  (void)threads;  // unused without OpenMP
#pragma omp parallel num_threads(threads)
  {
    // No exception may cross the OpenMP region, nor skip the loop's barrier.
    std::unique_ptr<RowSolver> solver;
    try {
      solver = std::make_unique<RowSolver>(points.dim);
    } catch (...) {
      out_of_memory.store(true);
    }
#pragma omp for schedule(dynamic, 64)
    for (std::size_t i = 0; i < rows; ++i) {
      if (!solver || out_of_memory.load(std::memory_order_relaxed)) continue;
      if (!want[i] || candidates.offsets[i + 1] == candidates.offsets[i]) continue;  // isolated: no Laplacian
      try {
        consistent[i] = solver->solve(points, candidates, i, all_weights);
      } catch (...) {
        out_of_memory.store(true);
      }
    }
  }
  if (out_of_memory.load()) throw std::bad_alloc();
}

}  // namespace

PairLaplacian positive_laplacian(const LaplacianPoints &points, const PairLaplacian &candidates,
                                 const NeighbourSearch *search, int threads) {
  const std::size_t n = points.n, rows = points.rows;
  std::vector<bool> want(rows, true);
  std::vector<double> weights;
  std::vector<char> consistent;
  solve_rows(points, candidates, want, threads, weights, consistent);

  // Each row: (candidate set, weights) of the first round that made it consistent.
  std::vector<const PairLaplacian *> row_set(rows, &candidates);
  std::vector<const std::vector<double> *> row_weights(rows, &weights);
  std::vector<PairLaplacian> wider_sets;
  std::vector<std::vector<double>> wider_weights;
  wider_sets.reserve(widening_rounds), wider_weights.reserve(widening_rounds);
  std::size_t count = nearest_candidate_count[points.dim - 1];
  std::unique_ptr<NeighbourSearch> own_search;
  for (std::size_t round = 0; round < widening_rounds && n > 1; ++round) {
    for (std::size_t i = 0; i < rows; ++i) want[i] = !consistent[i];
    if (std::find(want.begin(), want.end(), true) == want.end()) break;
    if (!search) {  // built once, and only when some row needs a wider set
      own_search = make_neighbour_search(points.positions, n, points.dim);
      search = own_search.get();
    }
    count = std::min(count * widening_factor, n - 1);
    wider_sets.push_back(nearest_candidates(points, *search, count, &want));
    wider_weights.emplace_back();
    std::vector<char> wider_consistent;
    solve_rows(points, wider_sets.back(), want, threads, wider_weights.back(), wider_consistent);
    for (std::size_t i = 0; i < rows; ++i)
      if (want[i] && wider_consistent[i]) {
        consistent[i] = 1;
        row_set[i] = &wider_sets.back();
        row_weights[i] = &wider_weights.back();
      }
    if (count == n - 1) break;
  }

  PairLaplacian stencil;
  stencil.offsets.reserve(rows + 1);
  for (std::size_t i = 0; i < rows; ++i) {
    const PairLaplacian &set = *row_set[i];
    for (std::size_t e = set.offsets[i]; e < set.offsets[i + 1]; ++e) {
      if (!((*row_weights[i])[e] > 0)) continue;
      stencil.neighbours.push_back(set.neighbours[e]);
      stencil.weights.push_back((*row_weights[i])[e]);
    }
    stencil.offsets.push_back(stencil.neighbours.size());
  }
  stencil.consistent = std::move(consistent);
  return stencil;
}

}  // namespace ifpm
