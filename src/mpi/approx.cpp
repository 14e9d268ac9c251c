// Distributed approximators on libifpm's public API: balance the particles (decomposition.cpp),
// give each rank the ghosts its stencils reach, build one libifpm plan per rank with
// ifpm_approx_init_targets(), and move fields and results between the caller's split and the
// owners by point-to-point messages between the ranks that share items. doc/distributed.md
// explains the halos and the ties.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <new>
#include <numeric>
#include <utility>
#include <vector>

#include <ifpm/ifpm.h>
#include <ifpm/ifpm_mpi.h>

#include "approx/ifpm_reach.hpp"
#include "approx/support_repair.hpp"
#include "neighbours/search.hpp"
#include "decomposition.hpp"
#include "status.hpp"

using ifpm_mpi::agree;
using ifpm_mpi::fail;

namespace {

// Who sends how many items to whom, in items; transfer() scales it to `width` values per item.
// senders and receivers: the other ranks this one receives from and sends to (nonzero counts).
struct Exchange {
  std::vector<int> send_counts, send_displs, recv_counts, recv_displs;
  std::vector<int> senders, receivers;
  std::size_t received = 0;
};

Exchange make_exchange(MPI_Comm comm, std::vector<int> send_counts) {
  Exchange e;
  const std::size_t size = send_counts.size();
  e.send_counts = std::move(send_counts);
  e.recv_counts.assign(size, 0);
  MPI_Alltoall(e.send_counts.data(), 1, MPI_INT, e.recv_counts.data(), 1, MPI_INT, comm);
  e.send_displs.assign(size, 0);
  e.recv_displs.assign(size, 0);
  for (std::size_t r = 1; r < size; ++r) {
    e.send_displs[r] = e.send_displs[r - 1] + e.send_counts[r - 1];
    e.recv_displs[r] = e.recv_displs[r - 1] + e.recv_counts[r - 1];
  }
  e.received = size ? static_cast<std::size_t>(e.recv_displs[size - 1] + e.recv_counts[size - 1]) : 0;
  int rank = 0;
  MPI_Comm_rank(comm, &rank);
  for (std::size_t r = 0; r < size; ++r) {
    if (static_cast<int>(r) == rank) continue;
    if (e.recv_counts[r] > 0) e.senders.push_back(static_cast<int>(r));
    if (e.send_counts[r] > 0) e.receivers.push_back(static_cast<int>(r));
  }
  return e;
}

template <class T>
MPI_Datatype mpi_type();
template <>
MPI_Datatype mpi_type<double>() {
  return MPI_DOUBLE;
}
template <>
MPI_Datatype mpi_type<std::uint64_t>() {
  return MPI_UINT64_T;
}

// Sends `width` values per item along e (backwards: the reverse direction, receivers send).
// Point to point with the ranks that share items only, a rank's own items copied: a halo
// touches a few neighbouring ranks, and MPI_Alltoallv (used before) costs O(P) per call
// whatever the counts (doc/distributed.md, the cost model).
template <class T>
void transfer(MPI_Comm comm, const Exchange &e, const T *send, T *recv, int width, bool backwards = false) {
  const std::vector<int> &send_counts = backwards ? e.recv_counts : e.send_counts;
  const std::vector<int> &send_displs = backwards ? e.recv_displs : e.send_displs;
  const std::vector<int> &recv_counts = backwards ? e.send_counts : e.recv_counts;
  const std::vector<int> &recv_displs = backwards ? e.send_displs : e.recv_displs;
  const std::vector<int> &from = backwards ? e.receivers : e.senders;
  const std::vector<int> &to = backwards ? e.senders : e.receivers;
  constexpr int tag = 0x1f9a;  // the approximator's communicator is its own (MPI_Comm_dup)
  std::vector<MPI_Request> requests;
  requests.reserve(from.size() + to.size());
  for (int r : from)
    MPI_Irecv(recv + static_cast<std::size_t>(recv_displs[r]) * width, recv_counts[r] * width, mpi_type<T>(),
              r, tag, comm, &requests.emplace_back());
  for (int r : to)
    MPI_Isend(send + static_cast<std::size_t>(send_displs[r]) * width, send_counts[r] * width, mpi_type<T>(),
              r, tag, comm, &requests.emplace_back());
  int rank = 0;
  MPI_Comm_rank(comm, &rank);
  std::copy(send + static_cast<std::size_t>(send_displs[rank]) * width,
            send + static_cast<std::size_t>(send_displs[rank] + send_counts[rank]) * width,
            recv + static_cast<std::size_t>(recv_displs[rank]) * width);
  MPI_Waitall(static_cast<int>(requests.size()), requests.data(), MPI_STATUSES_IGNORE);
}

struct ApproxDeleter {
  void operator()(ifpm_approx *a) const { ifpm_approx_free(a); }
};
struct KernelDeleter {
  void operator()(ifpm_kernel *k) const { ifpm_kernel_free(k); }
};

// Particles as one rank holds them: positions, volumes and indices in the union.
struct Points {
  std::vector<double> x, volume;
  std::vector<std::uint64_t> gid;
  std::size_t size() const { return gid.size(); }
};

// What init builds; swapped into the approximator only when every rank succeeded.
struct Plan {
  std::size_t n_local = 0;
  // Caller -> owners: the caller's indices in send order, and each received item's owned index.
  std::vector<std::size_t> caller_in_send_order;
  Exchange to_owners;
  std::vector<std::size_t> owned_of_received;
  Points owned;  // sorted by gid
  // Owners -> ghosts: owned indices in send order, and each received item's ghost index.
  std::vector<std::size_t> halo_sends;
  Exchange halo;
  std::vector<std::size_t> ghost_of_received;
  Points ghosts;  // sorted by gid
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

// Chebyshev distance from point p to box [lo, hi] (0 inside). Each coordinate gap is one
// correctly rounded subtraction, so a point whose true distance is below r(1 - 1e-6) is never
// computed above r.
double box_gap(const double *p, const double *lo, const double *hi, std::size_t dim) {
  double gap = 0;
  for (std::size_t d = 0; d < dim; ++d) gap = std::max({gap, lo[d] - p[d], p[d] - hi[d]});
  return gap;
}

// Chebyshev distance between the boxes [lo, hi] and [other_lo, other_hi] (0 if they meet);
// an empty box (lo = +inf, hi = -inf) is infinitely far.
double boxes_gap(const double *lo, const double *hi, const double *other_lo, const double *other_hi,
                 std::size_t dim) {
  double gap = 0;
  for (std::size_t d = 0; d < dim; ++d) gap = std::max({gap, other_lo[d] - hi[d], lo[d] - other_hi[d]});
  return gap;
}

}  // namespace

// Apply's arrays, kept from call to call: fresh ones of a few MB each call cost more in page
// faults (glibc returns them to the system on free) than the apply itself (measured: 20000
// particles, k = 3 fields, 17 ms a call instead of 1.5 ms).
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
// has succeeded. Fresh approximators made a 10^6-particle FPM init 1.25-1.8x slower (faults
// of a 530 MB plan). One spare per plan role keeps the memory at one plan's worth per role.
struct SpareApproximators {
  std::unique_ptr<ifpm_approx, ApproxDeleter> local, widened;
};

// Init's temporary arrays, kept from init to init for the same reason as the spares: glibc
// gives arrays of several MB back to the system on free, and a fresh one faults its pages in
// again (27 600 minor faults per init of 10^6 particles on one rank, about 0.3 s, before they
// were kept). Every user sizes and fills them afresh.
struct InitScratch {
  std::vector<double> send_x, send_v, recv_x, recv_v, local_x, local_volume, widened_x, widened_volume, cond;
  std::vector<std::uint64_t> send_g, recv_g, gid;
  std::vector<std::size_t> by_gid, ghost_slot;
  std::vector<unsigned> flags;
  std::vector<char> near, candidate_near;
  std::vector<double> centers_x;
  std::vector<std::size_t> candidates;
};

struct ifpm_mpi_approx {
  MPI_Comm comm = MPI_COMM_NULL;
  int rank = 0, size = 1;
  const ifpm_approx_type *type = nullptr;
  std::size_t dim = 0;
  std::unique_ptr<ifpm_kernel, KernelDeleter> kernel;
  std::vector<std::pair<ifpm_param, double>> params;  // in the order set, STRICT excluded
  bool strict = false;
  AutomaticSupports automatic;
  bool initialised = false;
  Plan plan;
  // The plan before it (its arrays' memory) and its libifpm approximators, cleared: the next
  // init builds in them. Init's arrays likewise.
  Plan spare_plan;
  SpareApproximators spares;
  InitScratch scratch;
  // Calls on one approximator are collective, so never concurrent: apply may reuse these.
  mutable ApplyBuffers buffers;
};

namespace {

constexpr unsigned not_full_order = IFPM_FLAG_ILL_CONDITIONED | IFPM_FLAG_REDUCED_ORDER | IFPM_FLAG_ISOLATED;

// The rows of a kernel method's narrow plan that may have read beyond the support: the ones
// FPM's repair widened, and the degenerate ones, whose retries may have failed on the narrow
// set for want of the ghosts beyond it (a particle alone near a rank border: ISOLATED on the
// narrow set, widened on the union). Both are built again on the wide halo; a row that was
// never retried reads the same particles either way.
bool reads_beyond_support(unsigned flags) {
  return (flags & (IFPM_FLAG_SUPPORT_WIDENED | not_full_order)) != 0;
}

bool is_ifpm(const ifpm_mpi_approx &a) {
  return a.type == ifpm_approx_ifpm;
}

// by_gid: the indices of gid in increasing gid order. Received items usually arrive in that
// order already (a rank's own particles, or one sender's, keep their order), and the check
// costs a pass where the sort of 10^6 sorted items took ~40 ms.
void order_by_gid(const std::vector<std::uint64_t> &gid, std::vector<std::size_t> &by_gid) {
  by_gid.resize(gid.size());
  std::iota(by_gid.begin(), by_gid.end(), 0);
  if (!std::is_sorted(gid.begin(), gid.end()))
    std::sort(by_gid.begin(), by_gid.end(), [&](std::size_t p, std::size_t q) { return gid[p] < gid[q]; });
}

// Moves every particle to its owner; fills plan's caller -> owner maps and plan.owned.
void distribute(ifpm_mpi_approx &a, Plan &plan, const double *x, const double *volumes,
                const std::vector<std::uint64_t> &gid) {
  InitScratch &s = a.scratch;
  const std::size_t n = plan.n_local, dim = a.dim;
  const std::vector<int> owner = ifpm_mpi::bisection_owners(a.comm, dim, n, x, gid.data());
  std::vector<int> counts(a.size, 0);
  for (int r : owner) ++counts[r];
  plan.caller_in_send_order.resize(n);
  std::vector<int> next(a.size, 0);
  for (int r = 1; r < a.size; ++r) next[r] = next[r - 1] + counts[r - 1];
  for (std::size_t i = 0; i < n; ++i) plan.caller_in_send_order[next[owner[i]]++] = i;
  plan.to_owners = make_exchange(a.comm, counts);

  std::vector<double> &send_x = s.send_x, &send_v = s.send_v, &recv_x = s.recv_x, &recv_v = s.recv_v;
  std::vector<std::uint64_t> &send_g = s.send_g, &recv_g = s.recv_g;
  send_x.resize(n * dim);
  send_v.resize(n);
  send_g.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    const std::size_t i = plan.caller_in_send_order[k];
    std::copy(x + i * dim, x + (i + 1) * dim, &send_x[k * dim]);
    send_v[k] = volumes ? volumes[i] : 1.0;
    send_g[k] = gid[i];
  }
  const std::size_t received = plan.to_owners.received;
  recv_x.resize(received * dim);
  recv_v.resize(received);
  recv_g.resize(received);
  transfer(a.comm, plan.to_owners, send_x.data(), recv_x.data(), static_cast<int>(dim));
  transfer(a.comm, plan.to_owners, send_v.data(), recv_v.data(), 1);
  transfer(a.comm, plan.to_owners, send_g.data(), recv_g.data(), 1);

