// Recursive coordinate bisection rather than a space-filling-curve sample sort: it needs no
// quantisation of the coordinates (a curve's key must map them onto a fixed grid, which merges
// nearby points and depends on the bounding box), its cuts are axis-aligned planes, so each
// rank's region is a box and the halo test "inside another rank's box grown by the radius" is
// exact, and the median search is a fixed number of small MPI_Allreduce calls (at most 128 per
// level, all rank groups of a level at once) without moving any particle before the end.
#include "decomposition.hpp"

#include <algorithm>
#include <cstring>
#include <limits>
#include <utility>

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
    auto key_of = [&](std::size_t i) { return ordered_key(x[i * dim + axis[group_of[i]]]); };

    // The smallest value v of each group with count(value(i) <= v) >= goal, by bisection over
    // all 64-bit values (64 steps), every group in the same MPI_Allreduce.
    auto lower_bound = [&](auto value, auto counted, const std::vector<unsigned long long> &goal) {
      std::vector<std::uint64_t> low(g_count, 0), high(g_count, std::numeric_limits<std::uint64_t>::max());
      std::vector<unsigned long long> below(g_count);
      for (;;) {
        bool open = false;
        for (std::size_t g = 0; g < g_count; ++g) open |= low[g] < high[g];
        if (!open) return low;
        std::fill(below.begin(), below.end(), 0);
        for (std::size_t i = 0; i < n; ++i) {
          const std::size_t g = group_of[i];
          if (counted(i) && value(i) <= low[g] + (high[g] - low[g]) / 2) ++below[g];
        }
        MPI_Allreduce(MPI_IN_PLACE, below.data(), static_cast<int>(g_count), MPI_UNSIGNED_LONG_LONG, MPI_SUM,
                      comm);
        for (std::size_t g = 0; g < g_count; ++g) {
          if (low[g] == high[g]) continue;
          const std::uint64_t mid = low[g] + (high[g] - low[g]) / 2;
          if (below[g] >= goal[g])
            high[g] = mid;
          else
            low[g] = mid + 1;
        }
      }
    };
    // The cut (key, gid): left are the points with key < cut_key, or key == cut_key and
    // gid <= cut_gid. A group whose left half is empty (one point, two ranks) gets none.
    std::vector<unsigned long long> goal(wanted);
    for (std::size_t g = 0; g < g_count; ++g) goal[g] = std::max<unsigned long long>(goal[g], 1);
    const std::vector<std::uint64_t> cut_key = lower_bound(
        key_of, [](std::size_t) { return true; }, goal);
    std::vector<unsigned long long> strictly_below(g_count, 0);
    for (std::size_t i = 0; i < n; ++i)
      if (key_of(i) < cut_key[group_of[i]]) ++strictly_below[group_of[i]];
    MPI_Allreduce(MPI_IN_PLACE, strictly_below.data(), static_cast<int>(g_count), MPI_UNSIGNED_LONG_LONG,
                  MPI_SUM, comm);
    for (std::size_t g = 0; g < g_count; ++g)
      goal[g] = std::max<unsigned long long>(goal[g] - strictly_below[g], 1);
    const std::vector<std::uint64_t> cut_gid =
        lower_bound([&](std::size_t i) { return gid[i]; },
                    [&](std::size_t i) { return key_of(i) == cut_key[group_of[i]]; }, goal);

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
      const std::uint64_t key = key_of(i);
      const bool left = wanted[g] > 0 && (key < cut_key[g] || (key == cut_key[g] && gid[i] <= cut_gid[g]));
      group_of[i] = left ? left_of[g] : right_of[g];
    }
    groups = std::move(next);
  }

  std::vector<int> owner(n);
  for (std::size_t i = 0; i < n; ++i) owner[i] = groups[group_of[i]].first;
  return owner;
}

}  // namespace ifpm_mpi
