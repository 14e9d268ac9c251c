// The init of libifpm_mpi's approximators: the collective body of ifpm_mpi_approx_init()
// (init_plan(): checks, distribute, halos grown until they hold every stencil, the libifpm
// plans of this rank) and the building of a libifpm plan in a spare approximator.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <numeric>
#include <utility>
#include <vector>

#include "approx/ifpm_reach.hpp"
#include "approx/support_repair.hpp"
#include "approx_state.hpp"
#include "status.hpp"

namespace ifpm_mpi {
namespace {

// Slots of the local particle set. Kernel methods: owned particles first, then the ghosts
// (ties do not matter to them), rows = owned. IFPM: owned and ghosts merged in union order, so
// that the tie ranks of its nearest-neighbour search are those of the union; the rows are the
// slots up to the last owned particle (the ghosts among them are computed and discarded).
void order_local_set(const ifpm_mpi_approx &a, RankPlan &plan, std::vector<double> &x,
                     std::vector<double> &volume) {
  const std::size_t n_owned = plan.owned.size(), n_ghosts = plan.ghosts.size(), dim = a.dim;
  plan.owned_slot.resize(n_owned);
  plan.ghost_slot.resize(n_ghosts);
  if (!is_ifpm(a)) {
    std::iota(plan.owned_slot.begin(), plan.owned_slot.end(), 0);
    std::iota(plan.ghost_slot.begin(), plan.ghost_slot.end(), n_owned);
    plan.rows = n_owned;
  } else {
    std::size_t o = 0, g = 0, slot = 0;
    plan.rows = 0;
    while (o < n_owned || g < n_ghosts) {
      if (g == n_ghosts || (o < n_owned && plan.owned.gid[o] < plan.ghosts.gid[g])) {
        plan.owned_slot[o++] = slot++;
        plan.rows = slot;
      } else {
        plan.ghost_slot[g++] = slot++;
      }
    }
  }
  plan.local_size = n_owned + n_ghosts;
  x.resize((n_owned + n_ghosts) * dim);
  volume.resize(n_owned + n_ghosts);
  for (std::size_t o = 0; o < n_owned; ++o) {
    std::copy(&plan.owned.x[o * dim], &plan.owned.x[(o + 1) * dim], &x[plan.owned_slot[o] * dim]);
    volume[plan.owned_slot[o]] = plan.owned.volume[o];
  }
  for (std::size_t g = 0; g < n_ghosts; ++g) {
    std::copy(&plan.ghosts.x[g * dim], &plan.ghosts.x[(g + 1) * dim], &x[plan.ghost_slot[g] * dim]);
    volume[plan.ghost_slot[g]] = plan.ghosts.volume[g];
  }
}

// Builds plan.local on the local set (x, volume); status, with the rank in the message.
int build_local(ifpm_mpi_approx &a, RankPlan &plan, const std::vector<double> &x,
                const std::vector<double> &volume) {
  keep_spare(a.spares.local, plan.local);  // an earlier attempt of this init (IFPM's halo grows)
  plan.owned_cond.assign(plan.owned.size(), 1.0);
  plan.owned_flags.assign(plan.owned.size(), 0);
  if (plan.rows == 0) return IFPM_SUCCESS;
  std::vector<double> &cond = a.scratch.cond;
  std::vector<unsigned> &flags = a.scratch.flags;
  if (int code = build_approx(a, x, volume, plan.rows, a.spares.local, plan.local, cond, flags)) return code;
  for (std::size_t o = 0; o < plan.owned.size(); ++o) {
    plan.owned_cond[o] = cond[plan.owned_slot[o]];
    plan.owned_flags[o] = flags[plan.owned_slot[o]];
  }
  return IFPM_SUCCESS;
}

}  // namespace

// Forgets approx's plan and keeps the approximator, with that plan's memory, as the spare to
// build in next, unless there is one already. Cannot fail.
void keep_spare(std::unique_ptr<ifpm_approx, ApproxDeleter> &spare,
                std::unique_ptr<ifpm_approx, ApproxDeleter> &approx) {
  if (!approx) return;
  ifpm_approx_clear(approx.get());
  if (!spare) spare = std::move(approx);
  approx.reset();
}

// A libifpm plan of the first `rows` particles of the set (x, volume), with its rows' cond
// and flags; status, with the rank in the message.
// Built in `spare` if it holds an approximator (it is then taken), else in a new one; approx
// receives it, on failure too (keep_spare() gives it back).
int build_approx(const ifpm_mpi_approx &a, const std::vector<double> &x, const std::vector<double> &volume,
                 std::size_t rows, std::unique_ptr<ifpm_approx, ApproxDeleter> &spare,
                 std::unique_ptr<ifpm_approx, ApproxDeleter> &approx, std::vector<double> &cond,
                 std::vector<unsigned> &flags) {
  static const char *fn = "ifpm_mpi_approx_init";
  const std::size_t n = volume.size();
  std::unique_ptr<ifpm_approx, ApproxDeleter> local =
      spare ? std::move(spare)
            : std::unique_ptr<ifpm_approx, ApproxDeleter>(ifpm_approx_alloc(a.type, a.dim, a.kernel.get()));
  ifpm_particles *p = local ? ifpm_particles_alloc(a.dim, n) : nullptr;
  int code = p ? IFPM_SUCCESS : ifpm_last_errno();
  for (const auto &param : a.params)
    if (code == IFPM_SUCCESS) code = ifpm_approx_set_param(local.get(), param.first, param.second);
  if (code == IFPM_SUCCESS) code = ifpm_particles_set_positions(p, x.data());
  if (code == IFPM_SUCCESS) code = ifpm_particles_set_volumes(p, volume.data());
  if (code == IFPM_SUCCESS) code = ifpm_approx_init_targets(local.get(), p, nullptr, rows);
  ifpm_particles_free(p);
  approx = std::move(local);
  if (code != IFPM_SUCCESS) return fail(code, "%s: rank %d: %s", fn, a.rank, ifpm_last_error());
  cond.resize(rows);
  flags.resize(rows);
  ifpm_approx_diagnostics(approx.get(), cond.data(), flags.data());
  return IFPM_SUCCESS;
}

// Collective init body; on success a.plan is the new plan.
int init_plan(ifpm_mpi_approx &a, std::size_t n_local, const double *x, const double *volumes) {
  static const char *fn = "ifpm_mpi_approx_init";
  int code = IFPM_SUCCESS;
  if (n_local > 0 && x == nullptr)
    code = fail(IFPM_EINVAL, "%s: rank %d: x is NULL with n_local = %zu", fn, a.rank, n_local);
  for (std::size_t i = 0; code == IFPM_SUCCESS && i < n_local * a.dim; ++i)
    if (!std::isfinite(x[i]))
      code = fail(IFPM_EDOM, "%s: rank %d: x[%zu*%zu+%zu] is %s", fn, a.rank, a.dim, i / a.dim, i % a.dim,
                  std::isnan(x[i]) ? "NaN" : "Inf");
  for (std::size_t i = 0; code == IFPM_SUCCESS && volumes && i < n_local; ++i)
    if (!(std::isfinite(volumes[i]) && volumes[i] > 0))
      code = fail(IFPM_EDOM, "%s: rank %d: volumes[%zu] = %g, must be finite and > 0", fn, a.rank, i,
                  volumes[i]);
  if ((code = agree(a.comm, code)) != IFPM_SUCCESS) return code;

  std::vector<unsigned long long> counts(a.size);
  const unsigned long long mine = n_local;
  MPI_Allgather(&mine, 1, MPI_UNSIGNED_LONG_LONG, counts.data(), 1, MPI_UNSIGNED_LONG_LONG, a.comm);
  std::vector<unsigned long long> offsets(a.size + 1, 0);
  for (int r = 0; r < a.size; ++r) offsets[r + 1] = offsets[r] + counts[r];
  const unsigned long long total = offsets[a.size];
  if (total == 0) return fail(IFPM_EINVAL, "%s: no rank passed any particle", fn);
  if (total >= std::numeric_limits<std::uint32_t>::max())
    return fail(IFPM_EINVAL, "%s: %llu particles in all, at most %u are supported", fn, total,
                std::numeric_limits<std::uint32_t>::max() - 1);

  // Built in the spare plan's arrays. Whatever happens, `plan` (on success: the plan it
  // replaced) becomes the spare again, its libifpm approximators cleared.
  RankPlan plan = std::move(a.spare_plan);
  struct KeepSpares {
    ifpm_mpi_approx &a;
    RankPlan &plan;
    ~KeepSpares() {
      keep_spare(a.spares.local, plan.local);
      keep_spare(a.spares.widened, plan.widened);
      a.spare_plan = std::move(plan);
    }
  } keep_spares{a, plan};
  plan.n_local = n_local;
  plan.rows = plan.local_size = plan.widened_size = 0;
  plan.widened_owned.clear();
  std::vector<std::uint64_t> &gid = a.scratch.gid;
  gid.resize(n_local);
  for (std::size_t i = 0; i < n_local; ++i) gid[i] = offsets[a.rank] + i;
  distribute(a, plan, x, volumes, gid);

  std::vector<double> &local_x = a.scratch.local_x, &local_volume = a.scratch.local_volume;
  if (!is_ifpm(a)) {
    // Kernel methods read exactly the particles within the kernel's support, and a particle
    // whose support FPM's repair widened (SUPPORT_WIDENED) up to its widest retry: where any
    // rank has one, every rank builds again on a halo that wide. A particle that was not
    // widened reads the same particles either way, so it is built the same.
    //
    // Automatic supports (SUPPORT_NEIGHBOURS = k): a particle's support is SUPPORT_FACTOR times
    // the distance to its k-th nearest other particle. The halo first grows, as IFPM's, until
    // every owned particle's k nearest are provably local (then libifpm finds the union's k-th
    // distance on the local set), then widens to the largest such support over the ranks.
    double support = ifpm_kernel_support(a.kernel.get());
    const AutomaticSupports &automatic = a.automatic;
    if (automatic.neighbours > 0) {
      if (automatic.neighbours > total - 1)
        return fail(IFPM_EINVAL, "%s: SUPPORT_NEIGHBOURS = %zu needs more than %llu particles in all", fn,
                    automatic.neighbours, total);
      std::unique_ptr<LocalSearch> local;  // the last local set's, which the k-th distances read too
      for (double radius = first_ifpm_radius(a, n_local, x, total);; radius *= 2) {
        exchange_halo(a, plan, radius);
        order_local_set(a, plan, local_x, local_volume);
        local = std::make_unique<LocalSearch>(local_x, a.dim);
        if (all_ranks(a.comm,
                      halo_holds(plan, *local, total, [&](std::size_t) { return automatic.neighbours; })))
          break;
      }
      double largest = largest_automatic_support(a, plan, *local, automatic);
      MPI_Allreduce(MPI_IN_PLACE, &largest, 1, MPI_DOUBLE, MPI_MAX, a.comm);
      // libifpm rounds h_i = factor / support ratio * distance, then the support: a margin.
      support = largest * (1 + 1e-6);
    }
    if (automatic.neighbours == 0 || support > plan.halo_radius) {
      exchange_halo(a, plan, support);
      order_local_set(a, plan, local_x, local_volume);
    }
    code = build_local(a, plan, local_x, local_volume);
    if ((code = agree(a.comm, code)) != IFPM_SUCCESS) return code;
    // The rows to build again on a wide halo (exchange_halo and build_widened read the list).
    for (std::size_t o = 0; o < plan.owned.size(); ++o)
      if (reads_beyond_support(plan.owned_flags[o])) plan.widened_owned.push_back(o);
    if (!all_ranks(a.comm, plan.widened_owned.empty())) {
      // The wider halo holds the narrow one: the narrow halo, and the particles within the
      // widest retry of a widened particle, sent to its owner only. Every row but the widened
      // ones is complete on the narrow set and is kept; the widened rows are built again on
      // the wider set. A rank that received no new ghost (one rank alone, say) keeps its plan
      // whole.
      const std::vector<std::uint64_t> narrow_gids = plan.ghosts.gid;
      const std::vector<std::size_t> narrow_ghost_slot = plan.ghost_slot;
      exchange_halo(a, plan, support, support * ifpm::widest_support_factor());
      code = IFPM_SUCCESS;
      if (plan.ghosts.size() != narrow_gids.size())
        code = build_widened(a, plan, narrow_gids, narrow_ghost_slot);
      if ((code = agree(a.comm, code)) != IFPM_SUCCESS) return code;
    }
  } else {
    // IFPM reads up to ifpm_stencil_reach() nearest particles, and a repaired particle up to
    // its repair reach (approx/ifpm_reach.hpp, the numbers IFPM's search reads): grow the
    // radius until each owned particle's needs are provably held (halo_holds). The first test
    // needs no plan; the second reads which particles were repaired.
    int order = 1;  // the last ORDER set, as libifpm applies them in turn
    for (const auto &param : a.params)
      if (param.first == IFPM_PARAM_ORDER) order = static_cast<int>(param.second);
    const std::size_t m = ifpm::ifpm_stencil_reach(a.dim, order);
    const std::size_t reach = ifpm::ifpm_repair_reach(a.dim, order);
    double radius = first_ifpm_radius(a, n_local, x, total);
    for (;;) {
      exchange_halo(a, plan, radius);
      order_local_set(a, plan, local_x, local_volume);
      LocalSearch local(local_x, a.dim);  // both tests of this radius read it
      if (all_ranks(a.comm, halo_holds(plan, local, total, [&](std::size_t) { return m; }))) {
        code = build_local(a, plan, local_x, local_volume);
        if ((code = agree(a.comm, code)) != IFPM_SUCCESS) return code;
        auto needed = [&](std::size_t o) {
          return (plan.owned_flags[o] & IFPM_FLAG_STENCIL_REPAIRED) ? reach : m;
        };
        if (all_ranks(a.comm, halo_holds(plan, local, total, needed))) break;
      }
      radius *= 2;
    }
  }

  if (a.strict) {
    // The lowest degenerate particle of the union, named by its caller's rank and index.
    std::uint64_t first = std::numeric_limits<std::uint64_t>::max();
    std::size_t first_owned = 0;
    for (std::size_t o = 0; o < plan.owned.size(); ++o)
      if ((plan.owned_flags[o] & not_full_order) && plan.owned.gid[o] < first)
        first = plan.owned.gid[o], first_owned = o;
    std::uint64_t lowest = first;
    MPI_Allreduce(MPI_IN_PLACE, &lowest, 1, MPI_UINT64_T, MPI_MIN, a.comm);
    code = IFPM_SUCCESS;
    if (first != std::numeric_limits<std::uint64_t>::max() && first == lowest) {
      const int origin =
          static_cast<int>(std::upper_bound(offsets.begin(), offsets.end(), first) - offsets.begin()) - 1;
      code = fail(IFPM_ESING,
                  "%s: strict mode: particle %llu of rank %d is degenerate for %s (flags 0x%x, cond %.3g)",
                  fn, static_cast<unsigned long long>(first - offsets[origin]), origin,
                  ifpm_approx_name(plan.local.get()), plan.owned_flags[first_owned],
                  plan.owned_cond[first_owned]);
    }
    if ((code = agree(a.comm, code)) != IFPM_SUCCESS) return code;
  }
  std::swap(a.plan, plan);
  a.initialised = true;
  return IFPM_SUCCESS;
}

}  // namespace ifpm_mpi
