// nanoflann kd-tree behind NeighbourSearch, with result sets of our own: the radius one
// appends into the caller's vector (no allocation once it has grown), the k-nearest one
// skips the query particle and orders ties by index.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

#include <nanoflann.hpp>

#include "neighbours/search.hpp"

namespace ifpm {
namespace {

struct PointCloud {
  const double *points;
  std::size_t n;
  std::size_t dim;
  std::size_t kdtree_get_point_count() const { return n; }
  double kdtree_get_pt(std::size_t i, std::size_t d) const { return points[i * dim + d]; }
  template <class BBox>
  bool kdtree_get_bbox(BBox &) const { return false; }
};

// Collects every index with squared distance below radius2.
class WithinRadius {
 public:
  WithinRadius(double radius2, IndexList &out) : radius2_(radius2), out_(out) {}
  bool addPoint(double dist2, std::size_t index) {
    if (dist2 < radius2_) out_.push_back(static_cast<index_t>(index));
    return true;
  }
  double worstDist() const { return radius2_; }
  bool full() const { return true; }

 private:
  double radius2_;
  IndexList &out_;
};

// Counts the points other than `exclude` with squared distance below radius2, stopping (a
// false from addPoint ends nanoflann's search) once there are `goal`.
class CountWithin {
 public:
  CountWithin(double radius2, std::size_t exclude, std::size_t goal)
      : radius2_(radius2), exclude_(exclude), goal_(goal) {}
  bool addPoint(double dist2, std::size_t index) {
    if (dist2 < radius2_ && index != exclude_) ++count_;
    return count_ < goal_;
  }
  double worstDist() const { return radius2_; }
  bool full() const { return true; }
  bool reached() const { return count_ >= goal_; }

 private:
  double radius2_;
  std::size_t exclude_, goal_, count_ = 0;
};

// The next double above a squared distance: its bits plus one where it is finite and not
// negative (+0 included), as std::nextafter toward +Inf gives, without the libm call, which
// showed in IFPM's init profile.
double next_up(double x) {
  if (std::signbit(x) || !std::isfinite(x)) return std::nextafter(x, std::numeric_limits<double>::infinity());
  std::uint64_t bits;
  std::memcpy(&bits, &x, sizeof bits);
  ++bits;
  std::memcpy(&x, &bits, sizeof bits);
  return x;
}

// Keeps the k smallest (dist2, tie rank) pairs in lexicographic order, skipping `exclude`.
// worstDist() is just above the current k-th distance so that tree leaves still offer points
// at exactly that distance: a lower index among them must win the tie.
class NearestK {
 public:
  NearestK(std::size_t k, std::size_t exclude, const index_t *tie_rank,
           IndexList &index, std::vector<double> &dist2)
      : k_(k), exclude_(exclude), tie_rank_(tie_rank), index_(index), dist2_(dist2) {
    index_.clear();
    dist2_.clear();
  }
  bool addPoint(double dist2, std::size_t index) {
    if (index == exclude_) return true;
    const auto candidate = static_cast<index_t>(index);
    // Insertion in place, the k-th dropping out when full: k is a stencil's few points, where
    // vector::insert's memmove calls cost more than the shifts.
    std::size_t at = index_.size();
    if (at == k_) {
      if (!less(dist2, candidate, dist2_[at - 1], index_[at - 1])) return true;
      --at;
    } else {
      index_.push_back(candidate);
      dist2_.push_back(dist2);
    }
    for (; at > 0 && less(dist2, candidate, dist2_[at - 1], index_[at - 1]); --at) {
      index_[at] = index_[at - 1];
      dist2_[at] = dist2_[at - 1];
    }
    index_[at] = candidate;
    dist2_[at] = dist2;
    if (index_.size() == k_) worst_ = next_up(dist2_.back());
    return true;
  }
  double worstDist() const { return worst_; }
  bool full() const { return index_.size() == k_; }

 private:
  bool less(double da, index_t ia, double db, index_t ib) const {
    return da < db || (da == db && rank(ia) < rank(ib));
  }
  index_t rank(index_t i) const { return tie_rank_ ? tie_rank_[i] : i; }
  std::size_t k_, exclude_;
  const index_t *tie_rank_;
  double worst_ = std::numeric_limits<double>::max();
  IndexList &index_;
  std::vector<double> &dist2_;
};

template <int DIM>
class KdTreeSearch final : public NeighbourSearch {
  using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, PointCloud>,
                                                   PointCloud, DIM, std::size_t>;

 public:
  KdTreeSearch(const double *points, std::size_t n, const index_t *tie_rank)
      : cloud_{points, n, DIM}, tree_(DIM, cloud_, nanoflann::KDTreeSingleIndexAdaptorParams(16)),
        tie_rank_(tie_rank) {}

  void within(const double *query, double radius, IndexList &out) const override {
    out.clear();
    WithinRadius result(radius * radius, out);
    tree_.findNeighbors(result, query, nanoflann::SearchParams(0, 0.0, false));
    std::sort(out.begin(), out.end());  // the tree's visiting order is not part of the contract
  }

  void nearest(const double *query, std::size_t k, std::size_t exclude,
               IndexList &out_index, std::vector<double> &out_dist2) const override {
    NearestK result(k, exclude, tie_rank_, out_index, out_dist2);
    if (k > 0) tree_.findNeighbors(result, query, nanoflann::SearchParams(0, 0.0, false));
  }

  void nearest_of(index_t i, std::size_t k, IndexList &out_index,
                  std::vector<double> &out_dist2) const override {
    nearest(&cloud_.points[std::size_t{i} * DIM], k, i, out_index, out_dist2);
  }

  bool holds_within(index_t i, double radius, std::size_t goal) const override {
    if (goal == 0) return true;
    CountWithin result(radius * radius, i, goal);
    tree_.findNeighbors(result, &cloud_.points[std::size_t{i} * DIM], nanoflann::SearchParams(0, 0.0, false));
    return result.reached();
  }

 private:
  PointCloud cloud_;
  Tree tree_;
  const index_t *tie_rank_;
};

}  // namespace

std::unique_ptr<NeighbourSearch> make_neighbour_search(const double *points, std::size_t n,
                                                       std::size_t dim, const index_t *tie_rank) {
  switch (dim) {
    case 1: return make_line_search(points, n, tie_rank);
    case 2: return std::make_unique<KdTreeSearch<2>>(points, n, tie_rank);
    default: return std::make_unique<KdTreeSearch<3>>(points, n, tie_rank);
  }
}

}  // namespace ifpm
