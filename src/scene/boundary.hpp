// The boundary of a scene: which particles lie within one spacing of the box faces (the
// band whose values [boundary] sets), the layer next to it (where errors near the boundary are
// measured), and the imposition of Dirichlet and Neumann conditions on the band.
#ifndef IFPM_SCENE_BOUNDARY_HPP
#define IFPM_SCENE_BOUNDARY_HPP

#include <cstddef>
#include <memory>
#include <vector>

#include "scene/config.hpp"
#include "scene/expression.hpp"
#include "scene/layout.hpp"

namespace ifpm::scene {

struct Regions {
  std::vector<unsigned> region;                 // per particle, IFPM_SCENE_REGION_*
  std::vector<std::size_t> band;                // the boundary particles
  std::vector<std::size_t> next_to_band;        // the layer inside them
};

Regions classify(const Config &config, const ParticleLayout &layout);

// Dirichlet: u_b = g(x_b, t). Neumann (g = du/dn, n the outward normal of the nearest face):
// u_b = u_p + g(x_b, t) (x_b - x_p) . n, p the nearest particle outside the band; a one-sided
// first-order difference along the normal, exact for fields linear along it.
class BoundaryCondition {
 public:
  BoundaryCondition(const Config &config, const ParticleLayout &layout, const Regions &regions);
  void impose(double t, double *u);

 private:
  BoundaryKind kind_;
  std::vector<std::size_t> band_;
  Coordinates points_;  // of the band
  std::unique_ptr<FieldExpression> value_;
  std::vector<std::size_t> partner_;  // Neumann: per band particle
  std::vector<double> normal_offset_; // Neumann: (x_b - x_p) . n
};

}  // namespace ifpm::scene

#endif
