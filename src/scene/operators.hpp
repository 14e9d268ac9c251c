// The derivatives a scene takes, built from ONE approximator of the scene's method:
//   gradient   - the approximator's first-order operator (one ifpm_approx_apply);
//   Laplacian  - as config.laplacian says:
//                positive  - a positive, second-order stencil (positive_stencil.cpp) found
//                            among the kernel's neighbours (SPH, FPM) or the nearest particles
//                            (IFPM); the default for FPM and IFPM;
//                brookshaw - SPH's lap u_i = sum_j 2 V_j (u_i - u_j) (r_ij . grad W_ij) / |r_ij|^2,
//                            the default for SPH;
//                div_grad  - the first-order operator applied to u and then to each gradient
//                            component, summing the diagonal derivatives (1 + dim applications).
// Only what is asked for is built: no approximator without a gradient or div_grad, no pair
// list without a Laplacian.
#ifndef IFPM_SCENE_OPERATORS_HPP
#define IFPM_SCENE_OPERATORS_HPP

#include <cstddef>
#include <memory>
#include <vector>

#include <ifpm/ifpm_approx.h>

#include "neighbours/search.hpp"
#include "scene/config.hpp"
#include "scene/layout.hpp"
#include "scene/pair_laplacian.hpp"

namespace ifpm::scene {

struct OperatorCounts {
  std::size_t gradient_applications = 0;   // ifpm_approx_apply calls, one gradient of a field each
  std::size_t laplacian_applications = 0;  // of either form
  std::size_t stencil_applications = 0;    // of the pair-form Laplacian
};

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
  // lap: n. Requires need_laplacian.
  void laplacian(const double *u, double *lap, OperatorCounts &counts);
  // The pair-form Laplacian (positive, brookshaw), or null (div_grad, or no diffusion).
  const PairLaplacian *pair_laplacian() const { return pairs_.get(); }
  // What the constructor built: ifpm_approx_init calls and pair-form Laplacians (0 or 1 each).
  std::size_t approximator_builds() const { return approximator_builds_; }
  std::size_t stencil_builds() const { return stencil_builds_; }

 private:
  void apply(const double *f, double *grad);

  std::size_t n_, dim_;
  bool div_grad_ = false;
  ifpm_approx *approx_ = nullptr;
  std::unique_ptr<PairLaplacian> pairs_;
  std::size_t approximator_builds_ = 0, stencil_builds_ = 0;
  // div(grad u) scratch
  std::vector<double> first_gradient_, component_, second_gradient_;
};

}  // namespace ifpm::scene

#endif
