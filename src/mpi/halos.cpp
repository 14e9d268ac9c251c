// The halos of libifpm_mpi's approximators: which owned particles each other rank needs as
// ghosts (exchange_halo(), mark_near()), whether a halo holds every particle a stencil reads
// (largest_automatic_support(), first_ifpm_radius(); halo_holds() in approx_state.hpp), and the
// plan of FPM's widened supports on a wider halo (build_widened()).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <numeric>
#include <utility>
#include <vector>

#include "approx/support_repair.hpp"
#include "approx_state.hpp"

namespace ifpm_mpi {
namespace {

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

}  // namespace

// Sends every owned particle within Chebyshev distance radius of another rank's owned box to
// that rank, and (wide_radius > 0) every owned particle within wide_radius of one of that
// rank's plan.widened_owned (whose rows may read that far: reads_beyond_support()); fills
// plan's halo maps and plan.ghosts, and plan.halo_radius with the widest of the two.
void exchange_halo(ifpm_mpi_approx &a, RankPlan &plan, double radius, double wide_radius) {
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

// After exchange_halo() at the widest retry's radius, with plan.local built on the narrower
// halo (whose ghosts' gids are narrow_gids): maps the narrow set's ghosts into the new ghost
// list, and builds plan.widened for the owned particles whose support FPM widened, on the
// particles within the widest retry's radius of one of them (mark_near), those
// particles first (FPM's sums do not depend on the order). Their rows, cond and flags replace
// the narrow plan's, which read an incomplete set. widened_owned_slot and widened_ghost_slot
// are npos for the particles the widened plan does not read.
int build_widened(ifpm_mpi_approx &a, RankPlan &plan, const std::vector<std::uint64_t> &narrow_gids,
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
double largest_automatic_support(const ifpm_mpi_approx &a, const RankPlan &plan, LocalSearch &local,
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

}  // namespace ifpm_mpi
