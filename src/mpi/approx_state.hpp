// What libifpm_mpi's approximator holds (struct ifpm_mpi_approx: its rank's plan, spares and
// reusable arrays) and the declarations that its files share: decomposition.cpp (distribute),
// halos.cpp (halo search and widening), init.cpp, apply.cpp and approx.cpp (the C entry
// points). Internal to libifpm_mpi.
#ifndef IFPM_MPI_APPROX_STATE_HPP
#define IFPM_MPI_APPROX_STATE_HPP

#include <cstddef>
#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

#include <ifpm/ifpm.h>
#include <ifpm/ifpm_mpi.h>

#include "neighbours/search.hpp"
#include "exchange.hpp"

namespace ifpm_mpi {

struct ApproxDeleter {
  void operator()(ifpm_approx *a) const { ifpm_approx_free(a); }
};
struct KernelDeleter {
  void operator()(ifpm_kernel *k) const { ifpm_kernel_free(k); }
};

// Particles as one rank holds them: positions, volumes and indices in the union.
struct LocalPoints {
  std::vector<double> x, volume;
  std::vector<std::uint64_t> gid;
  std::size_t size() const { return gid.size(); }
};

// What init builds; swapped into the approximator only when every rank succeeded.
struct RankPlan {
  std::size_t n_local = 0;
  // Caller -> owners: the caller's indices in send order, and each received item's owned index.
  std::vector<std::size_t> caller_in_send_order;
  Exchange to_owners;
  std::vector<std::size_t> owned_of_received;
  LocalPoints owned;  // sorted by gid
  // Owners -> ghosts: owned indices in send order, and each received item's ghost index.
  std::vector<std::size_t> halo_sends;
  Exchange halo;
  std::vector<std::size_t> ghost_of_received;
  LocalPoints ghosts;  // sorted by gid
  double halo_radius = 0;
  // The local particle set given to libifpm: slots of the owned and the ghost particles, and
  // the number of rows (targets) its plan computes, owned particles among them.
  std::vector<std::size_t> owned_slot, ghost_slot;
  std::size_t rows = 0, local_size = 0;
  std::unique_ptr<ifpm_approx, ApproxDeleter> local;
  // FPM's widened supports (init_plan): the rows of this rank's widened particles, built
  // again on the owned particles and the ghosts of the widest retry's halo; `local` keeps
  // every other row, on the set within the support. ghost_slot is then npos for the ghosts
  // that only `widened` reads. widened_owned: the owned index of each of its rows.
  std::unique_ptr<ifpm_approx, ApproxDeleter> widened;
  std::vector<std::size_t> widened_owned, widened_owned_slot, widened_ghost_slot;
  std::size_t widened_size = 0;
  std::vector<double> owned_cond;
  std::vector<unsigned> owned_flags;
};

// Apply's arrays, kept from call to call: fresh ones of a few MB each call cost more in page
// faults (glibc returns them to the system on free) than the apply itself (doc/benchmarks.md,
// "Figures behind the code's comments").
struct ApplyBuffers {
  std::vector<double> send, received, owned_f, local_f, row_value, row_grad, owned_rows, caller_rows,
      back_send, back_received, widened_f, widened_value, widened_grad;
};

// SUPPORT_NEIGHBOURS (0: off) and SUPPORT_FACTOR, as libifpm's approximators get them (read off
// a libifpm approximator at alloc and at set_param).
struct AutomaticSupports {
  std::size_t neighbours = 0;
  double factor = 0;
};

// libifpm approximators cleared (ifpm_approx_clear) after their plan was replaced, holding that
// plan's memory: init builds in them, so that a re-init (a time step of moving particles) faults
// in no fresh pages for its libifpm plans while the plan in use stays intact until every rank
// has succeeded: fresh approximators fault a whole plan's pages in at every init. One spare per
// plan role keeps the memory at one plan's worth per role.
struct SpareApproximators {
  std::unique_ptr<ifpm_approx, ApproxDeleter> local, widened;
};

// Init's temporary arrays, kept from init to init for the same reason as the spares: glibc
// gives arrays of several MB back to the system on free, and a fresh one faults its pages in
// again (doc/benchmarks.md, "Figures behind the code's comments"). Every user sizes and fills
// them afresh.
struct InitScratch {
  std::vector<double> send_x, send_v, recv_x, recv_v, local_x, local_volume, widened_x, widened_volume, cond;
  std::vector<std::uint64_t> send_g, recv_g, gid;
  std::vector<std::size_t> by_gid, ghost_slot;
  std::vector<unsigned> flags;
  std::vector<char> near, candidate_near;
  std::vector<double> centers_x;
  std::vector<std::size_t> candidates;
};

}  // namespace ifpm_mpi

