// Laplacians of the pair form
//   lap u_i = sum_j w_ij (u_j - u_i),
// stored as a list of (neighbour, weight) pairs per row. Two builders:
//   brookshaw_laplacian  - SPH's (Brookshaw 1985), w_ij = -2 V_j (r_ij . grad W_ij) / |r_ij|^2
//                          (brookshaw.cpp);
//   positive_laplacian   - second-order positive stencils (positive_stencil.cpp), on the
//                          kernel's neighbours (SPH, FPM) or on the nearest particles (IFPM).
// Both have w_ij >= 0, so the operator has zero row sums and nonnegative off-diagonal entries:
// its eigenvalues have nonpositive real part (Gershgorin discs centred at -a_i of radius a_i,
// a_i = sum_j w_ij), and explicit Euler with D dt a_i <= 1 makes each new value a convex
// combination of old ones (no new extrema).
#ifndef IFPM_OPERATORS_PAIR_LAPLACIAN_HPP
#define IFPM_OPERATORS_PAIR_LAPLACIAN_HPP

#include <cstddef>
#include <vector>

#include <ifpm/ifpm_kernel.h>

#include "neighbours/search.hpp"

namespace ifpm {

// The points a Laplacian is built on: n sources (positions n*dim point-major, volumes n, both
// in the caller's order), of which the first `rows` get a row (owned particles first; every
// particle after a full init).
struct LaplacianPoints {
  const double *positions;
  const double *volumes;
  std::size_t n, rows, dim;
  // Each row's smoothing length (gather: row i's kernel is W(.; h_i)), or null: the kernel's h.
  const double *row_h = nullptr;
};

struct PairLaplacian {
  // row i's pairs are [offsets[i], offsets[i+1]) of neighbours (source indices) and weights
  std::vector<std::size_t> offsets{0};
  std::vector<index_t> neighbours;
  std::vector<double> weights;
  // positive_laplacian: 1 where the row meets the moments of every quadratic; empty for
  // Brookshaw's, which does not test them.
  std::vector<char> consistent;

  std::size_t rows() const { return offsets.size() - 1; }
  // lap: rows() values from the n values u. Rows are independent: any thread count gives the
  // same sums; fewer than 4096 rows stay on the calling thread.
  void apply(const double *u, double *lap, int threads) const;
};

// SPH's Brookshaw Laplacian over the kernel's neighbours (row i's support and gradient from
// W(.; h_i) when the points carry row lengths); coincident particles carry no difference and are
// left out, and so are neighbours at the edge of the support (weight 0).
PairLaplacian brookshaw_laplacian(const LaplacianPoints &points, const ifpm_kernel &kernel);

// Candidate pairs for IFPM's Laplacian (and the wider sets of positive_laplacian): the `count`
// nearest other particles at a positive distance, weighted (1 - r_j^2 / (1.1 r_count)^2)^2,
// which favours the closest as IFPM does; only for the rows with (*only)[i] if given.
// `search` is over the points' own positions.
PairLaplacian nearest_candidates(const LaplacianPoints &points, const NeighbourSearch &search,
                                 std::size_t count, const std::vector<bool> *only = nullptr);

// IFPM's positive-stencil candidates: the nearest_candidates at the count for points.dim,
// with `search` built here if null.
PairLaplacian ifpm_candidates(const LaplacianPoints &points, const NeighbourSearch *search);

// The positive stencil of every row, closest to the candidates' weights and exact for the
// Laplacian of every quadratic (positive_stencil.cpp). A row whose candidates admit none tries
// the 4 and then 16 times the per-dimension candidate count of nearest particles (from
// `search` over the points' positions; built here, once, if null and needed); `consistent`
// tells which rows found one. threads: as thread_count().
PairLaplacian positive_laplacian(const LaplacianPoints &points, const PairLaplacian &candidates,
                                 const NeighbourSearch *search, int threads);

}  // namespace ifpm

#endif
