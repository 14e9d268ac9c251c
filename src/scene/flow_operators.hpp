// The spatial operators of one stage of a flow, rebuilt on the particles where the stage finds
// them: one approximator of the scene's method (order 2 when the Laplacian is the Hessian's
// trace) on the moved positions and the volumes m_i / rho_i, in the periodic box; gradients of
// several fields in one pass (ifpm_approx_apply_many) and the Laplacian of one field. Shifting
// also wants the particles' concentration gradient (ifpm_particles_concentration_gradient).
// Public API only: the particle set, kernel and approximator are allocated once and reused.
#ifndef IFPM_SCENE_FLOW_OPERATORS_HPP
#define IFPM_SCENE_FLOW_OPERATORS_HPP

#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include <ifpm/ifpm_approx.h>
#include <ifpm/ifpm_kernel.h>
#include <ifpm/ifpm_particles.h>

#include "config.hpp"
#include "layout.hpp"

namespace ifpm::scene {

class FlowOperators {
 public:
  // Throws SceneError naming the scene's keys when the library refuses the settings.
  FlowOperators(const Config &config, const ParticleLayout &layout, bool need_laplacian);
  FlowOperators(const FlowOperators &) = delete;
  FlowOperators &operator=(const FlowOperators &) = delete;

  // The stage's approximator on positions x (n*dim) with volumes (n). Throws SceneError (the
  // library's message, naming the particle) when the approximator cannot be built.
  void rebuild(const double *x, const double *volumes);
  // The concentration gradient of the particles of the last rebuild (n*dim values).
  void concentration_gradient(double spacing, double *grad) const;
  // The gradients of k fields (f particle-major: f[i*k + c]) into grad[(i*k + c)*dim + d].
  void gradients(std::size_t k, const double *f, double *grad) const;
  // The Laplacian of one field (n values).
  void laplacian(const double *f, double *lap) const;
  // Pair-form Laplacians (positive, brookshaw) build a stencil on their first use in a stage.
  bool pair_laplacian() const { return pair_laplacian_; }

 private:
  struct ParticlesFree {
    void operator()(ifpm_particles *p) const { ifpm_particles_free(p); }
  };
  struct KernelFree {
    void operator()(ifpm_kernel *k) const { ifpm_kernel_free(k); }
  };
  struct ApproxFree {
    void operator()(ifpm_approx *a) const { ifpm_approx_free(a); }
  };
  void check(int status, const char *what) const;

  std::string where_;  // "taylor_green.ini: [scene] method = fpm", for messages
  std::size_t n_, dim_;
  bool pair_laplacian_ = false;
  std::unique_ptr<ifpm_particles, ParticlesFree> particles_;
  std::unique_ptr<ifpm_kernel, KernelFree> kernel_;
  std::unique_ptr<ifpm_approx, ApproxFree> approx_;
};

}  // namespace ifpm::scene

#endif