struct ifpm_mpi_approx {
  MPI_Comm comm = MPI_COMM_NULL;
  int rank = 0, size = 1;
  const ifpm_approx_type *type = nullptr;
  std::size_t dim = 0;
  std::unique_ptr<ifpm_kernel, ifpm_mpi::KernelDeleter> kernel;
  std::vector<std::pair<ifpm_param, double>> params;  // in the order set, STRICT excluded
  bool strict = false;
  ifpm_mpi::AutomaticSupports automatic;
  bool initialised = false;
  ifpm_mpi::RankPlan plan;
  // The plan before it (its arrays' memory) and its libifpm approximators, cleared: the next
  // init builds in them. Init's arrays likewise.
  ifpm_mpi::RankPlan spare_plan;
  ifpm_mpi::SpareApproximators spares;
  ifpm_mpi::InitScratch scratch;
  // Calls on one approximator are collective, so never concurrent: apply may reuse these.
  mutable ifpm_mpi::ApplyBuffers buffers;
};

namespace ifpm_mpi {

inline constexpr unsigned not_full_order = IFPM_FLAG_ILL_CONDITIONED | IFPM_FLAG_REDUCED_ORDER | IFPM_FLAG_ISOLATED;

// The rows of a kernel method's narrow plan that may have read beyond the support: the ones
// FPM's repair widened, and the degenerate ones, whose retries may have failed on the narrow
// set for want of the ghosts beyond it (a particle alone near a rank border: ISOLATED on the
// narrow set, widened on the union). Both are built again on the wide halo; a row that was
// never retried reads the same particles either way.
inline bool reads_beyond_support(unsigned flags) {
  return (flags & (IFPM_FLAG_SUPPORT_WIDENED | not_full_order)) != 0;
}

inline bool is_ifpm(const ifpm_mpi_approx &a) {
  return a.type == ifpm_approx_ifpm;
}

// decomposition.cpp
// by_gid: the indices of gid in increasing gid order. Received items usually arrive in that
// order already (a rank's own particles, or one sender's, keep their order), and the check
// costs one pass where a sort costs many.
void order_by_gid(const std::vector<std::uint64_t> &gid, std::vector<std::size_t> &by_gid);
// Moves every particle to its owner; fills plan's caller -> owner maps and plan.owned.
void distribute(ifpm_mpi_approx &a, RankPlan &plan, const double *x, const double *volumes,
                const std::vector<std::uint64_t> &gid);

// halos.cpp
// Sends every owned particle within Chebyshev distance radius of another rank's owned box to
// that rank, and (wide_radius > 0) every owned particle within wide_radius of one of that
// rank's plan.widened_owned (whose rows may read that far: reads_beyond_support()); fills
// plan's halo maps and plan.ghosts, and plan.halo_radius with the widest of the two.
void exchange_halo(ifpm_mpi_approx &a, RankPlan &plan, double radius, double wide_radius = 0);

// libifpm's neighbour search (src/neighbours, compiled into libifpm_mpi too) over the local set
// (x, point-major), built on first use: the halo tests and the automatic supports' k-th
// distances of one local set share it. x must not change meanwhile.
class LocalSearch {
 public:
  LocalSearch(const std::vector<double> &x, std::size_t dim) : x_(x), dim_(dim) {}
  LocalSearch(const LocalSearch &) = delete;
  LocalSearch &operator=(const LocalSearch &) = delete;
  std::size_t size() const { return x_.size() / dim_; }
  const ifpm::NeighbourSearch &search() {
    if (!search_) search_ = ifpm::make_neighbour_search(x_.data(), size(), dim_);
    return *search_;
  }

