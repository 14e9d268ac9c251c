// Recursive coordinate bisection rather than a space-filling-curve sample sort: it needs no
// quantisation of the coordinates (a curve's key must map them onto a fixed grid, which merges
// nearby points and depends on the bounding box), its cuts are axis-aligned planes, so each
// rank's region is a box and the halo test "inside another rank's box grown by the radius" is
// exact, and the median search is a fixed number of small MPI_Allreduce calls (8 histograms of
// the next key byte per level, all rank groups of a level at once, and a bisection over the few
// points that share the median's key) without moving any particle before the end.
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
    std::vector<std::uint64_t> key(n);
    for (std::size_t i = 0; i < n; ++i) key[i] = ordered_key(x[i * dim + axis[group_of[i]]]);

    // The cut (key, gid): left are the points with key < cut_key, or key == cut_key and
    // gid <= cut_gid. A group whose left half is empty (one point, two ranks) gets none.
    std::vector<unsigned long long> goal(wanted);
    for (std::size_t g = 0; g < g_count; ++g) goal[g] = std::max<unsigned long long>(goal[g], 1);

    // cut_key: the smallest key v of each group with count(key <= v) >= goal, a byte at a time
    // from the top: a 256-bin histogram of the next byte among the keys that share the bytes
    // found so far (8 passes over the points; it was 64 passes of one bit, 0.15 s of a
    // two-rank init at 10^6 particles per rank). below[g] counts the keys under the prefix.
    std::vector<std::uint64_t> cut_key(g_count, 0);
    std::vector<unsigned long long> below(g_count, 0), histogram(g_count * 256);
    for (int shift = 56; shift >= 0; shift -= 8) {
      std::fill(histogram.begin(), histogram.end(), 0);
      for (std::size_t i = 0; i < n; ++i) {
        const std::size_t g = group_of[i];
        // The bytes above `shift` agree with the prefix (the shift by 64 is avoided at the top).
        if (shift == 56 || (key[i] >> (shift + 8)) == (cut_key[g] >> (shift + 8)))
          ++histogram[g * 256 + ((key[i] >> shift) & 255)];
      }
      MPI_Allreduce(MPI_IN_PLACE, histogram.data(), static_cast<int>(histogram.size()),
                    MPI_UNSIGNED_LONG_LONG, MPI_SUM, comm);
      for (std::size_t g = 0; g < g_count; ++g) {
        std::uint64_t byte = 0;
        while (byte < 255 && below[g] + histogram[g * 256 + byte] < goal[g])
          below[g] += histogram[g * 256 + byte++];
        cut_key[g] |= byte << shift;
      }
    }
    // below[g] now counts the keys under cut_key: the points at the cut's key are the ones whose
    // gid decides, few in all (usually one), so their gids are bisected on their own.
    std::vector<std::size_t> at_cut;
    for (std::size_t i = 0; i < n; ++i)
      if (key[i] == cut_key[group_of[i]]) at_cut.push_back(i);
    for (std::size_t g = 0; g < g_count; ++g) goal[g] = std::max<unsigned long long>(goal[g] - below[g], 1);
    // The smallest gid v of each group with count(gid <= v among at_cut) >= goal, by bisection
    // over all 64-bit values, every group in the same MPI_Allreduce.
    std::vector<std::uint64_t> cut_gid(g_count, 0), high(g_count, std::numeric_limits<std::uint64_t>::max());
    std::vector<unsigned long long> counted(g_count);
    for (;;) {
      bool open = false;
      for (std::size_t g = 0; g < g_count; ++g) open |= cut_gid[g] < high[g];
      if (!open) break;
      std::fill(counted.begin(), counted.end(), 0);
      for (std::size_t i : at_cut) {
        const std::size_t g = group_of[i];
        if (gid[i] <= cut_gid[g] + (high[g] - cut_gid[g]) / 2) ++counted[g];
      }
      MPI_Allreduce(MPI_IN_PLACE, counted.data(), static_cast<int>(g_count), MPI_UNSIGNED_LONG_LONG, MPI_SUM,
                    comm);
      for (std::size_t g = 0; g < g_count; ++g) {
        if (cut_gid[g] == high[g]) continue;
        const std::uint64_t mid = cut_gid[g] + (high[g] - cut_gid[g]) / 2;
        if (counted[g] >= goal[g])
          high[g] = mid;
        else
          cut_gid[g] = mid + 1;
      }
    }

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

}  // namespace ifpm_mpi
