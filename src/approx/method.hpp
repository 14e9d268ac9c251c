// What every method file provides, and the approximator's state the plan builder and apply
// read and write (Approximator). The C API's handle (capi/approx_handle.hpp) is an Approximator
// plus what the operators keep beside the plan, so that approx need not include operators.
#ifndef IFPM_APPROX_METHOD_HPP
#define IFPM_APPROX_METHOD_HPP

#include <cmath>
#include <cstddef>
#include <limits>
#include <memory>
#include <optional>

#include <ifpm/ifpm_approx.h>

#include "approx/plan.hpp"
#include "core/large_memory.hpp"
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
  int order = 1;              // Taylor order: 1 (value, gradient) or 2 (and the Hessian)
  int threads = 0;
  bool strict = false;
  int laplacian = IFPM_LAPLACIAN_AUTO;  // an ifpm_laplacian value, checked by set_param
  std::size_t support_neighbours = 0;   // k of automatic supports; 0: fixed smoothing lengths
  double support_factor = 1.5;
  bool support_repair = true;           // FPM widens a support that is too sparse
  bool stencil_search = true;           // IFPM looks past an extrapolating nearest set
  // FPM's support repair widens no support beyond this radius: on a periodic set, the reach of
  // the images the plan is built on (approx/periodic_images.hpp). Not a parameter.
  double widest_support = std::numeric_limits<double>::infinity();
};

// A target without a source of its own (a point that is not a particle).
constexpr index_t no_source = static_cast<index_t>(-1);

// Everything a method needs to build the stencils of a block of targets. The front end has
// checked it all: dims agree, positions are finite, the kernel is present when required.
// Sources are the particles, in the plan's spatial order (slots); targets are where the plan
// evaluates, in target slots. A target that is a source (a full init, or owned particles
// first) has that source as its `self`: it is then built exactly as in a full init.
struct BuildInput {
  const ifpm_particles &particles;  // the sources, in spatial order
  const ifpm_kernel *kernel;        // null for ifpm without a kernel
  const Settings &settings;
  const RadiusSearch *radius_search;      // kernel methods: everything within the support
  const NeighbourSearch *nearest_search;  // IFPM, and kernel methods at arbitrary targets
  const double *target_positions;         // m*dim, by target slot
  const index_t *target_self;             // source slot of each target slot; null: target t is slot t
  const double *target_h;                 // kernel methods: smoothing length by target slot; null: the kernel's

  // The kernel of target t: the approximator's, or its shape scaled to the target's own h.
  ifpm_kernel kernel_of(std::size_t t) const {
    return target_h ? make_kernel(kernel->type, particles.dim, target_h[t]) : *kernel;
  }

  const double *target(std::size_t t) const { return &target_positions[t * particles.dim]; }
  index_t self_of(std::size_t t) const { return target_self ? target_self[t] : static_cast<index_t>(t); }
};

// Closes target t's stencil in block: weights relative to source slot `ref` (differenced plans;
// the target's own slot in a full init, where it need not be stored).
[[gnu::always_inline]] inline void finish_target(const BuildInput &input, StencilBlock &block, double cond, unsigned flags,
                          index_t ref) {
  if (input.target_self)
    block.finish_target(cond, flags, ref);
  else
    block.finish_particle(cond, flags);
}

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

namespace ifpm {

// An approximator's method, settings and plan: what build_plan and apply_plan read and write.
// The handle ifpm_approx (capi/approx_handle.hpp) derives from it and adds the Laplacian's
// cache (operators/laplacian.hpp), which sits a layer above.
struct Approximator {
  const ifpm_approx_type *type;
  std::size_t dim;
  std::optional<ifpm_kernel> kernel;
  Settings settings;
  Plan plan;
  bool initialised = false;
  // The arena of the plan before the current one, kept for the next init to build in: a re-init
  // then touches no fresh memory for its plan (plan_memory.hpp). It holds no plan.
  std::unique_ptr<PlanArena> spare_arena;
  // The large temporaries the last init freed, for the next init to take (large_memory.hpp).
  LargeMemoryPool init_temporaries;
};

// Builds the plan of method `a` from the sources p (front end: search, blocks, threads) at m
// targets: the m*dim positions `targets`, or (targets null) the first m particles of p. The C
// API has checked the arguments (capi/approx.cpp: sizes below 2^32 - 1, SUPPORT_NEIGHBOURS < n,
// a span whose square is finite). Returns a status, IFPM_ENOMEM, IFPM_EDOM (weights overflow)
// or IFPM_ESING (strict mode), messages naming the function fn; on failure the approximator's
// previous plan is left as it was.
// tie_rank (by particle of p; null: the particle's index) breaks ties in distance between
// nearest particles.
int build_plan(Approximator &a, const ifpm_particles &p, const double *targets, std::size_t m, const char *fn,
               const index_t *tie_rank = nullptr);

// Applies a's plan to k fields stored particle-major (f[i*k + c]): value (n*k) and grad
// (n*k*dim) may be null. f is checked by the caller. At order 2 the order-2 value and gradient.
void apply_plan(const Approximator &a, std::size_t k, const double *f, double *value, double *grad);

// The Hessians of k fields from a plan of order 2 (the caller checks the order):
// hess[(i*k + c) * dim(dim+1)/2 + e], upper triangle row by row.
void apply_plan_hessian(const Approximator &a, std::size_t k, const double *f, double *hess);

// The Hessians' traces (the Laplacian of an order-2 plan) of k fields: trace[i*k + c]. The
// diagonal weights of each entry are summed first, so this is one pass with one weight per
// entry, not the sum of three apply_plan_hessian components (equal to rounding).
void apply_plan_hessian_trace(const Approximator &a, std::size_t k, const double *f, double *trace);

// Threads to use for a parallel region over `blocks` blocks under these settings.
int thread_count(const Settings &settings, std::size_t blocks);

}  // namespace ifpm

#endif
