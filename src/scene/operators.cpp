#include "scene/operators.hpp"

#include <algorithm>

#include <ifpm/ifpm_errno.h>
#include <ifpm/ifpm_kernel.h>
#include <ifpm/ifpm_particles.h>

#include "kernels/kernel.hpp"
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

Operators::Operators(const Config &config, const ParticleLayout &layout, bool need_gradient, bool need_laplacian)
    : n_(layout.n), dim_(layout.dim) {
  const bool is_sph = config.method == ifpm_approx_sph;
  brookshaw_ = need_laplacian && is_sph;
  const bool need_approximator = need_gradient || (need_laplacian && !is_sph);
  const bool need_kernel = brookshaw_ || (need_approximator && config.method != ifpm_approx_ifpm);
  if (!need_approximator && !brookshaw_) return;

  const std::string where = config.where("scene.method") + " = " + config.method_name;
  BuildHandles handles;
  if (need_kernel)
    handles.kernel = check_alloc(ifpm_kernel_alloc(config.kernel, dim_, config.h_factor * layout.mean_spacing), where);
  if (brookshaw_) build_brookshaw(layout, handles.kernel);
  if (!need_approximator) return;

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
  if (need_laplacian && !is_sph) {
    first_gradient_.assign(n_ * dim_, 0.0);
    component_.assign(n_, 0.0);
    second_gradient_.assign(n_ * dim_, 0.0);
  }
}

Operators::~Operators() { ifpm_approx_free(approx_); }

void Operators::build_brookshaw(const ParticleLayout &layout, const ifpm_kernel *kernel) {
  const auto search = make_neighbour_search(layout.positions.data(), n_, dim_);
  std::vector<index_t> neighbours;
  pair_offsets_.assign(1, 0);
  for (std::size_t i = 0; i < n_; ++i) {
    const double *xi = &layout.positions[i * dim_];
    search->within(xi, kernel->support, neighbours);
    for (index_t j : neighbours) {
      if (j == i) continue;
      double r[3], grad[3], r2 = 0, r_dot_grad = 0;
      for (std::size_t d = 0; d < dim_; ++d) {
        r[d] = xi[d] - layout.positions[j * dim_ + d];
        r2 += r[d] * r[d];
      }
      if (!(r2 > 0)) continue;  // a coincident particle carries no difference
      kernel->eval(r, grad);
      for (std::size_t d = 0; d < dim_; ++d) r_dot_grad += r[d] * grad[d];
      pair_neighbours_.push_back(j);
      pair_weights_.push_back(2.0 * layout.volumes[j] * r_dot_grad / r2);
    }
    pair_offsets_.push_back(pair_neighbours_.size());
  }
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
  if (brookshaw_) {
    for (std::size_t i = 0; i < n_; ++i) {
      double sum = 0;
      for (std::size_t e = pair_offsets_[i]; e < pair_offsets_[i + 1]; ++e)
        sum += pair_weights_[e] * (u[i] - u[pair_neighbours_[e]]);
      lap[i] = sum;
    }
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
