// The derivatives a scene takes, from the library's approximators (public API only):
//   gradient   - the scene method's first-order operator (one ifpm_approx_apply);
//   Laplacian  - as config.laplacian says:
//                positive  - ifpm_approx_apply_laplacian with IFPM_LAPLACIAN_POSITIVE: a
//                            positive, second-order stencil found among the kernel's neighbours
//                            (SPH, FPM) or the nearest particles (IFPM); the default for FPM and
//                            IFPM;
//                brookshaw - IFPM_LAPLACIAN_BROOKSHAW, SPH's
//                            lap u_i = sum_j 2 V_j (u_i - u_j) (r_ij . grad W_ij) / |r_ij|^2,
//                            the default for SPH;
//                div_grad  - the first-order operator applied to u and then to each gradient
//                            component (one ifpm_approx_apply_many over the dim components), summing
//                            the diagonal derivatives (1 + dim gradients of a field).
// The pair-form Laplacians (positive, brookshaw) are built for the particles that evolve only:
// their approximator is planned on the particles ordered free first (a stable partition) with
// ifpm_approx_init_targets(sources, NULL, free), so the rows of particles a boundary condition
// sets cost nothing. Without such particles one approximator serves gradient and Laplacian.
// Only what is asked for is built: no gradient approximator without a gradient or div_grad,
// no Laplacian stencil without a pair-form Laplacian.
#ifndef IFPM_SCENE_OPERATORS_HPP
#define IFPM_SCENE_OPERATORS_HPP

#include <cstddef>
#include <memory>
#include <vector>

#include <ifpm/ifpm_approx.h>

#include "scene/config.hpp"
#include "scene/layout.hpp"

namespace ifpm::scene {

struct OperatorCounts {
  std::size_t gradient_applications = 0;   // ifpm_approx_apply calls, one gradient of a field each
  std::size_t laplacian_applications = 0;  // of either form
  std::size_t stencil_applications = 0;    // of the pair-form Laplacian
};

struct ApproxFree {
  void operator()(ifpm_approx *a) const { ifpm_approx_free(a); }
};
using ApproxHandle = std::unique_ptr<ifpm_approx, ApproxFree>;

class Operators {
 public:
  // fixed[i]: particle i's value is set by a boundary condition (its Laplacian is not needed).
  Operators(const Config &config, const ParticleLayout &layout, const std::vector<bool> &fixed,
            bool need_gradient, bool need_laplacian);
  ~Operators();
  Operators(const Operators &) = delete;
  Operators &operator=(const Operators &) = delete;

  // grad: n*dim, point-major. Requires need_gradient or a first-order Laplacian.
  void gradient(const double *u, double *grad, OperatorCounts &counts);
  // lap: n (0 at fixed particles under a pair-form Laplacian). Requires need_laplacian.
  void laplacian(const double *u, double *lap, OperatorCounts &counts);
  // Whether the Laplacian has the pair form (positive, brookshaw); then over the particles that
  // evolve: max_i sum_j w_ij (explicit Euler keeps the maximum principle for D dt <= 1 / this),
  // and the rows without a stencil exact for quadratics (IFPM_FLAG_LAPLACIAN_INCONSISTENT).
  bool pair_laplacian() const { return pair_laplacian_; }
  double largest_laplacian_diagonal() const { return largest_diagonal_; }
  std::size_t laplacian_inconsistent() const { return inconsistent_; }
  // What the constructor built: gradient approximators and pair-form Laplacians (0 or 1 each).
  std::size_t approximator_builds() const { return approximator_builds_; }
  std::size_t stencil_builds() const { return stencil_builds_; }

 private:
  void apply(const double *f, double *grad);

  std::size_t n_, dim_;
  bool div_grad_ = false, pair_laplacian_ = false;
  ApproxHandle gradient_approx_;
  // The pair-form Laplacian's approximator (gradient_approx_ itself when no particle is fixed),
  // planned on the particles in laplacian_order_ (free first), its rows the first `free_` of them.
  ApproxHandle own_laplacian_approx_;
  const ifpm_approx *laplacian_approx_ = nullptr;
  std::vector<std::size_t> laplacian_order_;  // empty: the layout's own order
  std::size_t free_ = 0;
  double largest_diagonal_ = 0;
  std::size_t inconsistent_ = 0;
  std::size_t approximator_builds_ = 0, stencil_builds_ = 0;
  // free-first copies of u and of the Laplacian's rows; div(grad u) scratch
  std::vector<double> ordered_u_, ordered_lap_;
  std::vector<double> first_gradient_, second_gradient_;
};

}  // namespace ifpm::scene

#endif
