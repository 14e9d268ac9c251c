#include "boundary.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <utility>
#include <vector>

#include <nanoflann.hpp>

#include <ifpm/ifpm_scene.h>

#include "scene_error.hpp"

namespace ifpm::scene {
namespace {

// Keeps the second grid row (exactly one step from the face, up to rounding) out of the band.
constexpr double band_tolerance = 1e-9;

// The point of a set nearest to a query, ties to the lowest index, by nanoflann's kd-tree: the
// scene sits on libifpm's public API and does not reach into its searches.
class NearestPoint {
 public:
  NearestPoint(const double *points, std::size_t n, std::size_t dim)
      : cloud_{points, n, dim}, tree_(static_cast<int>(dim), cloud_, nanoflann::KDTreeSingleIndexAdaptorParams(16)) {
    tree_.buildIndex();
  }
  std::size_t nearest(const double *query) const {
    std::size_t index = 0;
    double distance2 = 0;
    nanoflann::KNNResultSet<double, std::size_t> best(1);
    best.init(&index, &distance2);
    tree_.findNeighbors(best, query, nanoflann::SearchParams());
    // Every point at that distance (nanoflann keeps those strictly within the radius given).
    std::vector<std::pair<std::size_t, double>> ties;
    tree_.radiusSearch(query, std::nextafter(distance2, std::numeric_limits<double>::infinity()), ties,
                       nanoflann::SearchParams());
    for (const auto &[candidate, candidate_distance2] : ties)
      if (candidate_distance2 == distance2 && candidate < index) index = candidate;
    return index;
  }

