// The shared front end of init: one neighbour search for the whole set, particles cut into
// blocks that threads build independently, then the strict-mode check. A particle's stencil
// and weights depend only on the particle, never on its block or thread, so results are
// bitwise identical for any thread count.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <memory>
#include <new>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "approx/method.hpp"
#include "approx/supports.hpp"
#include "core/error.hpp"
#include "neighbours/bounding_box.hpp"
#include "neighbours/spatial_order.hpp"

namespace ifpm {
namespace {

// Rows per block: at most 2048 (a block's weights stay in cache while apply reads them), and at
// least 4 blocks per thread where that leaves 256 rows a block, so that the dynamic schedule
// balances the threads on the small sets a flow rebuilds every step (doc/benchmarks.md, "Flows").
constexpr std::size_t max_rows_per_block = 2048, min_rows_per_block = 256;

std::size_t rows_per_block(std::size_t m, int threads) {
  const std::size_t blocks = 4 * static_cast<std::size_t>(threads);
  return std::clamp<std::size_t>((m + blocks - 1) / blocks, min_rows_per_block, max_rows_per_block);
}

// The flags that strict mode rejects: the answer is not of the method's full order.
// (EXTRAPOLATED alone is a full-order answer, outside the cloud.)
constexpr unsigned not_full_order = IFPM_FLAG_ILL_CONDITIONED | IFPM_FLAG_REDUCED_ORDER | IFPM_FLAG_ISOLATED;

// The calling thread's scratch for building blocks: it keeps its capacity from block to block
// and from init to init (threads of OpenMP's pool live on).
BlockScratch &thread_scratch() {
  thread_local BlockScratch scratch;
  return scratch;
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

namespace {

// The search of a nearest-set method's full init (IFPM: every query is at a particle): a cell
// grid sized for about 4 m nearest where the set is even enough for one (grid_nearest.cpp: the
// kd-tree's answers, bit for bit, in a fraction of its instructions), else the kd-tree; in 1D
// the sorted line, which is as cheap.
std::unique_ptr<NeighbourSearch> nearest_sets_search(const Approximator &a, const ifpm_particles &sorted,
                                                     const index_t *order) {
  const double *points = sorted.positions.data();
  if (sorted.dim > 1) {
    const std::size_t wanted =
        std::max<std::size_t>(12, 4 * plan_components(sorted.dim, static_cast<std::size_t>(a.settings.order)));
    const double radius = first_neighbour_radius(sorted, std::min(wanted, sorted.n - 1));
    if (std::unique_ptr<GridSearch> grid = make_cell_grid(points, sorted.n, sorted.dim, radius))
      return make_grid_nearest_search(std::move(grid), points, sorted.n, sorted.dim, order, radius);
  }
  return make_neighbour_search(points, sorted.n, sorted.dim, order);
}

}  // namespace

int build_plan(Approximator &a, const ifpm_particles &p, const double *targets, std::size_t m, const char *fn,
               const index_t *tie_rank) {
  // The methods run on a copy of the particles in a spatial order, so that neighbours are
  // near in memory whatever the caller's order; the plan is translated back at the end.
  // The steps before the blocks run on the blocks' threads too: what one thread does alone
  // bounds the speed-up of init.
  const int threads = thread_count(a.settings, (m + min_rows_per_block - 1) / min_rows_per_block);
  const std::size_t particles_per_block = rows_per_block(m, threads);
  const std::size_t block_count = (m + particles_per_block - 1) / particles_per_block;
  std::vector<index_t> order = spatial_order(p.positions.data(), p.n, p.dim, threads);
  ifpm_particles sorted{p.dim, p.n, ParticleValues(p.n * p.dim), ParticleValues(p.n), {}, {}};
#pragma omp parallel for schedule(static) num_threads(threads)
  for (std::size_t s = 0; s < p.n; ++s) {
    for (std::size_t d = 0; d < p.dim; ++d) sorted.positions[s * p.dim + d] = p.positions[order[s] * p.dim + d];
    sorted.volumes[s] = p.volumes[order[s]];
  }
  const bool own_lengths = has_target_smoothing_lengths(a, p);
  if (own_lengths && a.settings.support_neighbours == 0) {
    sorted.smoothing_lengths.resize(p.n);
    for (std::size_t s = 0; s < p.n; ++s) sorted.smoothing_lengths[s] = p.smoothing_lengths[order[s]];
  }

  // Targets, in a spatial order of their own. A full init's targets are the sorted sources
  // themselves; owned particles first take the slots of the first m particles, in the same
  // order, and are built from the same searches, so their rows are a full init's bit for bit.
  std::vector<index_t> target_order, target_self;  // empty in a full init
  std::vector<double> target_positions;
  const double *target_xs = sorted.positions.data();
  if (targets == nullptr && m < p.n) {
    target_order.reserve(m);
    target_self.reserve(m);
    for (std::size_t s = 0; s < p.n; ++s)
      if (order[s] < m) target_order.push_back(order[s]), target_self.push_back(static_cast<index_t>(s));
  } else if (targets != nullptr) {
    target_order = spatial_order(targets, m, p.dim, threads);
    target_self.assign(m, no_source);
  }
  if (!target_order.empty()) {
    target_positions.resize(m * p.dim);
    for (std::size_t t = 0; t < m; ++t)
      for (std::size_t d = 0; d < p.dim; ++d)
        target_positions[t * p.dim + d] = targets ? targets[target_order[t] * p.dim + d]
                                                  : sorted.positions[target_self[t] * p.dim + d];
    target_xs = target_positions.data();
  }

  // The searches' tie ranks by slot: the caller's index, or the rank given for it.
  std::vector<index_t> slot_rank;
  if (tie_rank) {
    slot_rank.resize(p.n);
    for (std::size_t s = 0; s < p.n; ++s) slot_rank[s] = tie_rank[order[s]];
  }
  const index_t *ranks = tie_rank ? slot_rank.data() : order.data();

  // Kernel methods ask for everything within the support, IFPM for the nearest particles
  // (ties by the caller's index); kernel methods at points that are no particles also for the
  // nearest source of a point whose support holds none.
  // Supports of their own (automatic, or the particles' smoothing lengths) vary from target to
  // target. Automatic supports at the sources come from a cell grid where the set is even
  // enough for one (the grid's radius queries find a particle's k-th neighbour in a third of
  // the instructions of the kd-tree's k-nearest query, measured at 10^5 random 2D points), and
  // the same grid then serves the stencils, whatever their radius; a graded or clustered set
  // makes the grid crowded and gets the kd-tree. The particles' own lengths get a grid while
  // they vary by at most 2x, the kd-tree beyond.
  std::unique_ptr<RadiusSearch> radius_search;
  std::unique_ptr<NeighbourSearch> nearest_search;
  std::unique_ptr<GridSearch> grid;
  double grid_radius = 0;
  if (own_lengths && a.settings.support_neighbours > 0 && targets == nullptr) {
    grid_radius = first_neighbour_radius(sorted, a.settings.support_neighbours);
    grid = make_cell_grid(sorted.positions.data(), p.n, p.dim, grid_radius);
  }
  if (!a.type->needs_kernel && targets == nullptr)
    nearest_search = nearest_sets_search(a, sorted, ranks);
  else if (!a.type->needs_kernel || targets != nullptr || (own_lengths && !grid))
    nearest_search = make_neighbour_search(sorted.positions.data(), p.n, p.dim, ranks);
  const index_t *self_of_slot = target_self.empty() ? nullptr : target_self.data();
  std::vector<double> target_h;
  if (own_lengths) {
    target_h = target_smoothing_lengths(a, sorted, nearest_search.get(), grid.get(), grid_radius, target_xs,
                                        self_of_slot, m);
    if (grid) {
      radius_search = std::move(grid);
    } else if (targets == nullptr) {
      const auto [smallest, largest] = std::minmax_element(target_h.begin(), target_h.end());
      const double support_q = a.kernel->type->support_q;
      if (*largest <= 2 * *smallest)
        radius_search = make_radius_search(sorted.positions.data(), p.n, p.dim, support_q * *largest);
    }
  } else if (a.type->needs_kernel && targets == nullptr) {
    radius_search = make_radius_search(sorted.positions.data(), p.n, p.dim, a.kernel->support);
  }
  const RadiusSearch *radius = radius_search ? radius_search.get() : nearest_search.get();
  const BuildInput input{sorted,     a.kernel ? &*a.kernel : nullptr,
                         a.settings, radius,
                         nearest_search.get(), target_xs,
                         self_of_slot, target_h.empty() ? nullptr : target_h.data()};

  // The plan is built in the chunks the approximator kept from its previous plan, if any: they
  // are resident already. They go back to the approximator whatever happens to this init.
  Plan plan;
  plan.arena = a.spare_arena ? std::move(a.spare_arena) : std::make_unique<PlanArena>();
  plan.arena->reuse();
  struct KeepArena {
    Approximator &a;
    Plan &plan;
    ~KeepArena() {
      if (plan.arena) a.spare_arena = std::move(plan.arena);
    }
  } keep_arena{a, plan};
  plan.n = m;
  plan.sources = p.n;
  plan.dim = p.dim;
  plan.taylor_order = static_cast<std::size_t>(a.settings.order);
  plan.blocks.resize(block_count);
  std::atomic<bool> out_of_memory{false};

#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
  for (std::size_t b = 0; b < block_count; ++b) {
    if (out_of_memory.load(std::memory_order_relaxed)) continue;
    StencilBlock &block = plan.blocks[b];
    const std::size_t begin = b * particles_per_block;
    const std::size_t end = std::min(m, begin + particles_per_block);
    block.first_slot = begin;
    block.count = end - begin;
    // Neighbours stay slots of the spatial order, so that apply reads a gathered copy of f
    // in that order, much faster than reading f where the caller's order scatters
    // neighbours (doc/benchmarks.md).
    try {  // no exception may cross the OpenMP region
      block.bind(thread_scratch(), *plan.arena);
      a.type->build_block(input, block);
      block.finish_block();
    } catch (...) {
      out_of_memory.store(true);
    }
  }
  if (out_of_memory.load()) return IFPM_RAISE(IFPM_ENOMEM, "%s: out of memory building the plan", fn);

  // Points that are no particles, outside the sources' bounding box, are extrapolated.
  const BoundingBox source_box = bounding_box(sorted.positions.data(), p.n, p.dim);
  auto outside_sources = [&](std::size_t t) {
    for (std::size_t d = 0; d < p.dim; ++d)
      if (target_xs[t * p.dim + d] < source_box.lo[d] || target_xs[t * p.dim + d] > source_box.hi[d]) return true;
    return false;
  };
  const index_t *targets_order = target_order.empty() ? order.data() : target_order.data();
  const char *row_name = targets ? "target" : "particle";
  std::size_t first_degenerate = m;  // strict mode names the lowest such index
  const StencilBlock *degenerate_block = nullptr;
  std::size_t degenerate_slot = 0;
  for (StencilBlock &block : plan.blocks) {
    plan.entries += block.neighbours.size();
    if (!std::isfinite(block.weight_bound))
      return IFPM_RAISE(IFPM_EDOM, "%s: the weights of %s %u overflow (volumes and h out of range)", fn,
                        row_name, targets_order[block.first_slot + block.overflowed]);
    plan.weight_bound = std::max(plan.weight_bound, block.weight_bound);
    for (std::size_t k = 0; k < block.count; ++k) {
      if (targets && outside_sources(block.first_slot + k)) block.flags[k] |= IFPM_FLAG_EXTRAPOLATED;
      if (block.flags[k] == IFPM_FLAG_OK) continue;
      // Degenerate: the particle could not be given a full-order answer by any means (a
      // fallback solve, a dropped gradient direction, no neighbour). A stencil that IFPM
      // repaired to full order is not, whatever the condition number of the nearest set it
      // replaced (+Inf for coincident or collinear neighbours).
      const bool degenerate = (block.flags[k] & not_full_order) != 0;
      const std::size_t row = targets_order[block.first_slot + k];
      if (degenerate && row < first_degenerate) {
        first_degenerate = row;
        degenerate_block = &block;
        degenerate_slot = k;
      }
      ++plan.flagged;
    }
  }
  if (a.settings.strict && degenerate_block)
    return IFPM_RAISE(IFPM_ESING, "%s: strict mode: %s %zu is degenerate for %s (flags 0x%x, cond %.3g)", fn,
                      row_name, first_degenerate, a.type->name, degenerate_block->flags[degenerate_slot],
                      degenerate_block->cond[degenerate_slot]);
  plan.order = std::move(order);
  plan.target_order = std::move(target_order);
  plan.target_h = std::move(target_h);
  plan.arena->release_unused();
  // The previous plan's chunks become the spare the next init builds in.
  std::swap(a.plan, plan);
  a.initialised = true;
  return IFPM_SUCCESS;
}

}  // namespace ifpm
