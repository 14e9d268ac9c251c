#include "scene/operators.hpp"

#include <algorithm>
#include <memory>

#include <ifpm/ifpm_errno.h>
#include <ifpm/ifpm_kernel.h>
#include <ifpm/ifpm_particles.h>

#include "scene/scene_error.hpp"

namespace ifpm::scene {
namespace {

// IFPM's positive-stencil Laplacian looks for its weights among this many nearest particles
// per dimension (1D, 2D, 3D): enough to surround a particle of a disordered set (measured in
// doc/scenes.md), few enough to stay local like IFPM's gradient. Particles without a
// consistent stencil widen from this count, whatever the method.
constexpr std::size_t laplacian_candidates[] = {6, 30, 60};

void check(int status, const std::string &what) {
  if (status != IFPM_SUCCESS) throw SceneError(what + ": " + ifpm_last_error(), status);
}

template <class T>
T *check_alloc(T *handle, const std::string &what) {
  if (!handle) throw SceneError(what + ": " + ifpm_last_error(), IFPM_EINVAL);
  return handle;
}

// The handles the constructor uses and frees, whatever happens.
struct BuildHandles {
  ifpm_particles *particles = nullptr;
  ifpm_kernel *kernel = nullptr;
  ~BuildHandles() {
    ifpm_kernel_free(kernel);
    ifpm_particles_free(particles);
  }
};

}  // namespace

Operators::Operators(const Config &config, const ParticleLayout &layout, const std::vector<bool> &fixed,
                     bool need_gradient, bool need_laplacian)
    : n_(layout.n), dim_(layout.dim) {
  const LaplacianKind kind = config.laplacian;
  div_grad_ = need_laplacian && kind == LaplacianKind::div_grad;
  const bool need_pairs = need_laplacian && !div_grad_;
  const bool pairs_need_kernel =
      need_pairs && (kind == LaplacianKind::brookshaw || config.method != ifpm_approx_ifpm);
  const bool need_approximator = need_gradient || div_grad_;
  const bool need_kernel = pairs_need_kernel || (need_approximator && config.method != ifpm_approx_ifpm);
  if (!need_approximator && !need_pairs) return;

  const std::string where = config.where("scene.method") + " = " + config.method_name;
  BuildHandles handles;
  if (need_kernel)
    handles.kernel =
        check_alloc(ifpm_kernel_alloc(config.kernel, dim_, config.h_factor * layout.mean_spacing), where);
  if (need_pairs) {
    pairs_ = std::make_unique<PairLaplacian>();
    if (kind == LaplacianKind::brookshaw)
      *pairs_ = brookshaw_laplacian(layout, handles.kernel);
    else if (config.method == ifpm_approx_ifpm) {
      const auto search = make_neighbour_search(layout.positions.data(), n_, dim_);
      *pairs_ =
          positive_laplacian(layout, nearest_candidates(layout, *search, laplacian_candidates[dim_ - 1]),
                             fixed, laplacian_candidates[dim_ - 1], search.get());
    } else
      *pairs_ = positive_laplacian(layout, brookshaw_laplacian(layout, handles.kernel), fixed,
                                   laplacian_candidates[dim_ - 1]);
    ++stencil_builds_;
  }
  if (!need_approximator) return;
  if (div_grad_) {  // before the approximator: nothing may throw once approx_ is owned
    first_gradient_.assign(n_ * dim_, 0.0);
    component_.assign(n_, 0.0);
    second_gradient_.assign(n_ * dim_, 0.0);
  }

  handles.particles = check_alloc(ifpm_particles_alloc(dim_, n_), where);
  check(ifpm_particles_set_positions(handles.particles, layout.positions.data()), where);
  check(ifpm_particles_set_volumes(handles.particles, layout.volumes.data()), where);
  approx_ = check_alloc(ifpm_approx_alloc(config.method, dim_, handles.kernel), where);
  const int status = ifpm_approx_init(approx_, handles.particles);
  if (status != IFPM_SUCCESS) {
    const std::string reason = ifpm_last_error();
    ifpm_approx_free(approx_);
    approx_ = nullptr;
    throw SceneError(where + ": " + reason, status);
  }
  ++approximator_builds_;
}

Operators::~Operators() {
  ifpm_approx_free(approx_);
}

void Operators::apply(const double *f, double *grad) {
  const int status = ifpm_approx_apply(approx_, f, nullptr, grad);
  if (status == IFPM_EDOM) throw FieldDiverged(ifpm_last_error());
  check(status, "the scene's approximator");
}

void Operators::gradient(const double *u, double *grad, OperatorCounts &counts) {
  apply(u, grad);
  ++counts.gradient_applications;
}

void Operators::laplacian(const double *u, double *lap, OperatorCounts &counts) {
  ++counts.laplacian_applications;
  if (pairs_) {
    pairs_->apply(u, lap);
    ++counts.stencil_applications;
    return;
  }
  apply(u, first_gradient_.data());
  std::fill(lap, lap + n_, 0.0);
  for (std::size_t d = 0; d < dim_; ++d) {
    for (std::size_t i = 0; i < n_; ++i) component_[i] = first_gradient_[i * dim_ + d];
    apply(component_.data(), second_gradient_.data());
    for (std::size_t i = 0; i < n_; ++i) lap[i] += second_gradient_[i * dim_ + d];
  }
  counts.gradient_applications += 1 + dim_;
}

}  // namespace ifpm::scene
