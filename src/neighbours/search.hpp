// Neighbour search over a fixed set of points: all points within a radius, and the k nearest
// points other than a given one. Backed in 2D and 3D by nanoflann's kd-tree (O(n log n) build,
// O(log n + m) per query), which copes with clustered and degenerate sets where a cell list
// degrades, or by a cell grid where the set is even enough for one (O(n) build, O(m) per
// query), and in 1D by a sorted array (same costs, smaller constants). Ties in distance are
// broken by the lower index (or tie rank), so results never depend on the structure's layout.
#ifndef IFPM_NEIGHBOURS_SEARCH_HPP
#define IFPM_NEIGHBOURS_SEARCH_HPP

#include <cstddef>
#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

#include "core/index_list.hpp"  // index_t, IndexList

namespace ifpm {

// All points within a radius.
class RadiusSearch {
 public:
  virtual ~RadiusSearch() = default;

  // Indices j with |x_j - query| < radius, in an order fixed by the point set (replaces out).
  // Any radius is answered; a cell grid answers one wider than its cells by scanning more cells.
  virtual void within(const double *query, double radius, IndexList &out) const = 0;
};

// Radius queries and the k nearest points.
class NeighbourSearch : public RadiusSearch {
 public:
  // The k nearest points other than `exclude` (pass SIZE_MAX for none), ordered by
  // (distance, tie rank); fewer if the set is smaller. Replaces out_index and out_dist2.
  virtual void nearest(const double *query, std::size_t k, std::size_t exclude,
                       IndexList &out_index, std::vector<double> &out_dist2) const = 0;

  // nearest() at point i of the set, excluding i: the same answer, and a search that knows
  // where i is may skip finding it.
  virtual void nearest_of(index_t i, std::size_t k, IndexList &out_index,
                          std::vector<double> &out_dist2) const = 0;

  // Whether at least `goal` points other than i lie closer than `radius` to point i (squared
  // distances below radius^2, as within() compares them). libifpm_mpi's halo tests ask it of
  // every particle, with goals up to a repaired IFPM row's reach (thousands): the kd-tree and
  // the sorted line count and stop at the goal, where nearest_of() would order the whole list
  // (by insertion in the kd-tree, O(goal^2)). Others answer by nearest_of().
  virtual bool holds_within(index_t i, double radius, std::size_t goal) const {
    if (goal == 0) return true;
    IndexList index;
    std::vector<double> dist2;
    nearest_of(i, goal, index, dist2);
    return dist2.size() == goal && dist2.back() < radius * radius;
  }
};

// The points are n*dim doubles, point-major; they must outlive the returned search. Ties in
// nearest() go to the lower tie_rank[j] (the lower index j itself when tie_rank is null).
std::unique_ptr<NeighbourSearch> make_neighbour_search(const double *points, std::size_t n,
                                                       std::size_t dim,
                                                       const index_t *tie_rank = nullptr);

// The 1D search of make_neighbour_search (sorted_line.cpp): points sorted by coordinate.
std::unique_ptr<NeighbourSearch> make_line_search(const double *points, std::size_t n, const index_t *tie_rank);

// For radius queries of at most `radius` only: a cell grid when the points allow one (in 1D
// too: measured 7% fewer instructions for SPH than the sorted array's binary search), else
// the kd-tree or, in 1D, the sorted array.
std::unique_ptr<RadiusSearch> make_radius_search(const double *points, std::size_t n,
                                                    std::size_t dim, double radius);

// Radius queries on a cell grid, and the squared distances alone (the k-th neighbour's
// distance of automatic supports needs no index).
class GridSearch : public RadiusSearch {
 public:
  // |x_j - query|^2 of every point j other than `exclude` with |x_j - query| < radius, in an
  // order fixed by the point set (replaces out).
  virtual void squared_distances_within(const double *query, double radius, std::size_t exclude,
                                        std::vector<double> &out) const = 0;
  // The same points in index[0, count) with their squared distances in dist2[0, count)
  // (computed as the kd-tree computes them, coordinate by coordinate from 0: its bits); returns
  // count. The vectors are grown as needed and never shrunk: their sizes are capacities.
  virtual std::size_t collect_within(const double *query, double radius, std::size_t exclude,
                                     IndexList &index, std::vector<double> &dist2) const = 0;
  // The box of the points, for a radius that holds them all.
  virtual void bounds(double *lo, double *hi) const = 0;
};

// A cell grid of cells `cell` wide, or null where it would be crowded (a cell holding far more
// than the mean) or hold too many cells: a clustered or graded set then needs the kd-tree.
std::unique_ptr<GridSearch> make_cell_grid(const double *points, std::size_t n, std::size_t dim, double cell);

// The k nearest points by radius queries on `grid` (built on the same n points), each starting
// at first_radius and doubling until k points are within: the kd-tree's answers, bit for bit
// (the same squared distances, the same ties by tie_rank), in a fraction of its instructions
// where the grid is even (grid_nearest.cpp). Radius queries go to the grid.
std::unique_ptr<NeighbourSearch> make_grid_nearest_search(std::unique_ptr<GridSearch> grid, const double *points,
                                                          std::size_t n, std::size_t dim, const index_t *tie_rank,
                                                          double first_radius);

// For radius queries of radii between smallest and largest: the cell grid sized for the
// largest when they differ by at most 2x (a query then scans at most 2^dim times its own
// neighbourhood), else the kd-tree, whose O(log n + m) per query does not depend on the other
// queries' radii: with radii varying 100x across a graded set, a grid sized for the largest
// would scan 10^4 times the neighbours of the finest particles in 2D.
std::unique_ptr<RadiusSearch> make_variable_radius_search(const double *points, std::size_t n, std::size_t dim,
                                                          double smallest, double largest);

}  // namespace ifpm

#endif