  std::vector<std::size_t> &by_gid = s.by_gid;
  order_by_gid(recv_g, by_gid);
  plan.owned_of_received.resize(received);
  plan.owned.x.resize(received * dim);
  plan.owned.volume.resize(received);
  plan.owned.gid.resize(received);
  for (std::size_t o = 0; o < received; ++o) {
    const std::size_t j = by_gid[o];
    plan.owned_of_received[j] = o;
    std::copy(&recv_x[j * dim], &recv_x[(j + 1) * dim], &plan.owned.x[o * dim]);
    plan.owned.volume[o] = recv_v[j];
    plan.owned.gid[o] = recv_g[j];
  }
}

// near[i] = 1 for the points i < n (point(i): dim coordinates) within `radius` of one of the m
// centers (point-major), else 0. The centers are binned in cells of side radius over the box of
// points and centers, and each point is tested against those of the 3^dim cells around its own.
// A box too large for the cells (far outliers) marks every point, which is also exact for what
// it is used for (a superset of what a row reads).
template <class PointOf>
void mark_near(std::size_t n, PointOf point, const double *centers, std::size_t m, std::size_t dim,
               double radius, std::vector<char> &near) {
  near.assign(n, 0);
  if (n == 0 || m == 0) return;
  double lo[3], hi[3];
  std::size_t cells[3] = {1, 1, 1}, total = 1;
  for (std::size_t d = 0; d < dim; ++d) lo[d] = hi[d] = centers[d];
  auto extend = [&](const double *p) {
    for (std::size_t d = 0; d < dim; ++d) lo[d] = std::min(lo[d], p[d]), hi[d] = std::max(hi[d], p[d]);
  };
  for (std::size_t i = 0; i < n; ++i) extend(point(i));
  for (std::size_t c = 0; c < m; ++c) extend(&centers[c * dim]);
  for (std::size_t d = 0; d < dim; ++d) {
    const double extent = (hi[d] - lo[d]) / radius;
    if (!(extent < 4.0 * static_cast<double>(n + m) + 16)) {
      std::fill(near.begin(), near.end(), 1);
      return;
    }
    cells[d] = static_cast<std::size_t>(extent) + 1;
    total *= cells[d];
    if (total > 4 * (n + m) + 16) {
      std::fill(near.begin(), near.end(), 1);
      return;
    }
  }
  auto cell_of = [&](const double *p, std::size_t d) {
    return std::min(cells[d] - 1, static_cast<std::size_t>((p[d] - lo[d]) / radius));
  };
  auto index_of = [&](const std::size_t *c) {
    std::size_t index = 0;
    for (std::size_t d = dim; d-- > 0;) index = index * cells[d] + c[d];
    return index;
  };
  // The centers of each cell, in compressed rows.
  std::vector<std::size_t> first(total + 1, 0), members(m), cell(m);
  for (std::size_t c = 0; c < m; ++c) {
    std::size_t at[3] = {0, 0, 0};
    for (std::size_t d = 0; d < dim; ++d) at[d] = cell_of(&centers[c * dim], d);
    cell[c] = index_of(at);
    ++first[cell[c] + 1];
  }
  for (std::size_t c = 0; c < total; ++c) first[c + 1] += first[c];
  std::vector<std::size_t> next(first.begin(), first.end() - 1);
  for (std::size_t c = 0; c < m; ++c) members[next[cell[c]]++] = c;
  const double reach2 = radius * radius * (1 + 1e-9);  // rounding of the distances: keep more
  for (std::size_t i = 0; i < n; ++i) {
    const double *p = point(i);
    std::size_t from[3] = {0, 0, 0}, to[3] = {0, 0, 0};
    for (std::size_t d = 0; d < dim; ++d) {
      const std::size_t c = cell_of(p, d);
      from[d] = c > 0 ? c - 1 : 0;
      to[d] = std::min(cells[d] - 1, c + 1);
    }
    std::size_t at[3] = {from[0], from[1], from[2]};
    for (bool more = true; more && !near[i];) {
      const std::size_t k = index_of(at);
      for (std::size_t e = first[k]; e < first[k + 1] && !near[i]; ++e) {
        const double *q = &centers[members[e] * dim];
        double dist2 = 0;
        for (std::size_t d = 0; d < dim; ++d) dist2 += (p[d] - q[d]) * (p[d] - q[d]);
        near[i] = dist2 <= reach2;
      }
      more = false;  // the next cell of the 3^dim block, odometer order
      for (std::size_t d = 0; d < dim && !more; ++d) {
        if (at[d] < to[d]) {
          ++at[d];
          more = true;
        } else {
          at[d] = from[d];
        }
      }
    }
  }
}

// Sends every owned particle within Chebyshev distance radius of another rank's owned box to
// that rank, and (wide_radius > 0) every owned particle within wide_radius of one of that
// rank's plan.widened_owned (whose rows may read that far: reads_beyond_support()); fills
// plan's halo maps and plan.ghosts, and plan.halo_radius with the widest of the two.
void exchange_halo(ifpm_mpi_approx &a, Plan &plan, double radius, double wide_radius = 0) {
  InitScratch &s = a.scratch;
  const std::size_t dim = a.dim, n_owned = plan.owned.size();
  std::vector<double> box(2 * dim, 0.0), boxes(2 * dim * a.size);
  for (std::size_t d = 0; d < dim; ++d) {
    box[d] = std::numeric_limits<double>::infinity();
    box[dim + d] = -std::numeric_limits<double>::infinity();
  }
  for (std::size_t o = 0; o < n_owned; ++o)
    for (std::size_t d = 0; d < dim; ++d) {
      box[d] = std::min(box[d], plan.owned.x[o * dim + d]);
      box[dim + d] = std::max(box[dim + d], plan.owned.x[o * dim + d]);
    }
  MPI_Allgather(box.data(), static_cast<int>(2 * dim), MPI_DOUBLE, boxes.data(), static_cast<int>(2 * dim),
                MPI_DOUBLE, a.comm);
  auto near_box = [&](int q, double r) {  // q owns something, its box within r of this one's
    const double *lo = &boxes[2 * dim * q], *hi = lo + dim;
    return lo[0] <= hi[0] && boxes_gap(box.data(), box.data() + dim, lo, hi, dim) <= r;
  };

  // The widened particles' positions, to the ranks whose box is within wide_radius of this
  // one's (only they can own a particle that close to them).
  Exchange centers;
  std::vector<double> &centers_x = s.centers_x;
  if (wide_radius > 0) {
    std::vector<double> mine;
    for (std::size_t o : plan.widened_owned)
      mine.insert(mine.end(), &plan.owned.x[o * dim], &plan.owned.x[(o + 1) * dim]);
    std::vector<int> counts(a.size, 0);
    std::vector<double> send;
    for (int q = 0; q < a.size; ++q)
      if (q != a.rank && near_box(q, wide_radius)) {
        counts[q] = static_cast<int>(mine.size() / dim);
        send.insert(send.end(), mine.begin(), mine.end());
      }
    centers = make_exchange(a.comm, counts);
    centers_x.resize(centers.received * dim);
    transfer(a.comm, centers, send.data(), centers_x.data(), static_cast<int>(dim));
  }

  std::vector<int> counts(a.size, 0);
  std::vector<char> &near = s.near;
  plan.halo_sends.clear();
  for (int q = 0; q < a.size; ++q) {
    if (q == a.rank) continue;
    const int widened_of_q = wide_radius > 0 ? centers.recv_counts[q] : 0;
    // Only the ranks whose box is within radius of this rank's box, or which sent widened
    // particles: the particle loop runs for the few neighbours, not all P ranks (O(n P) per
    // init otherwise). Exact: each particle lies in this box, so its rounded gap to q's box is
    // at least the boxes' rounded gap.
    const bool narrow = near_box(q, radius);
    if (!narrow && widened_of_q == 0) continue;
    const double *lo = &boxes[2 * dim * q], *hi = lo + dim;
    if (widened_of_q > 0) {
      // Only the particles within wide_radius of q's box can be that close to q's widened
      // particles (which lie in it): the cheap box test first, the distances for those alone.
      std::vector<std::size_t> &candidates = s.candidates;
      candidates.clear();
      for (std::size_t o = 0; o < n_owned; ++o)
        if (box_gap(&plan.owned.x[o * dim], lo, hi, dim) <= wide_radius) candidates.push_back(o);
      std::vector<char> &candidate_near = s.candidate_near;
      mark_near(
          candidates.size(), [&](std::size_t i) { return &plan.owned.x[candidates[i] * dim]; },
          &centers_x[static_cast<std::size_t>(centers.recv_displs[q]) * dim],
          static_cast<std::size_t>(widened_of_q), dim, wide_radius, candidate_near);
      near.assign(n_owned, 0);
      for (std::size_t i = 0; i < candidates.size(); ++i) near[candidates[i]] = candidate_near[i];
    }
    for (std::size_t o = 0; o < n_owned; ++o)
      if ((narrow && box_gap(&plan.owned.x[o * dim], lo, hi, dim) <= radius) ||
          (widened_of_q > 0 && near[o])) {
        plan.halo_sends.push_back(o);
        ++counts[q];
      }
  }
  plan.halo = make_exchange(a.comm, counts);
  const std::size_t sent = plan.halo_sends.size(), received = plan.halo.received;
  std::vector<double> &send_x = s.send_x, &send_v = s.send_v, &recv_x = s.recv_x, &recv_v = s.recv_v;
  std::vector<std::uint64_t> &send_g = s.send_g, &recv_g = s.recv_g;
  send_x.resize(sent * dim);
  send_v.resize(sent);
  send_g.resize(sent);
  recv_x.resize(received * dim);
  recv_v.resize(received);
  recv_g.resize(received);
  for (std::size_t k = 0; k < sent; ++k) {
    const std::size_t o = plan.halo_sends[k];
    std::copy(&plan.owned.x[o * dim], &plan.owned.x[(o + 1) * dim], &send_x[k * dim]);
    send_v[k] = plan.owned.volume[o];
    send_g[k] = plan.owned.gid[o];
  }
  transfer(a.comm, plan.halo, send_x.data(), recv_x.data(), static_cast<int>(dim));
  transfer(a.comm, plan.halo, send_v.data(), recv_v.data(), 1);
  transfer(a.comm, plan.halo, send_g.data(), recv_g.data(), 1);

  std::vector<std::size_t> &by_gid = s.by_gid;
  order_by_gid(recv_g, by_gid);
  plan.ghost_of_received.resize(received);
  plan.ghosts.x.resize(received * dim);
  plan.ghosts.volume.resize(received);
  plan.ghosts.gid.resize(received);
  for (std::size_t g = 0; g < received; ++g) {
    const std::size_t j = by_gid[g];
    plan.ghost_of_received[j] = g;
    std::copy(&recv_x[j * dim], &recv_x[(j + 1) * dim], &plan.ghosts.x[g * dim]);
    plan.ghosts.volume[g] = recv_v[j];
    plan.ghosts.gid[g] = recv_g[j];
  }
  plan.halo_radius = std::max(radius, wide_radius);
}

// Slots of the local particle set. Kernel methods: owned particles first, then the ghosts
// (ties do not matter to them), rows = owned. IFPM: owned and ghosts merged in union order, so
// that the tie ranks of its nearest-neighbour search are those of the union; the rows are the
// slots up to the last owned particle (the ghosts among them are computed and discarded).
void order_local_set(const ifpm_mpi_approx &a, Plan &plan, std::vector<double> &x,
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
bool halo_holds(const Plan &plan, LocalSearch &local, unsigned long long total, Needed needed) {
  if (plan.owned.size() == 0 || local.size() == total) return true;
  const ifpm::NeighbourSearch &search = local.search();
  const double r = plan.halo_radius * (1 - 1e-6);
  for (std::size_t o = 0; o < plan.owned.size(); ++o)
    if (!search.holds_within(static_cast<ifpm::index_t>(plan.owned_slot[o]), r, needed(o))) return false;
  return true;
}

bool all_ranks(MPI_Comm comm, bool mine) {
  int value = mine ? 1 : 0;
  MPI_Allreduce(MPI_IN_PLACE, &value, 1, MPI_INT, MPI_LAND, comm);
  return value != 0;
}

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

// Builds plan.local on the local set (x, volume); status, with the rank in the message.
int build_local(ifpm_mpi_approx &a, Plan &plan, const std::vector<double> &x,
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

// After exchange_halo() at the widest retry's radius, with plan.local built on the narrower
// halo (whose ghosts' gids are narrow_gids): maps the narrow set's ghosts into the new ghost
// list, and builds plan.widened for the owned particles whose support FPM widened, on the
// particles within the widest retry's radius of one of them (mark_near), those
// particles first (FPM's sums do not depend on the order). Their rows, cond and flags replace
// the narrow plan's, which read an incomplete set. widened_owned_slot and widened_ghost_slot
// are npos for the particles the widened plan does not read.
int build_widened(ifpm_mpi_approx &a, Plan &plan, const std::vector<std::uint64_t> &narrow_gids,
                  const std::vector<std::size_t> &narrow_ghost_slot) {
  const std::size_t dim = a.dim, n_owned = plan.owned.size(), n_ghosts = plan.ghosts.size();
  const std::size_t npos = static_cast<std::size_t>(-1);
  std::vector<std::size_t> &ghost_slot = a.scratch.ghost_slot;
  ghost_slot.assign(n_ghosts, npos);
  for (std::size_t g = 0, narrow = 0; g < n_ghosts && narrow < narrow_gids.size(); ++g)
    if (plan.ghosts.gid[g] == narrow_gids[narrow]) ghost_slot[g] = narrow_ghost_slot[narrow++];
  plan.ghost_slot.swap(ghost_slot);

  keep_spare(a.spares.widened, plan.widened);
  if (plan.widened_owned.empty()) return IFPM_SUCCESS;
  // The particles the widened rows can read: within the widest retry of one of them.
  std::vector<double> &centers = a.scratch.centers_x;
  centers.clear();
  for (std::size_t o : plan.widened_owned)
    centers.insert(centers.end(), &plan.owned.x[o * dim], &plan.owned.x[(o + 1) * dim]);
  std::vector<char> &near = a.scratch.near;
  mark_near(
      n_owned + n_ghosts,
      [&](std::size_t i) {
        return i < n_owned ? &plan.owned.x[i * dim] : &plan.ghosts.x[(i - n_owned) * dim];
      },
      centers.data(), plan.widened_owned.size(), dim, plan.halo_radius, near);
  plan.widened_owned_slot.assign(n_owned, npos);
  plan.widened_ghost_slot.assign(n_ghosts, npos);
  std::size_t slot = 0;
  for (std::size_t o : plan.widened_owned) plan.widened_owned_slot[o] = slot++;
  for (std::size_t o = 0; o < n_owned; ++o)
    if (near[o] && plan.widened_owned_slot[o] == npos) plan.widened_owned_slot[o] = slot++;
  for (std::size_t g = 0; g < n_ghosts; ++g)
    if (near[n_owned + g]) plan.widened_ghost_slot[g] = slot++;
  plan.widened_size = slot;
  std::vector<double> &x = a.scratch.widened_x, &volume = a.scratch.widened_volume;
  x.resize(plan.widened_size * dim);
  volume.resize(plan.widened_size);
  for (std::size_t o = 0; o < n_owned; ++o) {
    const std::size_t at = plan.widened_owned_slot[o];
    if (at == npos) continue;
    std::copy(&plan.owned.x[o * dim], &plan.owned.x[(o + 1) * dim], &x[at * dim]);
    volume[at] = plan.owned.volume[o];
  }
  for (std::size_t g = 0; g < n_ghosts; ++g) {
    const std::size_t at = plan.widened_ghost_slot[g];
    if (at == npos) continue;
    std::copy(&plan.ghosts.x[g * dim], &plan.ghosts.x[(g + 1) * dim], &x[at * dim]);
    volume[at] = plan.ghosts.volume[g];
  }
  std::vector<double> &cond = a.scratch.cond;
  std::vector<unsigned> &flags = a.scratch.flags;
  if (int code =
          build_approx(a, x, volume, plan.widened_owned.size(), a.spares.widened, plan.widened, cond, flags))
    return code;
  for (std::size_t r = 0; r < plan.widened_owned.size(); ++r) {
    plan.owned_cond[plan.widened_owned[r]] = cond[r];
    plan.owned_flags[plan.widened_owned[r]] = flags[r];
  }
  return IFPM_SUCCESS;
}

// The largest automatic support of this rank's owned particles: SUPPORT_FACTOR times the
// distance to the k-th nearest other particle of the local set (the union's, once halo_holds()
// said so), or the kernel's support where k particles coincide with it, as libifpm.
double largest_automatic_support(const ifpm_mpi_approx &a, const Plan &plan, LocalSearch &local,
                                 const AutomaticSupports &automatic) {
  if (plan.owned.size() == 0) return 0;
  const std::size_t k = automatic.neighbours;
  const ifpm::NeighbourSearch &search = local.search();
  ifpm::IndexList index;
  std::vector<double> dist2;
  double largest = 0;
  for (std::size_t o = 0; o < plan.owned.size(); ++o) {
    // The k nearest others are local (halo_holds); 0 where k others coincide with the particle.
    search.nearest_of(static_cast<ifpm::index_t>(plan.owned_slot[o]), k, index, dist2);
    const double distance = std::sqrt(dist2[k - 1]);
    largest =
        std::max(largest, distance > 0 ? automatic.factor * distance : ifpm_kernel_support(a.kernel.get()));
  }
  return largest;
}

// The first halo radius of IFPM: three mean spacings of the union's bounding box (over its
// axes of nonzero extent), so that a regular set's dim+1 nearest fit at once.
double first_ifpm_radius(const ifpm_mpi_approx &a, std::size_t n, const double *x, unsigned long long total) {
  std::vector<double> lo(a.dim, std::numeric_limits<double>::infinity()),
      hi(a.dim, -std::numeric_limits<double>::infinity());
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t d = 0; d < a.dim; ++d) {
      lo[d] = std::min(lo[d], x[i * a.dim + d]);
      hi[d] = std::max(hi[d], x[i * a.dim + d]);
    }
  MPI_Allreduce(MPI_IN_PLACE, lo.data(), static_cast<int>(a.dim), MPI_DOUBLE, MPI_MIN, a.comm);
  MPI_Allreduce(MPI_IN_PLACE, hi.data(), static_cast<int>(a.dim), MPI_DOUBLE, MPI_MAX, a.comm);
  double volume = 1, axes = 0;
  for (std::size_t d = 0; d < a.dim; ++d)
    if (hi[d] > lo[d]) volume *= hi[d] - lo[d], ++axes;
  if (axes == 0) return 1.0;  // all particles coincide: any radius holds them all
  return 3 * std::pow(volume / static_cast<double>(total), 1 / axes);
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
  Plan plan = std::move(a.spare_plan);
  struct KeepSpares {
    ifpm_mpi_approx &a;
    Plan &plan;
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
    // its repair reach (approx/ifpm_reach.hpp, the numbers ifpm.cpp's search reads): grow the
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

// Owned rows (width values each, in owned order) back to the callers, in their order.
void return_to_callers(const ifpm_mpi_approx &a, const std::vector<double> &owned_rows, int width,
                       std::vector<double> &caller_rows) {
  const Plan &plan = a.plan;
  std::vector<double> &send = a.buffers.back_send, &recv = a.buffers.back_received;
  send.resize(plan.owned_of_received.size() * width);
  recv.resize(plan.n_local * width);
  for (std::size_t j = 0; j < plan.owned_of_received.size(); ++j)
    std::copy(&owned_rows[plan.owned_of_received[j] * width],
              &owned_rows[(plan.owned_of_received[j] + 1) * width], &send[j * width]);
  transfer(a.comm, plan.to_owners, send.data(), recv.data(), width, true);
  caller_rows.resize(plan.n_local * width);
  for (std::size_t s = 0; s < plan.n_local; ++s)
    std::copy(&recv[s * width], &recv[(s + 1) * width], &caller_rows[plan.caller_in_send_order[s] * width]);
}

// The largest count of items this rank sends or receives to or from one rank in an exchange.
int largest_count(const Exchange &e) {
  int most = 0;
  for (std::size_t r = 0; r < e.send_counts.size(); ++r)
    most = std::max({most, e.send_counts[r], e.recv_counts[r]});
  return most;
}

// Applies the plan to k fields, particle-major (f[i*k + c]): one exchange of k values per
// particle each way, then libifpm's apply_many (bit-equal to k applies) on the local set.
// k_may_differ: k is the caller's, to be checked the same on every rank.
int apply_plan(const ifpm_mpi_approx &a, const char *fn, std::size_t k, bool k_may_differ, const double *f,
               double *value, double *grad) {
  const Plan &plan = a.plan;
  const std::size_t dim = a.dim;
  int code = IFPM_SUCCESS;
  if (!a.initialised)
    code = fail(IFPM_ESTATE, "%s: rank %d: not initialised", fn, a.rank);
  else if (k == 0)
    code = fail(IFPM_EINVAL, "%s: rank %d: k is 0, at least one field is needed", fn, a.rank);
  else if (plan.n_local > 0 && f == nullptr)
    code = fail(IFPM_EINVAL, "%s: rank %d: f is NULL", fn, a.rank);
  else {
    // MPI counts are ints: k (dim + 1) doubles per particle must fit for the largest message.
    const std::size_t most =
        static_cast<std::size_t>(std::max(largest_count(plan.to_owners), largest_count(plan.halo)));
    const std::size_t int_max = static_cast<std::size_t>(std::numeric_limits<int>::max());
    if (k > int_max / (dim + 1) || most * k * (dim + 1) > int_max)
      code = fail(IFPM_EINVAL,
                  "%s: rank %d: k = %zu fields of %zu particles exceed an MPI message (2^31 - 1 values)", fn,
                  a.rank, k, most);
  }
  if (k_may_differ) {
    // k decides every message's size: a rank with another k would leave the exchanges unmatched.
    unsigned long long k_range[2] = {k, ~static_cast<unsigned long long>(k)};  // max k, ~min k
    MPI_Allreduce(MPI_IN_PLACE, k_range, 2, MPI_UNSIGNED_LONG_LONG, MPI_MAX, a.comm);
    if (code == IFPM_SUCCESS && k_range[0] != ~k_range[1])
      code = fail(IFPM_EINVAL, "%s: rank %d: k is %zu, while another rank passed %llu", fn, a.rank, k,
                  k_range[0] != k ? k_range[0] : ~k_range[1]);
  }
  for (std::size_t i = 0; code == IFPM_SUCCESS && i < plan.n_local * k; ++i)
    if (!std::isfinite(f[i]))
      // The flat index, as libifpm's ifpm_approx_apply_many() names it.
      code = fail(IFPM_EDOM, "%s: rank %d: f[%zu] is %s", fn, a.rank, i, std::isnan(f[i]) ? "NaN" : "Inf");
  if ((code = agree(a.comm, code)) != IFPM_SUCCESS) return code;

  // The caller's values to the owners, the owners' to the ghosts: k values per particle.
  const int fields = static_cast<int>(k);
  auto copy_fields = [k](const double *from, std::size_t i, double *to, std::size_t j) {
    std::copy(from + i * k, from + (i + 1) * k, to + j * k);
  };
  ApplyBuffers &buffers = a.buffers;
  std::vector<double> &send = buffers.send, &received = buffers.received, &owned_f = buffers.owned_f;
  send.resize(plan.n_local * k);
  received.resize(plan.to_owners.received * k);
  owned_f.resize(plan.owned.size() * k);
  for (std::size_t s = 0; s < plan.n_local; ++s) copy_fields(f, plan.caller_in_send_order[s], send.data(), s);
  transfer(a.comm, plan.to_owners, send.data(), received.data(), fields);
  for (std::size_t j = 0; j < plan.to_owners.received; ++j)
    copy_fields(received.data(), j, owned_f.data(), plan.owned_of_received[j]);
  send.resize(plan.halo_sends.size() * k);
  for (std::size_t s = 0; s < plan.halo_sends.size(); ++s)
    copy_fields(owned_f.data(), plan.halo_sends[s], send.data(), s);
  received.resize(plan.halo.received * k);
  transfer(a.comm, plan.halo, send.data(), received.data(), fields);
  const std::size_t npos = static_cast<std::size_t>(-1);
  std::vector<double> &local_f = buffers.local_f;
  local_f.resize(plan.local_size * k);
  for (std::size_t o = 0; o < plan.owned.size(); ++o)
    copy_fields(owned_f.data(), o, local_f.data(), plan.owned_slot[o]);
  for (std::size_t j = 0; j < plan.halo.received; ++j) {
    const std::size_t slot = plan.ghost_slot[plan.ghost_of_received[j]];
    if (slot != npos) copy_fields(received.data(), j, local_f.data(), slot);
  }

  std::vector<double> &row_value = buffers.row_value, &row_grad = buffers.row_grad;
  row_value.resize(plan.rows * k);
  row_grad.resize(plan.rows * k * dim);
  if (plan.local && ifpm_approx_apply_many(plan.local.get(), k, local_f.data(), row_value.data(),
                                           row_grad.data()) != IFPM_SUCCESS)
    code = fail(ifpm_last_errno(), "%s: rank %d: %s", fn, a.rank, ifpm_last_error());
  std::vector<double> &widened_value = buffers.widened_value, &widened_grad = buffers.widened_grad;
  if (code == IFPM_SUCCESS && plan.widened) {
    std::vector<double> &widened_f = buffers.widened_f;
    widened_f.resize(plan.widened_size * k);
    for (std::size_t o = 0; o < plan.owned.size(); ++o)
      if (plan.widened_owned_slot[o] != npos)
        copy_fields(owned_f.data(), o, widened_f.data(), plan.widened_owned_slot[o]);
    for (std::size_t j = 0; j < plan.halo.received; ++j) {
      const std::size_t slot = plan.widened_ghost_slot[plan.ghost_of_received[j]];
      if (slot != npos) copy_fields(received.data(), j, widened_f.data(), slot);
    }
    widened_value.resize(plan.widened_owned.size() * k);
    widened_grad.resize(plan.widened_owned.size() * k * dim);
    if (ifpm_approx_apply_many(plan.widened.get(), k, widened_f.data(), widened_value.data(),
                               widened_grad.data()) != IFPM_SUCCESS)
      code = fail(ifpm_last_errno(), "%s: rank %d: %s", fn, a.rank, ifpm_last_error());
  }
  if ((code = agree(a.comm, code)) != IFPM_SUCCESS) return code;
  if (plan.widened)  // the widened particles' rows, in place of the narrow plan's
    for (std::size_t r = 0; r < plan.widened_owned.size(); ++r) {
      const std::size_t row = plan.owned_slot[plan.widened_owned[r]];
      std::copy(&widened_value[r * k], &widened_value[(r + 1) * k], &row_value[row * k]);
      std::copy(&widened_grad[r * k * dim], &widened_grad[(r + 1) * k * dim], &row_grad[row * k * dim]);
    }

  // Per owned particle and field: the value, then its dim gradient components.
  const std::size_t width = k * (dim + 1);
  std::vector<double> &owned_rows = buffers.owned_rows, &caller_rows = buffers.caller_rows;
  owned_rows.resize(plan.owned.size() * width);
  for (std::size_t o = 0; o < plan.owned.size(); ++o)
    for (std::size_t c = 0; c < k; ++c) {
      const std::size_t row = plan.owned_slot[o] * k + c;
      owned_rows[o * width + c * (dim + 1)] = row_value[row];
      std::copy(&row_grad[row * dim], &row_grad[(row + 1) * dim], &owned_rows[o * width + c * (dim + 1) + 1]);
    }
  return_to_callers(a, owned_rows, static_cast<int>(width), caller_rows);
  for (std::size_t i = 0; i < plan.n_local; ++i)
    for (std::size_t c = 0; c < k; ++c) {
      const double *row = &caller_rows[i * width + c * (dim + 1)];
      if (value) value[i * k + c] = row[0];
      if (grad) std::copy(row + 1, row + 1 + dim, &grad[(i * k + c) * dim]);
    }
  return IFPM_SUCCESS;
}

// Runs body; an exception (out of memory) becomes a status on this rank. One raised inside a
// collective exchange leaves the other ranks waiting in it: doc/distributed.md.
template <class Body>
int guarded(const char *fn, Body &&body) noexcept {
  try {
    return body();
  } catch (const std::bad_alloc &) {
    return fail(IFPM_ENOMEM, "%s: out of memory", fn);
  } catch (...) {
    return fail(IFPM_EINVAL, "%s: internal error", fn);
  }
}

}  // namespace

// The header gives these their default visibility (IFPM_MPI_API).
#define IFPM_MPI_EXPORT extern "C"

IFPM_MPI_EXPORT ifpm_mpi_approx *ifpm_mpi_approx_alloc(MPI_Comm comm, const ifpm_approx_type *T, size_t dim,
                                                       const ifpm_kernel *k) {
  static const char *fn = "ifpm_mpi_approx_alloc";
  if (comm == MPI_COMM_NULL) {
    fail(IFPM_EINVAL, "%s: comm is MPI_COMM_NULL", fn);
    return nullptr;
  }
  ifpm_mpi_approx *result = nullptr;
  std::unique_ptr<ifpm_mpi_approx> a;
  int code = guarded(fn, [&]() -> int {
    a.reset(new ifpm_mpi_approx);
    MPI_Comm_rank(comm, &a->rank);
    MPI_Comm_size(comm, &a->size);
    // The same checks as libifpm's, by allocating one of its approximators.
    std::unique_ptr<ifpm_approx, ApproxDeleter> probe(ifpm_approx_alloc(T, dim, k));
    if (!probe) return fail(ifpm_last_errno(), "%s: rank %d: %s", fn, a->rank, ifpm_last_error());
    a->type = T;
    a->dim = dim;
    double neighbours = 0;
    ifpm_approx_get_param(probe.get(), IFPM_PARAM_SUPPORT_NEIGHBOURS, &neighbours);
    ifpm_approx_get_param(probe.get(), IFPM_PARAM_SUPPORT_FACTOR, &a->automatic.factor);
    a->automatic.neighbours = static_cast<std::size_t>(neighbours);
    if (k) {
      a->kernel.reset(ifpm_kernel_alloc(ifpm_kernel_type_by_name(ifpm_kernel_name(k)), ifpm_kernel_dim(k),
                                        ifpm_kernel_h(k)));
      if (!a->kernel) return fail(ifpm_last_errno(), "%s: rank %d: %s", fn, a->rank, ifpm_last_error());
    }
    return IFPM_SUCCESS;
  });
  if (agree(comm, code) != IFPM_SUCCESS) return nullptr;
  MPI_Comm_dup(comm, &a->comm);
  result = a.release();
  return result;
}

IFPM_MPI_EXPORT void ifpm_mpi_approx_free(ifpm_mpi_approx *a) {
  if (!a) return;
  if (a->comm != MPI_COMM_NULL) MPI_Comm_free(&a->comm);
  delete a;
}

IFPM_MPI_EXPORT int ifpm_mpi_approx_set_param(ifpm_mpi_approx *a, ifpm_param key, double value) {
  static const char *fn = "ifpm_mpi_approx_set_param";
  if (!a) return fail(IFPM_EINVAL, "%s: a is NULL", fn);
  int code = guarded(fn, [&]() -> int {
    // libifpm checks key and value; STRICT is applied here, to the owned particles.
    std::unique_ptr<ifpm_approx, ApproxDeleter> probe(ifpm_approx_alloc(a->type, a->dim, a->kernel.get()));
    if (!probe || ifpm_approx_set_param(probe.get(), key, value) != IFPM_SUCCESS)
      return fail(ifpm_last_errno(), "%s: rank %d: %s", fn, a->rank, ifpm_last_error());
    return IFPM_SUCCESS;
  });
  if ((code = agree(a->comm, code)) != IFPM_SUCCESS) return code;
  if (key == IFPM_PARAM_STRICT)
    a->strict = value != 0;
  else
    a->params.emplace_back(key, value);
  if (key == IFPM_PARAM_SUPPORT_NEIGHBOURS) a->automatic.neighbours = static_cast<std::size_t>(value);
  if (key == IFPM_PARAM_SUPPORT_FACTOR) a->automatic.factor = value;
  return IFPM_SUCCESS;
}

IFPM_MPI_EXPORT int ifpm_mpi_approx_init(ifpm_mpi_approx *a, size_t n_local, const double *x,
                                         const double *volumes) {
  static const char *fn = "ifpm_mpi_approx_init";
  if (!a) return fail(IFPM_EINVAL, "%s: a is NULL", fn);
  return guarded(fn, [&] { return init_plan(*a, n_local, x, volumes); });
}

IFPM_MPI_EXPORT int ifpm_mpi_approx_apply(const ifpm_mpi_approx *a, const double *f, double *value,
                                          double *grad) {
  static const char *fn = "ifpm_mpi_approx_apply";
  if (!a) return fail(IFPM_EINVAL, "%s: a is NULL", fn);
  return guarded(fn, [&] { return apply_plan(*a, fn, 1, false, f, value, grad); });
}

IFPM_MPI_EXPORT int ifpm_mpi_approx_apply_many(const ifpm_mpi_approx *a, size_t k, const double *f,
                                               double *value, double *grad) {
  static const char *fn = "ifpm_mpi_approx_apply_many";
  if (!a) return fail(IFPM_EINVAL, "%s: a is NULL", fn);
  return guarded(fn, [&] { return apply_plan(*a, fn, k, true, f, value, grad); });
}

IFPM_MPI_EXPORT int ifpm_mpi_approx_diagnostics(const ifpm_mpi_approx *a, double *cond, unsigned *flags) {
  static const char *fn = "ifpm_mpi_approx_diagnostics";
  if (!a) return fail(IFPM_EINVAL, "%s: a is NULL", fn);
  return guarded(fn, [&]() -> int {
    int code = a->initialised ? IFPM_SUCCESS : fail(IFPM_ESTATE, "%s: rank %d: not initialised", fn, a->rank);
    if ((code = agree(a->comm, code)) != IFPM_SUCCESS) return code;
    const Plan &plan = a->plan;
    std::vector<double> owned_rows(plan.owned.size() * 2), caller_rows;
    for (std::size_t o = 0; o < plan.owned.size(); ++o) {
      owned_rows[2 * o] = plan.owned_cond[o];
      owned_rows[2 * o + 1] = plan.owned_flags[o];  // small bit sets are exact as doubles
    }
    return_to_callers(*a, owned_rows, 2, caller_rows);
    for (std::size_t i = 0; i < plan.n_local; ++i) {
      if (cond) cond[i] = caller_rows[2 * i];
      if (flags) flags[i] = static_cast<unsigned>(caller_rows[2 * i + 1]);
    }
    return IFPM_SUCCESS;
  });
}

IFPM_MPI_EXPORT size_t ifpm_mpi_approx_local_size(const ifpm_mpi_approx *a) {
  return a && a->initialised ? a->plan.n_local : 0;
}

IFPM_MPI_EXPORT size_t ifpm_mpi_approx_owned(const ifpm_mpi_approx *a) {
  return a && a->initialised ? a->plan.owned.size() : 0;
}

IFPM_MPI_EXPORT size_t ifpm_mpi_approx_ghosts(const ifpm_mpi_approx *a) {
  return a && a->initialised ? a->plan.ghosts.size() : 0;
}

IFPM_MPI_EXPORT size_t ifpm_mpi_approx_halo_size(const ifpm_mpi_approx *a) {
  return a && a->initialised ? a->plan.halo_sends.size() : 0;
}

IFPM_MPI_EXPORT size_t ifpm_mpi_approx_apply_bytes(const ifpm_mpi_approx *a, size_t k) {
  if (!(a && a->initialised)) return 0;
  // Items this rank sends to, and receives from, other ranks between the callers and the owners
  // (the Alltoallv's own block stays in the process).
  const Exchange &e = a->plan.to_owners;
  std::size_t to_others = 0, from_others = 0;
  for (int r = 0; r < a->size; ++r)
    if (r != a->rank) to_others += e.send_counts[r], from_others += e.recv_counts[r];
  // f to the owners and to the ghosts (k values each), value and gradient back to the callers.
  const std::size_t values = k * (to_others + a->plan.halo_sends.size() + (a->dim + 1) * from_others);
  return values * sizeof(double);
}

IFPM_MPI_EXPORT ifpm_mpi_approx *ifpm_mpi_approx_alloc_fcomm(MPI_Fint comm, const ifpm_approx_type *T,
                                                             size_t dim, const ifpm_kernel *k) {
  const MPI_Comm c_comm = MPI_Comm_f2c(comm);
  // OpenMPI's MPI_Comm_f2c gives a null pointer, not MPI_COMM_NULL, for a handle it does not
  // know; MPI_Comm() is that null handle whichever type MPI_Comm is.
  if (c_comm == MPI_Comm()) {
    fail(IFPM_EINVAL, "ifpm_mpi_approx_alloc_fcomm: comm %d is not a Fortran communicator handle", (int)comm);
    return nullptr;
  }
  return ifpm_mpi_approx_alloc(c_comm, T, dim, k);
}

IFPM_MPI_EXPORT size_t ifpm_mpi_approx_dim(const ifpm_mpi_approx *a) {
  return a ? a->dim : 0;
}

IFPM_MPI_EXPORT int ifpm_mpi_approx_agree(const ifpm_mpi_approx *a, int code, const char *where,
                                          const char *reason) {
  if (!where) where = "ifpm_mpi_approx_agree";
  if (!a) return fail(IFPM_EINVAL, "%s: a is NULL", where);
  if (code != IFPM_SUCCESS)
    fail(code, "%s: rank %d: %s", where, a->rank, reason ? reason : ifpm_strerror(code));
  return agree(a->comm, code);
}
