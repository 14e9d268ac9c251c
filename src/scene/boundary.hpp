// The boundary of a scene: which particles lie within one spacing of the box faces (the
// band whose values [boundary] sets), the layer next to it (where errors near the boundary are
// measured), and the imposition of Dirichlet and Neumann conditions on the band.
#ifndef IFPM_SCENE_BOUNDARY_HPP
#define IFPM_SCENE_BOUNDARY_HPP

#include <cstddef>
#include <memory>
#include <vector>

#include "config.hpp"
#include "expression.hpp"
#include "layout.hpp"

namespace ifpm::scene {

struct Regions {
  std::vector<unsigned> region;           // per particle, IFPM_SCENE_REGION_*
  std::vector<std::size_t> band;          // the boundary particles
  std::vector<std::size_t> next_to_band;  // the layer inside them
};

Regions classify(const Config &config, const ParticleLayout &layout);

// Dirichlet: u_b = g(x_b, t). Neumann (g = du/dn on the face, n its outward normal; the
// nearest face): along the normal coordinate t = (x - face) . n, the quadratic
// u(t) = u_face + g t + c t^2 through u_p and u_q, p the nearest particle outside the band and
// q the nearest one to twice p's depth, evaluated at b (second order, exact for fields
// quadratic along the normal), when p and q lie on b's normal line (grids); where not, where
// q is not 1.5 to 2.5 times as deep as p, or with a div_grad Laplacian, u_b = u_p + g (t_b - t_p)
// (first order, exact for linear ones).
class BoundaryCondition {
 public:
  BoundaryCondition(const Config &config, const ParticleLayout &layout, const Regions &regions);
  void impose(double t, double *u);

 private:
  BoundaryKind kind_;
  std::vector<std::size_t> band_;
  Coordinates points_;  // of the band
  std::unique_ptr<FieldExpression> value_;
  // Neumann, per band particle: u_b = a_p u_p + a_q u_q + a_g g (a_q = 0 and q = p at first order)
  std::vector<std::size_t> partner_, second_partner_;
  std::vector<double> partner_weight_, second_partner_weight_, value_weight_;
};

}  // namespace ifpm::scene

#endif
