#include "operators.hpp"

#include <algorithm>
#include <memory>
#include <new>
#include <numeric>

#include <ifpm/ifpm_errno.h>
#include <ifpm/ifpm_kernel.h>
#include <ifpm/ifpm_particles.h>

#include "scene_error.hpp"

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

void Operators::plan(RowBlock &block, const Config &config, const ifpm_kernel *kernel,
                     const ParticleLayout &layout, const std::vector<std::size_t> &serial_order,
                     std::size_t serial_rows, ifpm_laplacian laplacian, const std::string &where) {
  const auto [first, last] = distribution_.block(serial_rows, distribution_.rank());
  block.first = first, block.last = last, block.serial_rows = serial_rows;
  if (config.method == ifpm_approx_ifpm) {
    block.set = serial_order;
    block.rows = last, block.skip = first;
  } else {
    block.set.assign(serial_order.begin() + first, serial_order.begin() + last);
    block.set.insert(block.set.end(), serial_order.begin(), serial_order.begin() + first);
    block.set.insert(block.set.end(), serial_order.begin() + last, serial_order.end());
    block.rows = last - first, block.skip = 0;
  }
  block.in_layout_order = true;
  for (std::size_t k = 0; k < n_; ++k) block.in_layout_order = block.in_layout_order && block.set[k] == k;
  if (first == last) return;  // more processes than rows: nothing here
  if (block.in_layout_order) {  // one process: the layout is the set, no copy
    block.approx =
        make_approximator(config, kernel, dim_, layout.positions, layout.volumes, block.rows, laplacian, where);
    return;
  }
  std::vector<double> positions(n_ * dim_), volumes(n_);
  for (std::size_t k = 0; k < n_; ++k) {
    const std::size_t i = block.set[k];
    std::copy_n(&layout.positions[i * dim_], dim_, &positions[k * dim_]);
    volumes[k] = layout.volumes[i];
  }
  block.approx = make_approximator(config, kernel, dim_, positions, volumes, block.rows, laplacian, where);
}

Operators::Operators(const Config &config, const ParticleLayout &layout, const std::vector<bool> &fixed,
                     bool need_gradient, bool need_laplacian, const Distribution &distribution)
    : distribution_(distribution), n_(layout.n), dim_(layout.dim) {
  const LaplacianKind kind = config.laplacian;
  div_grad_ = need_laplacian && kind == LaplacianKind::div_grad;
  pair_laplacian_ = need_laplacian && !div_grad_;
  const bool pairs_need_kernel =
      pair_laplacian_ && (kind == LaplacianKind::brookshaw || config.method != ifpm_approx_ifpm);
  const bool need_approximator = need_gradient || div_grad_;
  const bool need_kernel = pairs_need_kernel || (need_approximator && config.method != ifpm_approx_ifpm);
  if (!need_approximator && !pair_laplacian_) return;

  const std::string where = config.where("scene.method") + " = " + config.method_name;
  // Set on the gradient's approximator too (it may serve the Laplacian), unless it is not wanted:
  // an IFPM approximator without a kernel refuses BROOKSHAW.
  const ifpm_laplacian laplacian = !pair_laplacian_                   ? IFPM_LAPLACIAN_AUTO
                                   : kind == LaplacianKind::brookshaw ? IFPM_LAPLACIAN_BROOKSHAW
                                                                      : IFPM_LAPLACIAN_POSITIVE;
  if (div_grad_) first_gradient_.assign(n_ * dim_, 0.0);
  free_ = static_cast<std::size_t>(std::count(fixed.begin(), fixed.end(), false));
  std::vector<double> diagonal;
  std::vector<unsigned> flags;
  // Each process plans its own rows, which may fail on one alone: the failure is agreed on below.
  int status = IFPM_SUCCESS;
  std::string message;
  try {
    std::unique_ptr<ifpm_kernel, KernelFree> kernel;
    if (need_kernel)
      kernel.reset(
          check_alloc(ifpm_kernel_alloc(config.kernel, dim_, config.h_factor * layout.mean_spacing), where));
    std::vector<std::size_t> layout_order(n_);
    std::iota(layout_order.begin(), layout_order.end(), std::size_t{0});
    if (need_approximator) {
      plan(gradient_, config, kernel.get(), layout, layout_order, n_, laplacian, where);
      ++approximator_builds_;
    }
    if (pair_laplacian_) {
      if (free_ == n_ && need_approximator) {
        laplacian_ = &gradient_;
      } else if (free_ > 0) {
        if (free_ < n_)
          for (bool want_fixed : {false, true})
            for (std::size_t i = 0; i < n_; ++i)
              if (fixed[i] == want_fixed) laplacian_order_.push_back(i);
        plan(own_laplacian_, config, kernel.get(), layout, free_ < n_ ? laplacian_order_ : layout_order,
             free_, laplacian, where);
        laplacian_ = &own_laplacian_;
      }
      ++stencil_builds_;
    }
    if (laplacian_) {
      ordered_lap_.assign(free_, 0.0);
      block_lap_.assign(laplacian_->last - laplacian_->first, 0.0);
      diagonal.assign(laplacian_->rows, 0.0);
      flags.assign(laplacian_->rows, 0);
      // Builds the stencil now, at the start, where its cost is counted, not at the first step.
      if (laplacian_->approx)
        check(ifpm_approx_laplacian_diagnostics(laplacian_->approx.get(), diagonal.data(), flags.data()),
              where);
    }
  } catch (const SceneError &error) {
    status = error.code(), message = error.what();
  } catch (const std::bad_alloc &) {
    status = IFPM_ENOMEM, message = where + ": out of memory";
  }
  distribution_.agree(status, message);
  if (!laplacian_) return;
  // The block's diagonal and flags, gathered: every process takes the same dt = auto.
  const std::size_t skip = laplacian_->skip, rows = laplacian_->last - laplacian_->first;
  std::vector<double> mine(2 * rows), all(2 * free_);
  for (std::size_t k = 0; k < rows; ++k) {
    mine[2 * k] = diagonal[skip + k];
    mine[2 * k + 1] = (flags[skip + k] & IFPM_FLAG_LAPLACIAN_INCONSISTENT) ? 1.0 : 0.0;
  }
  distribution_.allgather(mine.data(), free_, 2, all.data(), setup_bytes_);
  for (std::size_t k = 0; k < free_; ++k) {
    largest_diagonal_ = std::max(largest_diagonal_, all[2 * k]);
    inconsistent_ += all[2 * k + 1] != 0.0 ? 1 : 0;
  }
}

