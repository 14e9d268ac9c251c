// The Laplacian of an approximator (ifpm_approx_apply_laplacian()): which operator
// IFPM_PARAM_LAPLACIAN selects, what init keeps for it, and its stencil, built on first use.
//
// Built lazily, not at init: the positive stencil costs a small quadratic program per row, some
// 20 times a plan's init (doc/methods.md), and a user who only wants gradients must not pay it;
// a parameter asking for it at init would be one more thing to get wrong. Init keeps
// a copy of the sources (positions and volumes, n (dim+1) doubles); the first
// apply_laplacian() on the plan builds the stencil under a mutex while concurrent callers wait,
// and publishes it through an atomic pointer, after which every call only reads it. A failed
// build (out of memory) publishes nothing, so the next call tries again.
#ifndef IFPM_OPERATORS_LAPLACIAN_HPP
#define IFPM_OPERATORS_LAPLACIAN_HPP

#include <atomic>
#include <cstddef>
#include <memory>
#include <mutex>
#include <vector>

#include <ifpm/ifpm_approx.h>

#include "core/particles.hpp"
#include "operators/pair_laplacian.hpp"

namespace ifpm {

// What init keeps for the Laplacian: the sources in the caller's order and the plan's rows.
struct LaplacianSources {
  ParticleValues positions, volumes;  // on huge pages, as the particles' (core/particles.hpp)
  std::vector<double> row_h;  // each row's smoothing length (automatic or the particles'), or empty
  std::size_t n = 0, rows = 0, dim = 0;
  bool at_particles = true;            // false: the plan's targets are points that are no particles
  int kind = IFPM_LAPLACIAN_POSITIVE;  // the operator, resolved at init (set_param acts at init)
  // A periodic set (approx/periodic_images.hpp): the sources are its `originals` particles and
  // their images within `reach`, image_of[k] the particle source k copies; empty otherwise.
  std::vector<index_t> image_of, tie_rank;  // tie_rank: PeriodicImages::tie_rank
  std::size_t originals = 0;
  double reach = 0;
  PeriodicBox box;

  LaplacianPoints points() const {
    return {positions.data(), volumes.data(), n, rows, dim, row_h.empty() ? nullptr : row_h.data()};
  }
};

struct Approximator;  // approx/method.hpp
struct Plan;

// The copy init of a keeps: p's sources, and rows m at the first m of them (targets null) or
// at target points, with room for the rows' smoothing lengths when a's plan gives them their
// own. May throw std::bad_alloc.
LaplacianSources laplacian_sources(const Approximator &a, const ifpm_particles &p, const double *targets,
                                   std::size_t m);

// Fills the rows' smoothing lengths of `sources` from the plan just built (no allocation).
void set_row_lengths(LaplacianSources &sources, const Plan &plan);

// The pair-form stencil and the bound on its outputs, built once per plan.
struct LaplacianStencil {
  PairLaplacian pairs;
  // max_i 2 sum_j w_ij: |lap_i| <= weight_bound max|f| (+Inf if a weight overflowed).
  double weight_bound = 0;
};

class LaplacianCache {
 public:
  // After a successful init, when no other thread may use the approximator.
  void reset(LaplacianSources sources) {
    stencil_.reset();
    ready_.store(nullptr, std::memory_order_release);
    sources_ = std::move(sources);
  }
  const LaplacianSources &sources() const { return sources_; }

  // The stencil, built by build() on the first call (concurrent first callers wait for it).
  // build may throw; nothing is then kept.
  template <class Build>
  const LaplacianStencil &get(Build &&build) const {
    if (const LaplacianStencil *ready = ready_.load(std::memory_order_acquire)) return *ready;
    std::lock_guard<std::mutex> lock(mutex_);
    if (!stencil_) stencil_ = std::make_unique<LaplacianStencil>(build());
    ready_.store(stencil_.get(), std::memory_order_release);
    return *stencil_;
  }

 private:
  LaplacianSources sources_;
  mutable std::mutex mutex_;
  mutable std::atomic<const LaplacianStencil *> ready_{nullptr};
  mutable std::unique_ptr<LaplacianStencil> stencil_;
};

// The operator a's Laplacian applies: AUTO resolved for a's method and order. (Which settings
// are valid is the C API's to check: capi/approx.cpp.)
int laplacian_kind(const Approximator &a);

// The stencil of a's Laplacian from the sources `cache` kept at a's init (at particles), built
// on the first call and kept in cache. May throw std::bad_alloc.
const LaplacianStencil &laplacian_stencil(const Approximator &a, const LaplacianCache &cache);

}  // namespace ifpm

#endif
