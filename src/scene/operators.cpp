#include "scene/operators.hpp"

#include <algorithm>
#include <memory>

#include <ifpm/ifpm_errno.h>
#include <ifpm/ifpm_kernel.h>
#include <ifpm/ifpm_particles.h>

#include "scene/scene_error.hpp"

namespace ifpm::scene {
namespace {

void check(int status, const std::string &what) {
  if (status != IFPM_SUCCESS) throw SceneError(what + ": " + ifpm_last_error(), status);
}

template <class T>
T *check_alloc(T *handle, const std::string &what) {
  if (!handle) throw SceneError(what + ": " + ifpm_last_error(), IFPM_EINVAL);
  return handle;
}

struct KernelFree {
  void operator()(ifpm_kernel *k) const { ifpm_kernel_free(k); }
};
struct ParticlesFree {
  void operator()(ifpm_particles *p) const { ifpm_particles_free(p); }
};

// An approximator of the scene's method (kernel may be null for IFPM) planned on the
// positions and volumes given (n of them) at the first `rows`, with the Laplacian `laplacian`.
ApproxHandle make_approximator(const Config &config, const ifpm_kernel *kernel, std::size_t dim,
                               const std::vector<double> &positions, const std::vector<double> &volumes,
                               std::size_t rows, ifpm_laplacian laplacian, const std::string &where) {
  const std::size_t n = volumes.size();
  std::unique_ptr<ifpm_particles, ParticlesFree> particles(check_alloc(ifpm_particles_alloc(dim, n), where));
  check(ifpm_particles_set_positions(particles.get(), positions.data()), where);
  check(ifpm_particles_set_volumes(particles.get(), volumes.data()), where);
  ApproxHandle approx(check_alloc(ifpm_approx_alloc(config.method, dim, kernel), where));
  check(ifpm_approx_set_param(approx.get(), IFPM_PARAM_LAPLACIAN, laplacian), where);
  // Supports from the k-th neighbour (k = 0: the kernel's h); IFPM ignores them.
  check(ifpm_approx_set_param(approx.get(), IFPM_PARAM_SUPPORT_NEIGHBOURS,
                              static_cast<double>(config.support_neighbours)),
        where);
  check(ifpm_approx_set_param(approx.get(), IFPM_PARAM_SUPPORT_FACTOR, config.support_factor), where);
  check(rows == n ? ifpm_approx_init(approx.get(), particles.get())
                  : ifpm_approx_init_targets(approx.get(), particles.get(), nullptr, rows),
        where);
  return approx;
}

}  // namespace

Operators::Operators(const Config &config, const ParticleLayout &layout, const std::vector<bool> &fixed,
                     bool need_gradient, bool need_laplacian)
    : n_(layout.n), dim_(layout.dim) {
  const LaplacianKind kind = config.laplacian;
  div_grad_ = need_laplacian && kind == LaplacianKind::div_grad;
  pair_laplacian_ = need_laplacian && !div_grad_;
  const bool pairs_need_kernel =
      pair_laplacian_ && (kind == LaplacianKind::brookshaw || config.method != ifpm_approx_ifpm);
  const bool need_approximator = need_gradient || div_grad_;
  const bool need_kernel = pairs_need_kernel || (need_approximator && config.method != ifpm_approx_ifpm);
  if (!need_approximator && !pair_laplacian_) return;

  const std::string where = config.where("scene.method") + " = " + config.method_name;
  std::unique_ptr<ifpm_kernel, KernelFree> kernel;
  if (need_kernel)
    kernel.reset(
        check_alloc(ifpm_kernel_alloc(config.kernel, dim_, config.h_factor * layout.mean_spacing), where));
  // Set on the gradient's approximator too (it may serve the Laplacian), unless it is not wanted:
  // an IFPM approximator without a kernel refuses BROOKSHAW.
  const ifpm_laplacian laplacian = !pair_laplacian_                   ? IFPM_LAPLACIAN_AUTO
                                   : kind == LaplacianKind::brookshaw ? IFPM_LAPLACIAN_BROOKSHAW
                                                                      : IFPM_LAPLACIAN_POSITIVE;
  if (div_grad_) {
    first_gradient_.assign(n_ * dim_, 0.0);
    second_gradient_.assign(n_ * dim_ * dim_, 0.0);  // the gradient tensor of the gradient
  }

  free_ = static_cast<std::size_t>(std::count(fixed.begin(), fixed.end(), false));
  if (need_approximator) {
    gradient_approx_ =
        make_approximator(config, kernel.get(), dim_, layout.positions, layout.volumes, n_, laplacian, where);
    ++approximator_builds_;
  }
  if (!pair_laplacian_) return;
  if (free_ == n_ && gradient_approx_) {
    laplacian_approx_ = gradient_approx_.get();
  } else if (free_ == n_) {
    own_laplacian_approx_ =
        make_approximator(config, kernel.get(), dim_, layout.positions, layout.volumes, n_, laplacian, where);
  } else if (free_ > 0) {
    for (bool want_fixed : {false, true})
      for (std::size_t i = 0; i < n_; ++i)
        if (fixed[i] == want_fixed) laplacian_order_.push_back(i);
    std::vector<double> positions(n_ * dim_), volumes(n_);
    for (std::size_t k = 0; k < n_; ++k) {
      const std::size_t i = laplacian_order_[k];
      std::copy_n(&layout.positions[i * dim_], dim_, &positions[k * dim_]);
      volumes[k] = layout.volumes[i];
    }
    ordered_u_.assign(n_, 0.0);
    ordered_lap_.assign(free_, 0.0);
    own_laplacian_approx_ =
        make_approximator(config, kernel.get(), dim_, positions, volumes, free_, laplacian, where);
  }
  if (own_laplacian_approx_) laplacian_approx_ = own_laplacian_approx_.get();
  if (laplacian_approx_) {
    // Builds the stencil now, at the start, where its cost is counted, not at the first step.
    std::vector<double> diagonal(free_);
    std::vector<unsigned> flags(free_);
    check(ifpm_approx_laplacian_diagnostics(laplacian_approx_, diagonal.data(), flags.data()), where);
    largest_diagonal_ = *std::max_element(diagonal.begin(), diagonal.end());
    inconsistent_ = static_cast<std::size_t>(std::count_if(
        flags.begin(), flags.end(), [](unsigned f) { return f & IFPM_FLAG_LAPLACIAN_INCONSISTENT; }));
  }
  ++stencil_builds_;
}

Operators::~Operators() = default;

void Operators::apply(const double *f, double *grad) {
  const int status = ifpm_approx_apply(gradient_approx_.get(), f, nullptr, grad);
  if (status == IFPM_EDOM) throw FieldDiverged(ifpm_last_error());
  check(status, "the scene's approximator");
}

void Operators::gradient(const double *u, double *grad, OperatorCounts &counts) {
  apply(u, grad);
  ++counts.gradient_applications;
}

void Operators::laplacian(const double *u, double *lap, OperatorCounts &counts) {
  ++counts.laplacian_applications;
  if (pair_laplacian_) {
    ++counts.stencil_applications;
    int status = IFPM_SUCCESS;
    if (!laplacian_approx_) {  // every particle is fixed
      std::fill(lap, lap + n_, 0.0);
    } else if (laplacian_order_.empty()) {
      status = ifpm_approx_apply_laplacian(laplacian_approx_, u, lap);
    } else {
      for (std::size_t k = 0; k < n_; ++k) ordered_u_[k] = u[laplacian_order_[k]];
      status = ifpm_approx_apply_laplacian(laplacian_approx_, ordered_u_.data(), ordered_lap_.data());
      if (status == IFPM_SUCCESS) {
        for (std::size_t k = 0; k < free_; ++k) lap[laplacian_order_[k]] = ordered_lap_[k];
        for (std::size_t k = free_; k < n_; ++k) lap[laplacian_order_[k]] = 0.0;
      }
    }
    if (status == IFPM_EDOM) throw FieldDiverged(ifpm_last_error());
    check(status, "the scene's Laplacian");
    return;
  }
  // The gradient, then the gradients of its dim components in one pass over the weights
  // (ifpm_approx_apply_many: the same bits as dim applies); lap = sum_d d(du/dx_d)/dx_d.
  apply(u, first_gradient_.data());
  const int status = ifpm_approx_apply_many(gradient_approx_.get(), dim_, first_gradient_.data(), nullptr,
                                            second_gradient_.data());
  if (status == IFPM_EDOM) throw FieldDiverged(ifpm_last_error());
  check(status, "the scene's approximator");
  std::fill(lap, lap + n_, 0.0);
  for (std::size_t d = 0; d < dim_; ++d)
    for (std::size_t i = 0; i < n_; ++i) lap[i] += second_gradient_[(i * dim_ + d) * dim_ + d];
  counts.gradient_applications += 1 + dim_;  // gradients of a field, dim of them in one pass
}

}  // namespace ifpm::scene