 private:
  struct Cloud {
    const double *points;
    std::size_t n, dim;
    std::size_t kdtree_get_point_count() const { return n; }
    double kdtree_get_pt(std::size_t i, std::size_t d) const { return points[i * dim + d]; }
    template <class Box>
    bool kdtree_get_bbox(Box &) const {
      return false;
    }
  };
  using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, Cloud>, Cloud, -1, std::size_t>;
  Cloud cloud_;
  Tree tree_;
};

}  // namespace

Regions classify(const Config &config, const ParticleLayout &layout) {
  const std::size_t dim = layout.dim;
  Regions regions;
  regions.region.assign(layout.n, IFPM_SCENE_REGION_INTERIOR);
  for (std::size_t i = 0; i < layout.n; ++i) {
    double steps_from_face = INFINITY;  // in units of the axis spacing
    for (std::size_t d = 0; d < dim; ++d) {
      const double x = layout.positions[i * dim + d];
      const double distance = std::min(x - config.lo[d], config.hi[d] - x);
      steps_from_face = std::min(steps_from_face, distance / layout.spacing[d]);
    }
    if (steps_from_face < 1 - band_tolerance) {
      regions.region[i] = IFPM_SCENE_REGION_BOUNDARY;
      regions.band.push_back(i);
    } else if (steps_from_face < 2 - band_tolerance) {
      regions.region[i] = IFPM_SCENE_REGION_NEXT_TO_BOUNDARY;
      regions.next_to_band.push_back(i);
    }
  }
  return regions;
}

BoundaryCondition::BoundaryCondition(const Config &config, const ParticleLayout &layout,
                                     const Regions &regions)
    : kind_(config.boundary), band_(regions.band), points_(layout.positions, layout.dim, regions.band) {
  if (kind_ == BoundaryKind::none || band_.empty()) return;
  const char *key = kind_ == BoundaryKind::dirichlet ? "boundary.dirichlet" : "boundary.neumann";
  value_ = std::make_unique<FieldExpression>(config.boundary_value, config.where(key), points_);
  if (kind_ != BoundaryKind::neumann) return;

  const std::size_t dim = layout.dim;
  std::vector<std::size_t> inside;
  std::vector<double> inside_positions;
  for (std::size_t i = 0; i < layout.n; ++i)
    if (regions.region[i] != IFPM_SCENE_REGION_BOUNDARY) {
      inside.push_back(i);
      inside_positions.insert(inside_positions.end(), &layout.positions[i * dim],
                              &layout.positions[i * dim] + dim);
    }
  if (inside.empty())
    throw SceneError(
        config.where("boundary.neumann") +
        ": every particle is within one spacing of a face; the condition needs particles inside");
  const NearestPoint search(inside_positions.data(), inside.size(), dim);
  for (std::size_t b : band_) {
    const double *xb = &layout.positions[b * dim];
    const std::size_t p = inside[search.nearest(xb)];
    // The outward normal of the nearest face (the first axis on a tie, e.g. at a corner).
    std::size_t axis = 0;
    double sign = -1, closest = INFINITY;
    for (std::size_t d = 0; d < dim; ++d) {
      const double to_lo = xb[d] - config.lo[d], to_hi = config.hi[d] - xb[d];
      if (to_lo < closest) closest = to_lo, axis = d, sign = -1;
      if (to_hi < closest) closest = to_hi, axis = d, sign = 1;
    }
    // Normal coordinates t = (x - face) . n (<= 0 inside) of b, of p and of q, the particle
    // nearest to twice p's depth.
    const double face = sign < 0 ? config.lo[axis] : config.hi[axis];
    const auto depth = [&](std::size_t i) { return sign * (layout.positions[i * dim + axis] - face); };
    const double tb = sign * (xb[axis] - face), tp = depth(p);
    double deeper[3];
    for (std::size_t d = 0; d < dim; ++d) deeper[d] = xb[d];
    deeper[axis] = face + 2 * sign * tp;
    const std::size_t q = inside[search.nearest(deeper)];
    const double tq = depth(q);
    // Off b's normal line by more than a tenth of p's depth the tangential variation spoils the
    // quadratic (measured on 1024 and 4096 random particles: l2 0.14 and 0.34 against 0.075
    // at first order), so it is used on that line only (grids, away from corners).
    const auto off_line2 = [&](std::size_t i) {
      double sum = 0;
      for (std::size_t d = 0; d < dim; ++d)
        if (d != axis)
          sum += (layout.positions[i * dim + d] - xb[d]) * (layout.positions[i * dim + d] - xb[d]);
      return sum;
    };
    const bool on_line = off_line2(p) <= 0.01 * tp * tp && off_line2(q) <= 0.01 * tp * tp;
    partner_.push_back(p);
    // div(grad) next to the band uses the gradient AT the band, one-sided there; the first-order
    // value makes that gradient the condition's own g, the quadratic one does not (measured: 5x
    // worse, still first order), so div_grad keeps the first-order imposition.
    const bool second_order = config.laplacian != LaplacianKind::div_grad;
    // t < 0 inside: q 1.5 to 2.5 times as deep as p
    if (second_order && on_line && q != p && tq <= 1.5 * tp && tq >= 2.5 * tp) {
      // u(t) = u_face + g t + c t^2 through (tp, u_p) and (tq, u_q), evaluated at tb.
      const double e = (tb * tb - tp * tp) / (tp * tp - tq * tq);
      second_partner_.push_back(q);
      partner_weight_.push_back(1 + e);
      second_partner_weight_.push_back(-e);
      value_weight_.push_back((tb - tp) - e * (tp - tq));
    } else {  // u_b = u_p + g (tb - tp)
      second_partner_.push_back(p);
      partner_weight_.push_back(1.0);
      second_partner_weight_.push_back(0.0);
      value_weight_.push_back(tb - tp);
    }
  }
}

void BoundaryCondition::impose(double t, double *u) {
  if (!value_) return;
  const std::vector<double> &g = value_->evaluate(t);
  if (kind_ == BoundaryKind::dirichlet) {
    for (std::size_t k = 0; k < band_.size(); ++k) u[band_[k]] = g[k];
  } else {
    for (std::size_t k = 0; k < band_.size(); ++k)
      u[band_[k]] = partner_weight_[k] * u[partner_[k]] + second_partner_weight_[k] * u[second_partner_[k]] +
                    value_weight_[k] * g[k];
  }
}

}  // namespace ifpm::scene
