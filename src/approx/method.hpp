// What every method file provides, and the approximator handle the C API hands out.
#ifndef IFPM_APPROX_METHOD_HPP
#define IFPM_APPROX_METHOD_HPP

#include <cmath>
#include <cstddef>
#include <optional>

#include <ifpm/ifpm_approx.h>

#include "approx/plan.hpp"
#include "core/particles.hpp"
#include "kernels/kernel.hpp"
#include "neighbours/search.hpp"

namespace ifpm {

struct Settings {
  double cond_max = 1e8;
  // Fallback solves keep singular values above s_max / sqrt(cond_max): a system already known
  // to be ill-conditioned gets an answer that amplifies rounding by at most sqrt(COND_MAX).
  double fallback_cond() const { return std::sqrt(cond_max); }
  double stencil_cond = 100;  // IFPM repairs stencils above min(stencil_cond, cond_max)
  int threads = 0;
  bool strict = false;
};

// Everything a method needs to build the stencils of a block of particles. The front end has
// checked it all: dims agree, positions are finite, the kernel is present when required.
struct BuildInput {
  const ifpm_particles &particles;
  const ifpm_kernel *kernel;  // null for ifpm without a kernel
  const Settings &settings;
  const RadiusSearch *radius_search;     // kernel methods: everything within the support
  const NeighbourSearch *nearest_search;  // IFPM: the nearest particles
};

}  // namespace ifpm

struct ifpm_approx_type {
  const char *name;
  bool needs_kernel;
  // Weights reproduce constants (value weights sum to 1, gradient weights to 0): the plan
  // then stores them relative to f_i and apply computes f_i + sum_j w_j (f_j - f_i), which
  // keeps constants exact and makes rounding scale with the field's variation, not its size.
  bool differenced;
  // Fills block (whose slots are set) with the stencils, weights, cond and flags of its
  // particles. May throw std::bad_alloc; the front end catches it.
  void (*build_block)(const ifpm::BuildInput &input, ifpm::StencilBlock &block);
};

struct ifpm_approx {
  const ifpm_approx_type *type;
  std::size_t dim;
  std::optional<ifpm_kernel> kernel;
  ifpm::Settings settings;
  ifpm::Plan plan;
  bool initialised = false;
};

namespace ifpm {

// Builds the plan of method `a` for particles p (front end: search, blocks, threads). Returns a
// status; on failure the approximator's previous plan is left as it was.
int build_plan(ifpm_approx &a, const ifpm_particles &p);

// Applies a's plan to k fields stored particle-major (f[i*k + c]): value (n*k) and grad
// (n*k*dim) may be null. f is checked by the caller.
void apply_plan(const ifpm_approx &a, std::size_t k, const double *f, double *value, double *grad);

// Threads to use for a parallel region over `blocks` blocks under these settings.
int thread_count(const Settings &settings, std::size_t blocks);

}  // namespace ifpm

#endif
