// The derivatives a scene takes, built from ONE approximator of the scene's method:
//   gradient   - the approximator's first-order operator (one ifpm_approx_apply);
//   Laplacian  - FPM, IFPM: div(grad u), the first-order operator applied to u and then to each
//                gradient component, summing the diagonal derivatives (1 + dim applications);
//                SPH: Brookshaw's lap u_i = sum_j 2 V_j (u_i - u_j) (r_ij . grad W_ij) / |r_ij|^2.
// Only what is asked for is built: no approximator without a derivative, no Brookshaw plan
// without a Laplacian.
#ifndef IFPM_SCENE_OPERATORS_HPP
#define IFPM_SCENE_OPERATORS_HPP

#include <cstddef>
#include <memory>
#include <vector>

#include <ifpm/ifpm_approx.h>

#include "neighbours/search.hpp"
#include "scene/config.hpp"
#include "scene/layout.hpp"

namespace ifpm::scene {

struct OperatorCounts {
  std::size_t gradient_applications = 0;
  std::size_t laplacian_applications = 0;
};

class Operators {
 public:
  Operators(const Config &config, const ParticleLayout &layout, bool need_gradient, bool need_laplacian);
  ~Operators();
  Operators(const Operators &) = delete;
  Operators &operator=(const Operators &) = delete;

  // grad: n*dim, point-major. Requires need_gradient or a first-order Laplacian.
  void gradient(const double *u, double *grad, OperatorCounts &counts);
  // lap: n. Requires need_laplacian.
  void laplacian(const double *u, double *lap, OperatorCounts &counts);

 private:
  void apply(const double *f, double *grad);
  void build_brookshaw(const ParticleLayout &layout, const ifpm_kernel *kernel);

  std::size_t n_, dim_;
  bool brookshaw_ = false;
  ifpm_approx *approx_ = nullptr;
  // Brookshaw's Laplacian: per particle i, pairs [offsets[i], offsets[i+1]) of (neighbour, weight).
  std::vector<std::size_t> pair_offsets_;
  std::vector<index_t> pair_neighbours_;
  std::vector<double> pair_weights_;
  // div(grad u) scratch
  std::vector<double> first_gradient_, component_, second_gradient_;
};

}  // namespace ifpm::scene

#endif
