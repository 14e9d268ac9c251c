// The decomposition of the particles over the ranks: which rank owns each particle (recursive
// coordinate bisection, bisection_owners()), and moving every particle to its owner
// (distribute(), for the approximator's init).
//
// Recursive coordinate bisection rather than a space-filling-curve sample sort: it needs no
// quantisation of the coordinates (a curve's key must map them onto a fixed grid, which merges
// nearby points and depends on the bounding box), its cuts are axis-aligned planes, so each
// rank's region is a box and the halo test "inside another rank's box grown by the radius" is
// exact, and the median search is a fixed number of small MPI_Allreduce calls (16 histograms per
// level, of the median's coordinate and then of the gids of the points at it, all rank groups of
// a level at once) without moving any particle before the end.
#include "decomposition.hpp"

#include <algorithm>
#include <cstring>
#include <limits>
#include <numeric>
#include <utility>

#include "approx_state.hpp"

namespace ifpm_mpi {
namespace {

// A key whose unsigned order is the order of the doubles (for finite values; -0 < +0).
std::uint64_t ordered_key(double v) {
  std::uint64_t bits;
  std::memcpy(&bits, &v, sizeof bits);
  return (bits >> 63) ? ~bits : bits | (std::uint64_t{1} << 63);
}

struct Group {
  int first, end;  // ranks [first, end)
};

// For each group g (of goal.size()), the smallest value v among its items with
// count(value <= v) >= goal[g], found a byte at a time from the top: a 256-bin histogram of
// the next byte of the items that share the bytes found so far, summed over the ranks (8
// passes over the items and 8 MPI_Allreduce, where a bisection took 64 of each). below[g]
// returns count(value < v). A group
// with fewer than goal items gets all ones (the largest value) and keeps its items below.
template <class GroupOf, class ValueOf>
std::vector<std::uint64_t> smallest_reaching(MPI_Comm comm, std::size_t items, GroupOf group_of,
                                             ValueOf value_of, const std::vector<unsigned long long> &goal,
                                             std::vector<unsigned long long> &below) {
  const std::size_t g_count = goal.size();
  std::vector<std::uint64_t> found(g_count, 0);
  std::vector<unsigned long long> histogram(g_count * 256);
  below.assign(g_count, 0);
  for (int shift = 56; shift >= 0; shift -= 8) {
    std::fill(histogram.begin(), histogram.end(), 0);
    for (std::size_t i = 0; i < items; ++i) {
      const std::size_t g = group_of(i);
      const std::uint64_t v = value_of(i);
      // The bytes above `shift` agree with those found (none at the top: no shift by 64).
      if (shift == 56 || (v >> (shift + 8)) == (found[g] >> (shift + 8)))
        ++histogram[g * 256 + ((v >> shift) & 255)];
    }
    MPI_Allreduce(MPI_IN_PLACE, histogram.data(), static_cast<int>(histogram.size()), MPI_UNSIGNED_LONG_LONG,
                  MPI_SUM, comm);
    for (std::size_t g = 0; g < g_count; ++g) {
      std::uint64_t byte = 0;
      while (byte < 255 && below[g] + histogram[g * 256 + byte] < goal[g])
        below[g] += histogram[g * 256 + byte++];
      found[g] |= byte << shift;
    }
  }
  return found;
}

}  // namespace

std::vector<int> bisection_owners(MPI_Comm comm, std::size_t dim, std::size_t n, const double *x,
                                  const std::uint64_t *gid) {
  int size = 1;
  MPI_Comm_size(comm, &size);
  std::vector<Group> groups{{0, size}};
  std::vector<int> group_of(n, 0);  // index into groups

  for (;;) {
    const std::size_t g_count = groups.size();
    bool any_split = false;
    for (const Group &g : groups) any_split |= g.end - g.first > 1;
    if (!any_split) break;

    // Bounding boxes and counts of every group.
    std::vector<double> lo(g_count * dim, std::numeric_limits<double>::infinity());
    std::vector<double> hi(g_count * dim, -std::numeric_limits<double>::infinity());
    std::vector<unsigned long long> count(g_count, 0);
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t g = group_of[i];
      ++count[g];
      for (std::size_t d = 0; d < dim; ++d) {
        lo[g * dim + d] = std::min(lo[g * dim + d], x[i * dim + d]);
        hi[g * dim + d] = std::max(hi[g * dim + d], x[i * dim + d]);
      }
    }
    MPI_Allreduce(MPI_IN_PLACE, lo.data(), static_cast<int>(lo.size()), MPI_DOUBLE, MPI_MIN, comm);
    MPI_Allreduce(MPI_IN_PLACE, hi.data(), static_cast<int>(hi.size()), MPI_DOUBLE, MPI_MAX, comm);
    MPI_Allreduce(MPI_IN_PLACE, count.data(), static_cast<int>(g_count), MPI_UNSIGNED_LONG_LONG, MPI_SUM,
                  comm);

    std::vector<std::size_t> axis(g_count, 0);
    std::vector<unsigned long long> wanted(g_count, 0);  // points of the left half
    for (std::size_t g = 0; g < g_count; ++g) {
      for (std::size_t d = 1; d < dim; ++d)
        if (hi[g * dim + d] - lo[g * dim + d] > hi[g * dim + axis[g]] - lo[g * dim + axis[g]]) axis[g] = d;
      const int ranks = groups[g].end - groups[g].first;
      wanted[g] = ranks > 1 ? count[g] * static_cast<unsigned long long>(ranks / 2) / ranks : count[g];
    }
    std::vector<std::uint64_t> key(n);
    for (std::size_t i = 0; i < n; ++i) key[i] = ordered_key(x[i * dim + axis[group_of[i]]]);

    // The cut (key, gid): left are the points with key < cut_key, or key == cut_key and
    // gid <= cut_gid. A group whose left half is empty (one point, two ranks) gets none.
    std::vector<unsigned long long> goal(wanted);
    for (std::size_t g = 0; g < g_count; ++g) goal[g] = std::max<unsigned long long>(goal[g], 1);

    // cut_key, then among the points at it cut_gid (few in all, usually one point per group).
    std::vector<unsigned long long> below(g_count);
    const std::vector<std::uint64_t> cut_key = smallest_reaching(
        comm, n, [&](std::size_t i) { return group_of[i]; }, [&](std::size_t i) { return key[i]; }, goal,
        below);
    std::vector<std::size_t> at_cut;
    for (std::size_t i = 0; i < n; ++i)
      if (key[i] == cut_key[group_of[i]]) at_cut.push_back(i);
    for (std::size_t g = 0; g < g_count; ++g) goal[g] = std::max<unsigned long long>(goal[g] - below[g], 1);
    const std::vector<std::uint64_t> cut_gid = smallest_reaching(
        comm, at_cut.size(), [&](std::size_t j) { return group_of[at_cut[j]]; },
        [&](std::size_t j) { return gid[at_cut[j]]; }, goal, below);

    std::vector<Group> next;
    std::vector<std::size_t> left_of(g_count), right_of(g_count);
    for (std::size_t g = 0; g < g_count; ++g) {
      const Group group = groups[g];
      left_of[g] = right_of[g] = next.size();
      if (group.end - group.first == 1) {
        next.push_back(group);
        continue;
      }
      const int middle = group.first + (group.end - group.first) / 2;
      next.push_back({group.first, middle});
      right_of[g] = next.size();
      next.push_back({middle, group.end});
    }
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t g = group_of[i];
      const bool left =
          wanted[g] > 0 && (key[i] < cut_key[g] || (key[i] == cut_key[g] && gid[i] <= cut_gid[g]));
      group_of[i] = left ? left_of[g] : right_of[g];
    }
    groups = std::move(next);
  }

  std::vector<int> owner(n);
  for (std::size_t i = 0; i < n; ++i) owner[i] = groups[group_of[i]].first;
  return owner;
}

void order_by_gid(const std::vector<std::uint64_t> &gid, std::vector<std::size_t> &by_gid) {
  by_gid.resize(gid.size());
  std::iota(by_gid.begin(), by_gid.end(), 0);
  if (!std::is_sorted(gid.begin(), gid.end()))
    std::sort(by_gid.begin(), by_gid.end(), [&](std::size_t p, std::size_t q) { return gid[p] < gid[q]; });
}

void distribute(ifpm_mpi_approx &a, RankPlan &plan, const double *x, const double *volumes,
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

}  // namespace ifpm_mpi