 private:
  const std::vector<double> &x_;
  std::size_t dim_;
  std::unique_ptr<ifpm::NeighbourSearch> search_;
};

// Whether each owned particle's `needed(o)` nearest other particles in the union are provably
// among the local set: they are when that many local particles lie closer than the halo
// radius (shrunk by 1e-6 against rounding), since every particle of the union that close to an
// owned particle is within the radius of this rank's box and was sent; or when the local set
// is the whole union.
template <class Needed>
bool halo_holds(const RankPlan &plan, LocalSearch &local, unsigned long long total, Needed needed) {
  if (plan.owned.size() == 0 || local.size() == total) return true;
  const ifpm::NeighbourSearch &search = local.search();
  const double r = plan.halo_radius * (1 - 1e-6);
  for (std::size_t o = 0; o < plan.owned.size(); ++o)
    if (!search.holds_within(static_cast<ifpm::index_t>(plan.owned_slot[o]), r, needed(o))) return false;
  return true;
}

// After exchange_halo() at the widest retry's radius, with plan.local built on the narrower
// halo (whose ghosts' gids are narrow_gids): maps the narrow set's ghosts into the new ghost
// list, and builds plan.widened for the owned particles whose support FPM widened, on the
// particles within the widest retry's radius of one of them (mark_near), those
// particles first (FPM's sums do not depend on the order). Their rows, cond and flags replace
// the narrow plan's, which read an incomplete set. widened_owned_slot and widened_ghost_slot
// are npos for the particles the widened plan does not read.
int build_widened(ifpm_mpi_approx &a, RankPlan &plan, const std::vector<std::uint64_t> &narrow_gids,
                  const std::vector<std::size_t> &narrow_ghost_slot);

// The largest automatic support of this rank's owned particles: SUPPORT_FACTOR times the
// distance to the k-th nearest other particle of the local set (the union's, once halo_holds()
// said so), or the kernel's support where k particles coincide with it, as libifpm.
double largest_automatic_support(const ifpm_mpi_approx &a, const RankPlan &plan, LocalSearch &local,
                                 const AutomaticSupports &automatic);

// The first halo radius of IFPM: three mean spacings of the union's bounding box (over its
// axes of nonzero extent), so that a regular set's dim+1 nearest fit at once.
double first_ifpm_radius(const ifpm_mpi_approx &a, std::size_t n, const double *x, unsigned long long total);

// init.cpp
// Forgets approx's plan and keeps the approximator, with that plan's memory, as the spare to
// build in next, unless there is one already. Cannot fail.
void keep_spare(std::unique_ptr<ifpm_approx, ApproxDeleter> &spare,
                std::unique_ptr<ifpm_approx, ApproxDeleter> &approx);

// A libifpm plan of the first `rows` particles of the set (x, volume), with its rows' cond
// and flags; status, with the rank in the message.
// Built in `spare` if it holds an approximator (it is then taken), else in a new one; approx
// receives it, on failure too (keep_spare() gives it back).
int build_approx(const ifpm_mpi_approx &a, const std::vector<double> &x, const std::vector<double> &volume,
                 std::size_t rows, std::unique_ptr<ifpm_approx, ApproxDeleter> &spare,
                 std::unique_ptr<ifpm_approx, ApproxDeleter> &approx, std::vector<double> &cond,
                 std::vector<unsigned> &flags);

// Collective init body; on success a.plan is the new plan.
int init_plan(ifpm_mpi_approx &a, std::size_t n_local, const double *x, const double *volumes);

// apply.cpp
// Owned rows (width values each, in owned order) back to the callers, in their order.
void return_to_callers(const ifpm_mpi_approx &a, const std::vector<double> &owned_rows, int width,
                       std::vector<double> &caller_rows);

// Applies the plan to k fields, particle-major (f[i*k + c]): one exchange of k values per
// particle each way, then libifpm's apply_many (bit-equal to k applies) on the local set.
// k_may_differ: k is the caller's, to be checked the same on every rank.
int apply_plan(const ifpm_mpi_approx &a, const char *fn, std::size_t k, bool k_may_differ, const double *f,
               double *value, double *grad);

}  // namespace ifpm_mpi

#endif
