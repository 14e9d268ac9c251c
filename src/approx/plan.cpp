// The shared front end of init: one neighbour search for the whole set, particles cut into
// blocks that threads build independently, then the strict-mode check. A particle's stencil
// and weights depend only on the particle, never on its block or thread, so results are
// bitwise identical for any thread count.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <memory>
#include <new>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "approx/method.hpp"
#include "core/error.hpp"
#include "neighbours/bounding_box.hpp"
#include "neighbours/spatial_order.hpp"

namespace ifpm {
namespace {

constexpr std::size_t particles_per_block = 2048;

// The flags that strict mode rejects: the answer is not of the method's full order.
constexpr unsigned not_full_order = IFPM_FLAG_ILL_CONDITIONED | IFPM_FLAG_REDUCED_ORDER | IFPM_FLAG_ISOLATED;

// The largest coordinate span must have a finite square, or distances overflow.
bool extent_is_representable(const ifpm_particles &p) {
  const BoundingBox box = bounding_box(p.positions.data(), p.n, p.dim);
  for (std::size_t d = 0; d < p.dim; ++d) {
    const double span = box.hi[d] - box.lo[d];
    if (!std::isfinite(span * span * 3.0)) return false;
  }
  return true;
}

}  // namespace

int thread_count(const Settings &settings, std::size_t blocks) {
#ifdef _OPENMP
  const int wanted = settings.threads > 0 ? settings.threads : omp_get_max_threads();
  // No more threads than blocks: a small plan runs on one thread without waking others.
  return static_cast<int>(std::min<std::size_t>(static_cast<std::size_t>(wanted), std::max<std::size_t>(blocks, 1)));
#else
  (void)settings;
  (void)blocks;
  return 1;
#endif
}

int build_plan(ifpm_approx &a, const ifpm_particles &p) {
  static const char *fn = "ifpm_approx_init";
  if (p.n >= std::numeric_limits<index_t>::max())
    return IFPM_RAISE(IFPM_EINVAL, "%s: p has %zu particles, at most %zu are supported", fn, p.n,
                      static_cast<std::size_t>(std::numeric_limits<index_t>::max()) - 1);
  if (!extent_is_representable(p))
    return IFPM_RAISE(IFPM_EDOM, "%s: the particles span too large a range for squared distances", fn);

  // The methods run on a copy of the particles in a spatial order, so that neighbours are
  // near in memory whatever the caller's order; the plan is translated back at the end.
  std::vector<index_t> order = spatial_order(p.positions.data(), p.n, p.dim);
  ifpm_particles sorted{p.dim, p.n, std::vector<double>(p.n * p.dim), std::vector<double>(p.n)};
  for (std::size_t s = 0; s < p.n; ++s) {
    for (std::size_t d = 0; d < p.dim; ++d) sorted.positions[s * p.dim + d] = p.positions[order[s] * p.dim + d];
    sorted.volumes[s] = p.volumes[order[s]];
  }
  // Kernel methods ask for everything within the support, IFPM for the nearest particles
  // (ties by the caller's index).
  std::unique_ptr<RadiusSearch> radius_search;
  std::unique_ptr<NeighbourSearch> nearest_search;
  if (a.type->needs_kernel)
    radius_search = make_radius_search(sorted.positions.data(), p.n, p.dim, a.kernel->support);
  else
    nearest_search = make_neighbour_search(sorted.positions.data(), p.n, p.dim, order.data());
  const BuildInput input{sorted, a.kernel ? &*a.kernel : nullptr, a.settings, radius_search.get(),
                         nearest_search.get()};

  Plan plan;
  plan.n = p.n;
  plan.dim = p.dim;
  const std::size_t block_count = (p.n + particles_per_block - 1) / particles_per_block;
  plan.blocks.resize(block_count);
  std::atomic<bool> out_of_memory{false};

#pragma omp parallel for schedule(dynamic, 1) num_threads(thread_count(a.settings, block_count))
  for (std::size_t b = 0; b < block_count; ++b) {
    if (out_of_memory.load(std::memory_order_relaxed)) continue;
    StencilBlock &block = plan.blocks[b];
    const std::size_t begin = b * particles_per_block;
    const std::size_t end = std::min(p.n, begin + particles_per_block);
    block.first_slot = begin;
    block.count = end - begin;
    // Neighbours stay slots of the spatial order, so that apply reads a gathered copy of f
    // in that order (2.6x faster than reading f where the caller's order scatters
    // neighbours, measured at 10^6 random 2D points).
    try {  // no exception may cross the OpenMP region
      a.type->build_block(input, block);
      block.finish_block();
    } catch (...) {
      out_of_memory.store(true);
    }
  }
  if (out_of_memory.load()) return IFPM_RAISE(IFPM_ENOMEM, "%s: out of memory building the plan", fn);

  std::size_t first_degenerate = p.n;  // strict mode names the lowest such index
  const StencilBlock *degenerate_block = nullptr;
  std::size_t degenerate_slot = 0;
  for (const StencilBlock &block : plan.blocks) {
    plan.entries += block.neighbours.size();
    if (!std::isfinite(block.weight_bound))
      return IFPM_RAISE(IFPM_EDOM,
                        "%s: the weights of particle %u overflow (volumes %g and h out of range)",
                        fn, order[block.first_slot + block.overflowed],
                        p.volumes[order[block.first_slot + block.overflowed]]);
    plan.weight_bound = std::max(plan.weight_bound, block.weight_bound);
    for (std::size_t k = 0; k < block.count; ++k) {
      if (block.flags[k] == IFPM_FLAG_OK) continue;
      // Degenerate: the particle could not be given a full-order answer by any means (a
      // fallback solve, a dropped gradient direction, no neighbour). A stencil that IFPM
      // repaired to full order is not, whatever the condition number of the nearest set it
      // replaced (+Inf for coincident or collinear neighbours).
      const bool degenerate = (block.flags[k] & not_full_order) != 0;
      if (degenerate && order[block.first_slot + k] < first_degenerate) {
        first_degenerate = order[block.first_slot + k];
        degenerate_block = &block;
        degenerate_slot = k;
      }
      ++plan.flagged;
    }
  }
  if (a.settings.strict && degenerate_block)
    return IFPM_RAISE(IFPM_ESING,
                      "%s: strict mode: particle %zu is degenerate for %s (flags 0x%x, cond %.3g)",
                      fn, first_degenerate, a.type->name, degenerate_block->flags[degenerate_slot],
                      degenerate_block->cond[degenerate_slot]);
  plan.order = std::move(order);
  a.plan = std::move(plan);
  a.initialised = true;
  return IFPM_SUCCESS;
}

}  // namespace ifpm
