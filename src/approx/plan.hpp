// The plan an approximator builds at init: for every particle a stencil of neighbour indices
// with (dim+1) weights each, so that value_i = sum_j w_ij f_j and grad_i,d = sum_j g_ijd f_j
// (1 + dim + dim(dim+1)/2 at order 2: the Hessian's upper triangle after the gradient).
// Particles are grouped in blocks of neighbouring particles (consecutive in a spatial order);
// each block is built independently (in parallel) and kept as built, so init never copies or
// merges the weights.
#ifndef IFPM_APPROX_PLAN_HPP
#define IFPM_APPROX_PLAN_HPP

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <memory>
#include <utility>
#include <vector>

#include "neighbours/search.hpp"

namespace ifpm {

// Entries of a Hessian's upper triangle, and weights per stencil entry of a plan of this order:
// value, dim gradient components, and at order 2 the Hessian.
constexpr std::size_t hessian_components(std::size_t dim) { return dim * (dim + 1) / 2; }
constexpr std::size_t plan_components(std::size_t dim, std::size_t order) {
  return 1 + dim + (order == 2 ? hessian_components(dim) : 0);
}

// An allocator whose value-less construct() leaves doubles uninitialised: growing the weights
// then costs no zero-fill pass over memory that is written right after.
template <class T>
struct uninitialised_allocator : std::allocator<T> {
  template <class U>
  struct rebind {
    using other = uninitialised_allocator<U>;
  };
  uninitialised_allocator() = default;
  template <class U>
  uninitialised_allocator(const uninitialised_allocator<U> &) noexcept {}
  template <class U>
  void construct(U *p) noexcept {
    ::new (static_cast<void *>(p)) U;
  }
  template <class U, class... Args>
  void construct(U *p, Args &&...args) {
    ::new (static_cast<void *>(p)) U(std::forward<Args>(args)...);
  }
};

struct StencilBlock {
  std::size_t first_slot = 0, count = 0;  // target slots [first_slot, first_slot + count)
  std::vector<std::size_t> offsets;    // stencil of target slot first_slot + k is [offsets[k], offsets[k+1])
  std::vector<index_t> neighbours;     // stencil entries, as source slots of the spatial order
  // Differenced plans at targets that are not sources: the source slot whose value the weights
  // are relative to (the nearest). Empty when every target is its own reference.
  std::vector<index_t> reference;
  std::vector<double, uninitialised_allocator<double>> weights;  // stride per entry: value, gradient, [Hessian]
  std::vector<double> cond;            // per particle
  std::vector<unsigned> flags;         // per particle, IFPM_FLAG_* bits
  // Largest sum of |weights| of one particle and component; +Inf if a weight overflowed, the
  // first such particle being slot first_slot + overflowed.
  double weight_bound = 0;
  std::size_t overflowed = 0;

  // Called once before the first particle of the block, with the weights per entry
  // (plan_components()) and the expected stencil size.
  void start(std::size_t components, std::size_t expected_stencil) {
    stride = components;
    offsets.assign(1, 0);
    offsets.reserve(count + 1);
    cond.reserve(count);
    flags.reserve(count);
    neighbours.reserve(count * expected_stencil);
    weights.reserve(count * expected_stencil * stride);
  }
  // Appends neighbour j to the current particle's stencil; returns its stride weight slots,
  // which the caller must all write.
  double *append(index_t j) { return append(&j, 1); }
  // Appends count neighbours at once; returns their count*stride weight slots, all to be written.
  double *append(const index_t *j, std::size_t count) {
    neighbours.insert(neighbours.end(), j, j + count);
    weights.resize(weights.size() + count * stride);
    return &weights[weights.size() - count * stride];
  }
  // Closes the current target's stencil, whose weights are relative to source slot `ref`.
  void finish_target(double particle_cond, unsigned particle_flags, index_t ref) {
    if (reference.empty()) reference.reserve(count);
    reference.push_back(ref);
    finish_particle(particle_cond, particle_flags);
  }
  // Closes the current particle's stencil.
  void finish_particle(double particle_cond, unsigned particle_flags) {
    offsets.push_back(neighbours.size());
    cond.push_back(particle_cond);
    flags.push_back(particle_flags);
  }
  // Called once after the last particle, while the weights are still in cache: their bound,
  // and back a reservation that proved too generous.
  void finish_block() {
    for (std::size_t k = 0; k < count; ++k)
      for (std::size_t c = 0; c < stride; ++c) {
        double sum = 0;
        for (std::size_t e = offsets[k]; e < offsets[k + 1]; ++e) sum += std::fabs(weights[e * stride + c]);
        if (!std::isfinite(sum)) {
          weight_bound = sum;
          overflowed = k;
          return;
        }
        weight_bound = std::max(weight_bound, sum);
      }
    if (weights.capacity() > weights.size() + weights.size() / 4) {
      weights.shrink_to_fit();
      neighbours.shrink_to_fit();
    }
  }
  std::size_t stride = 0;
};

struct Plan {
  std::size_t n = 0, dim = 0;  // n targets (the rows apply writes)
  std::size_t taylor_order = 1;  // 1, or 2: the weights carry the Hessian too
  std::size_t sources = 0;     // the values apply reads
  std::vector<index_t> order;  // source slot -> caller's index: apply gathers f in this order
  // target slot -> caller's target index; empty when the targets are the sources in `order`
  std::vector<index_t> target_order;
  const index_t *targets_order() const { return target_order.empty() ? order.data() : target_order.data(); }
  std::vector<StencilBlock> blocks;
  // Kernel methods with supports of their own: each target slot's smoothing length (before
  // any widening by FPM's repair); empty otherwise.
  std::vector<double> target_h;
  std::size_t flagged = 0;  // particles with any flag set
  // Largest sum of |weights| of one particle and component: apply's outputs are bounded by
  // max|f| (1 + 2 weight_bound), which is how apply refuses fields that would overflow.
  double weight_bound = 0;
  std::size_t entries = 0;  // total stencil entries
};

}  // namespace ifpm

#endif
