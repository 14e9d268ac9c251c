#include "flow_operators.hpp"

#include <ifpm/ifpm_errno.h>

#include "scene_error.hpp"

namespace ifpm::scene {

FlowOperators::FlowOperators(const Config &config, const ParticleLayout &layout, bool need_laplacian)
    : where_(config.where("scene.method") + " = " + config.method_name), n_(layout.n), dim_(layout.dim) {
  particles_.reset(ifpm_particles_alloc(dim_, n_));
  check(particles_ ? IFPM_SUCCESS : IFPM_ENOMEM, "the particle set");
  if (config.periodic_axes)
    check(ifpm_particles_set_periodic(particles_.get(), config.periodic_axes, config.lo.data(), config.hi.data()),
          "the periodic box");
  kernel_.reset(ifpm_kernel_alloc(config.kernel, dim_, config.h_factor * layout.mean_spacing));
  check(kernel_ ? IFPM_SUCCESS : IFPM_ENOMEM, "the kernel");
  approx_.reset(ifpm_approx_alloc(config.method, dim_, kernel_.get()));
  check(approx_ ? IFPM_SUCCESS : IFPM_ENOMEM, "the approximator");
  if (need_laplacian) {
    ifpm_laplacian kind = IFPM_LAPLACIAN_HESSIAN_TRACE;
    if (config.laplacian == LaplacianKind::positive) kind = IFPM_LAPLACIAN_POSITIVE;
    if (config.laplacian == LaplacianKind::brookshaw) kind = IFPM_LAPLACIAN_BROOKSHAW;  // else order 2's trace
    pair_laplacian_ = kind != IFPM_LAPLACIAN_HESSIAN_TRACE;
    if (!pair_laplacian_) check(ifpm_approx_set_param(approx_.get(), IFPM_PARAM_ORDER, 2), "order 2");
    check(ifpm_approx_set_param(approx_.get(), IFPM_PARAM_LAPLACIAN, kind), "the Laplacian");
  }
}

void FlowOperators::check(int status, const char *what) const {
  if (status != IFPM_SUCCESS) throw SceneError(where_ + ": " + what + ": " + ifpm_last_error(), status);
}

void FlowOperators::rebuild(const double *x, const double *volumes) {
  check(ifpm_particles_set_positions(particles_.get(), x), "the moved positions");
  check(ifpm_particles_set_volumes(particles_.get(), volumes), "the volumes m / rho");
  check(ifpm_approx_init(approx_.get(), particles_.get()), "the stage's approximator");
}

void FlowOperators::concentration_gradient(double spacing, double *grad) const {
  const int status = ifpm_particles_concentration_gradient(particles_.get(), kernel_.get(), spacing, grad);
  if (status == IFPM_EDOM) throw FieldDiverged(ifpm_last_error());
  check(status, "the shifting's concentration gradient");
}

void FlowOperators::gradients(std::size_t k, const double *f, double *grad) const {
  const int status = ifpm_approx_apply_many(approx_.get(), k, f, nullptr, grad);
  if (status == IFPM_EDOM) throw FieldDiverged(ifpm_last_error());
  check(status, "the gradients");
}

void FlowOperators::laplacian(const double *f, double *lap) const {
  const int status = ifpm_approx_apply_laplacian(approx_.get(), f, lap);
  if (status == IFPM_EDOM) throw FieldDiverged(ifpm_last_error());
  check(status, "the Laplacian");
}

}  // namespace ifpm::scene
