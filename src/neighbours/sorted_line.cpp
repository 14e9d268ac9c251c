// The 1D neighbour search: the points sorted by coordinate, a binary search to the query and
// a walk outward. O(log n + m) per query like the kd-tree, but without its descent and
// pruning, which dominate 1D plans (nanoflann's tree took a third of IFPM's 1D init). Written
// here because in 1D a sorted array is the whole index; no library offers that as such.
// Results are the kd-tree's exactly: the same squared distances (x_j - q)^2, radius hits
// sorted by index, nearest points by (distance, tie rank).
#include <algorithm>
#include <numeric>

#include "neighbours/search.hpp"

namespace ifpm {
namespace {

class SortedLine final : public NeighbourSearch {
 public:
  SortedLine(const double *points, std::size_t n, const index_t *tie_rank)
      : tie_rank_(tie_rank), order_(n), slot_of_(n), x_(n) {
    std::iota(order_.begin(), order_.end(), index_t{0});
    const auto by_x = [points](index_t a, index_t b) { return points[a] < points[b]; };
    if (!std::is_sorted(order_.begin(), order_.end(), by_x)) std::sort(order_.begin(), order_.end(), by_x);
    for (std::size_t s = 0; s < n; ++s)
      x_[s] = points[order_[s]], slot_of_[order_[s]] = static_cast<index_t>(s);
  }

  void within(const double *query, double radius, IndexList &out) const override {
    out.clear();
    const double q = query[0], radius2 = radius * radius;
    // (x - q)^2 is monotone in x on each side of q, so each walk stops at its first miss.
    const std::size_t start = first_not_below(q);
    for (std::size_t s = start; s-- > 0 && squared(x_[s] - q) < radius2;) out.push_back(order_[s]);
    for (std::size_t s = start; s < x_.size() && squared(x_[s] - q) < radius2; ++s) out.push_back(order_[s]);
    std::sort(out.begin(), out.end());
  }

  void nearest(const double *query, std::size_t k, std::size_t exclude, IndexList &out_index,
               std::vector<double> &out_dist2) const override {
    const std::size_t start = first_not_below(query[0]);
    walk_outward(query[0], start, start, k, exclude, out_index, out_dist2);
  }

  void nearest_of(index_t i, std::size_t k, IndexList &out_index,
                  std::vector<double> &out_dist2) const override {
    const std::size_t slot = slot_of_[i];  // no binary search: i's place is known
    walk_outward(x_[slot], slot, slot + 1, k, i, out_index, out_dist2);
  }

  bool holds_within(index_t i, double radius, std::size_t goal) const override {
    const std::size_t slot = slot_of_[i];
    const double q = x_[slot], radius2 = radius * radius;
    std::size_t count = 0;  // as within(): each side's walk stops at its first miss
    for (std::size_t s = slot; s-- > 0 && count < goal && squared(x_[s] - q) < radius2;) ++count;
    for (std::size_t s = slot + 1; s < x_.size() && count < goal && squared(x_[s] - q) < radius2; ++s) ++count;
    return count >= goal;
  }

 private:
  // The k nearest of q by (distance, tie rank), other than `exclude`: merges the two sides
  // outward from slots left - 1 and right (every slot below left is <= q, every slot from
  // right on is >= q); past the k-th point it keeps taking points at exactly its distance, so
  // that the tie rank, not the walk, decides among them.
  void walk_outward(double q, std::size_t left, std::size_t right, std::size_t k, std::size_t exclude,
                    IndexList &out_index, std::vector<double> &out_dist2) const {
    out_index.clear();
    out_dist2.clear();
    if (k == 0) return;
    while (left > 0 || right < x_.size()) {
      const double to_left = left > 0 ? squared(x_[left - 1] - q) : 0;
      const double to_right = right < x_.size() ? squared(x_[right] - q) : 0;
      const bool take_left = right == x_.size() || (left > 0 && to_left <= to_right);
      const double dist2 = take_left ? to_left : to_right;
      if (out_index.size() >= k && dist2 > out_dist2.back()) break;
      const index_t j = take_left ? order_[--left] : order_[right++];
      if (j == exclude) continue;
      out_index.push_back(j);
      out_dist2.push_back(dist2);
    }
    // Distances come in nondecreasing order; order each run of equal ones by tie rank
    // (insertion sort: only ties are out of order).
    for (std::size_t a = 1; a < out_index.size(); ++a)
      for (std::size_t b = a;
           b > 0 && out_dist2[b - 1] == out_dist2[b] && rank(out_index[b]) < rank(out_index[b - 1]); --b)
        std::swap(out_index[b], out_index[b - 1]);
    if (out_index.size() > k) out_index.resize(k), out_dist2.resize(k);
  }

  static double squared(double d) { return d * d; }
  index_t rank(index_t j) const { return tie_rank_ ? tie_rank_[j] : j; }
  std::size_t first_not_below(double q) const {
    return static_cast<std::size_t>(std::lower_bound(x_.begin(), x_.end(), q) - x_.begin());
  }

  const index_t *tie_rank_;
  std::vector<index_t> order_;    // point indices by coordinate
  std::vector<index_t> slot_of_;  // each point's place in order_
  std::vector<double> x_;         // their coordinates
};

}  // namespace

std::unique_ptr<NeighbourSearch> make_line_search(const double *points, std::size_t n,
                                                  const index_t *tie_rank) {
  return std::make_unique<SortedLine>(points, n, tie_rank);
}

}  // namespace ifpm