Operators::~Operators() = default;

const double *Operators::block_gradient(const double *f, std::size_t k) {
  RowBlock &block = gradient_;
  if (!block.approx) return nullptr;
  const double *set_f = f;
  if (!block.in_layout_order) {
    block.set_values.resize(n_ * k);
    for (std::size_t slot = 0; slot < n_; ++slot)
      std::copy_n(&f[block.set[slot] * k], k, &block.set_values[slot * k]);
    set_f = block.set_values.data();
  }
  block.row_values.resize(block.rows * k * dim_);
  const int status =
      k == 1 ? ifpm_approx_apply(block.approx.get(), set_f, nullptr, block.row_values.data())
             : ifpm_approx_apply_many(block.approx.get(), k, set_f, nullptr, block.row_values.data());
  if (status == IFPM_EDOM) throw FieldDiverged(ifpm_last_error());
  check(status, "the scene's approximator");
  return block.row_values.data() + block.skip * k * dim_;
}

void Operators::gradient(const double *u, double *grad, OperatorCounts &counts) {
  distribution_.allgather(block_gradient(u, 1), n_, dim_, grad, counts.exchanged_bytes);
  ++counts.gradient_applications;
}

void Operators::laplacian(const double *u, double *lap, OperatorCounts &counts) {
  ++counts.laplacian_applications;
  if (pair_laplacian_) {
    ++counts.stencil_applications;
    if (!laplacian_) {  // every particle is fixed
      std::fill(lap, lap + n_, 0.0);
      return;
    }
    RowBlock &block = *laplacian_;
    if (block.approx) {
      const double *set_u = u;
      if (!block.in_layout_order) {
        block.set_values.resize(n_);
        for (std::size_t slot = 0; slot < n_; ++slot) block.set_values[slot] = u[block.set[slot]];
        set_u = block.set_values.data();
      }
      block.row_values.resize(block.rows);
      const int status = ifpm_approx_apply_laplacian(block.approx.get(), set_u, block.row_values.data());
      if (status == IFPM_EDOM) throw FieldDiverged(ifpm_last_error());
      check(status, "the scene's Laplacian");
      std::copy_n(block.row_values.data() + block.skip, block_lap_.size(), block_lap_.data());
    }
    if (laplacian_order_.empty()) {
      distribution_.allgather(block_lap_.data(), n_, 1, lap, counts.exchanged_bytes);
      return;
    }
    distribution_.allgather(block_lap_.data(), free_, 1, ordered_lap_.data(), counts.exchanged_bytes);
    for (std::size_t k = 0; k < free_; ++k) lap[laplacian_order_[k]] = ordered_lap_[k];
    for (std::size_t k = free_; k < n_; ++k) lap[laplacian_order_[k]] = 0.0;
    return;
  }
  // The gradient, then the gradients of its dim components in one pass over the weights
  // (ifpm_approx_apply_many: the same bits as dim applies); lap = sum_d d(du/dx_d)/dx_d.
  // Over several processes the first gradient is gathered whole, the block's trace then.
  distribution_.allgather(block_gradient(u, 1), n_, dim_, first_gradient_.data(), counts.exchanged_bytes);
  const double *second = block_gradient(first_gradient_.data(), dim_);
  const std::size_t rows = gradient_.last - gradient_.first;
  block_lap_.assign(rows, 0.0);
  for (std::size_t d = 0; d < dim_; ++d)
    for (std::size_t i = 0; i < rows; ++i) block_lap_[i] += second[(i * dim_ + d) * dim_ + d];
  distribution_.allgather(block_lap_.data(), n_, 1, lap, counts.exchanged_bytes);
  counts.gradient_applications += 1 + dim_;  // gradients of a field, dim of them in one pass
}

}  // namespace ifpm::scene
