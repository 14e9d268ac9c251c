// The k nearest points from a cell grid's radius queries. IFPM asks every particle for its
// nearest set and its 12 (3D: 16) nearest candidates, and nanoflann's kd-tree answering them
// was a large share of IFPM's init (doc/benchmarks.md). On an even
// set a radius that holds the k nearest holds few more, and a grid finds them in one scan of
// a few cells; where it holds fewer than k, the radius doubles.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

#include "neighbours/search.hpp"

namespace ifpm {
namespace {

class GridNearest final : public NeighbourSearch {
 public:
  GridNearest(std::unique_ptr<GridSearch> grid, const double *points, std::size_t n, std::size_t dim,
              const index_t *tie_rank, double first_radius)
      : grid_(std::move(grid)), points_(points), n_(n), dim_(dim), tie_rank_(tie_rank), first_radius_(first_radius) {
    grid_->bounds(lo_, hi_);
  }

  void within(const double *query, double radius, IndexList &out) const override {
    grid_->within(query, radius, out);
  }

  void nearest(const double *query, std::size_t k, std::size_t exclude, IndexList &out_index,
               std::vector<double> &out_dist2) const override {
    out_index.clear();
    out_dist2.clear();
    const std::size_t others = n_ - (exclude < n_ ? 1 : 0);
    k = std::min(k, others);
    if (k == 0) return;
    // Twice the distance to the box's farthest corner holds every point. A query so far from
    // the points that it is not finite (no target of the library's) takes every point at once.
    double reach2 = 0;
    for (std::size_t d = 0; d < dim_; ++d) {
      const double far = std::max(std::fabs(query[d] - lo_[d]), std::fabs(query[d] - hi_[d]));
      reach2 += far * far;
    }
    const double everything = 2 * std::sqrt(reach2) + first_radius_;
    // Candidates per thread: the search is shared by init's threads.
    thread_local IndexList index;
    thread_local std::vector<double> dist2;
    std::size_t found = 0;
    if (std::isfinite(everything)) {
      for (double radius = first_radius_;; radius = std::min(2 * radius, everything)) {
        found = grid_->collect_within(query, radius, exclude, index, dist2);
        if (found >= k || radius >= everything) break;
      }
    }
    if (found < k) found = all_points(query, exclude, index, dist2);
    keep_nearest(k, index.data(), dist2.data(), found, out_index, out_dist2);
  }

  void nearest_of(index_t i, std::size_t k, IndexList &out_index,
                  std::vector<double> &out_dist2) const override {
    nearest(&points_[std::size_t{i} * dim_], k, i, out_index, out_dist2);
  }

 private:
  // Every point but `exclude`, with its squared distance summed as the grid's; returns their count.
  std::size_t all_points(const double *query, std::size_t exclude, IndexList &index,
                         std::vector<double> &dist2) const {
    index.resize(std::max(index.size(), n_));
    dist2.resize(index.size());
    std::size_t found = 0;
    for (std::size_t j = 0; j < n_; ++j) {
      if (j == exclude) continue;
      double d2 = 0;
      for (std::size_t d = 0; d < dim_; ++d) {
        const double r = points_[j * dim_ + d] - query[d];
        d2 += r * r;
      }
      index[found] = static_cast<index_t>(j);
      dist2[found++] = d2;
    }
    return found;
  }

  // The k least (distance, tie rank) of the `count` candidates, in that order (the kd-tree's
  // answer): by insertion as the kd-tree keeps them for the few nearest of a stencil, by a
  // partial sort for the long lists of IFPM's repairs (hundreds, where insertion is quadratic
  // and slowed a 2D set on a line down many times).
  void keep_nearest(std::size_t k, const index_t *index, const double *dist2, std::size_t count,
                    IndexList &out_index, std::vector<double> &out_dist2) const {
    if (k > insertion_up_to) return sort_nearest(k, index, dist2, count, out_index, out_dist2);
    out_index.resize(k);
    out_dist2.resize(k);
    index_t *best = out_index.data();
    double *best_dist2 = out_dist2.data();
    auto rank = [&](index_t j) { return tie_rank_ ? tie_rank_[j] : j; };
    auto less = [&](double da, index_t ia, double db, index_t ib) {
      return da < db || (da == db && rank(ia) < rank(ib));
    };
    std::size_t kept = 0;
    for (std::size_t c = 0; c < count; ++c) {
      std::size_t at = kept;
      if (kept == k) {
        if (!less(dist2[c], index[c], best_dist2[k - 1], best[k - 1])) continue;
        --at;
      } else {
        ++kept;
      }
      for (; at > 0 && less(dist2[c], index[c], best_dist2[at - 1], best[at - 1]); --at) {
        best[at] = best[at - 1];
        best_dist2[at] = best_dist2[at - 1];
      }
      best[at] = index[c];
      best_dist2[at] = dist2[c];
    }
  }

  void sort_nearest(std::size_t k, const index_t *index, const double *dist2, std::size_t count,
                    IndexList &out_index, std::vector<double> &out_dist2) const {
    struct Candidate {
      double dist2;
      index_t rank, index;
    };
    thread_local std::vector<Candidate> candidates;
    candidates.resize(count);
    for (std::size_t c = 0; c < count; ++c)
      candidates[c] = {dist2[c], tie_rank_ ? tie_rank_[index[c]] : index[c], index[c]};
    std::partial_sort(candidates.begin(), candidates.begin() + static_cast<std::ptrdiff_t>(k), candidates.end(),
                      [](const Candidate &a, const Candidate &b) {
                        return a.dist2 < b.dist2 || (a.dist2 == b.dist2 && a.rank < b.rank);
                      });
    out_index.resize(k);
    out_dist2.resize(k);
    for (std::size_t c = 0; c < k; ++c) out_index[c] = candidates[c].index, out_dist2[c] = candidates[c].dist2;
  }

  static constexpr std::size_t insertion_up_to = 32;
  std::unique_ptr<GridSearch> grid_;
  const double *points_;
  std::size_t n_, dim_;
  const index_t *tie_rank_;
  double first_radius_;
  double lo_[3] = {0, 0, 0}, hi_[3] = {0, 0, 0};
};

}  // namespace

std::unique_ptr<NeighbourSearch> make_grid_nearest_search(std::unique_ptr<GridSearch> grid, const double *points,
                                                          std::size_t n, std::size_t dim, const index_t *tie_rank,
                                                          double first_radius) {
  return std::make_unique<GridNearest>(std::move(grid), points, n, dim, tie_rank, first_radius);
}

}  // namespace ifpm
