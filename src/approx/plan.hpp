// The plan an approximator builds at init: for every particle a stencil of neighbour indices
// with (dim+1) weights each, so that value_i = sum_j w_ij f_j and grad_i,d = sum_j g_ijd f_j.
// Particles are grouped in blocks of consecutive indices; each block is built independently
// (in parallel) and kept as built, so init never copies or merges the weights.
#ifndef IFPM_APPROX_PLAN_HPP
#define IFPM_APPROX_PLAN_HPP

#include <cstddef>
#include <vector>

#include "neighbours/search.hpp"

namespace ifpm {

struct StencilBlock {
  std::size_t begin = 0, end = 0;      // particles [begin, end)
  std::vector<std::size_t> offsets;    // end-begin+1; stencil of particle begin+k is [offsets[k], offsets[k+1])
  std::vector<index_t> neighbours;     // stencil entries
  std::vector<double> weights;         // (dim+1) per entry: value weight, then dim gradient weights
  std::vector<double> cond;            // per particle
  std::vector<unsigned> flags;         // per particle, IFPM_FLAG_* bits

  // Called once before the first particle of the block.
  void start(std::size_t dim) {
    stride = dim + 1;
    const std::size_t count = end - begin;
    offsets.assign(1, 0);
    offsets.reserve(count + 1);
    cond.reserve(count);
    flags.reserve(count);
  }
  // Appends neighbour j to the current particle's stencil; returns its stride weight slots,
  // zeroed.
  double *append(index_t j) {
    neighbours.push_back(j);
    weights.resize(weights.size() + stride, 0.0);
    return &weights[weights.size() - stride];
  }
  // Closes the current particle's stencil.
  void finish_particle(double particle_cond, unsigned particle_flags) {
    offsets.push_back(neighbours.size());
    cond.push_back(particle_cond);
    flags.push_back(particle_flags);
  }
  std::size_t stride = 0;
};

struct Plan {
  std::size_t n = 0, dim = 0;
  std::vector<StencilBlock> blocks;
  std::size_t flagged = 0;  // particles with any flag set
  // Largest sum of |weights| of one particle and component: apply's outputs are bounded by
  // max|f| (1 + 2 weight_bound), which is how apply refuses fields that would overflow.
  double weight_bound = 0;
  std::size_t entries = 0;  // total stencil entries
};

}  // namespace ifpm

#endif
