// A flow: weakly compressible fluid particles that move with the fluid (doc/scenes.md),
//   dx/dt = v + du_s,
//   dv/dt = -grad(p) / rho + nu lap(v) + f + (du_s . grad) v,
//   drho/dt = -rho div(v) + delta h c0 lap(rho) + du_s . grad(rho),
// with p from the equation of state, du_s the shifting velocity, and only the terms whose
// effect the scene names. Every stage rebuilds the method's approximator on the particles
// where the stage finds them (FlowOperators); one approximator serves every spatial operator.
// Masses m_i = rho_i(0) V_i are fixed; the volumes are m_i / rho_i. A step computes the new
// state aside and commits it only once every density is positive and finite and every particle
// is in the box: a step that fails changes nothing, statistics included.
#ifndef IFPM_SCENE_FLOW_ENGINE_HPP
#define IFPM_SCENE_FLOW_ENGINE_HPP

#include <array>
#include <cstddef>
#include <memory>
#include <optional>
#include <vector>

#include <ifpm/ifpm_scene.h>

#include "config.hpp"
#include "expression.hpp"
#include "flow_operators.hpp"
#include "layout.hpp"
#include "simulation.hpp"

namespace ifpm::scene {

// The state of every particle, point-major: what the integrators combine.
struct FlowState {
  std::vector<double> x, v, rho;  // n*dim, n*dim, n
};

// What PySPH reports for its Taylor–Green case (doc/scenes.md gives the definitions).
struct FlowErrors {
  double l1_velocity = 0, linf_velocity = 0, l1_pressure = 0, exact_kinetic_energy = 0;
};

// max_i |v_i| of n*dim velocities, particle-major.
double largest_speed(const std::vector<double> &v, std::size_t dim);

class FlowEngine : public Simulation {
 public:
  // Builds the particles, masses and initial state; throws SceneError.
  explicit FlowEngine(const Config &config);

  void step() override;
  double time() const override;
  double dt() const override { return dt_; }
  std::size_t steps_taken() const override { return steps_taken_; }
  std::size_t total_steps() const override { return total_steps_; }
  std::size_t size() const override { return n_; }
  const std::vector<double> &positions() const override { return state_.x; }
  const std::vector<unsigned> &regions() const override { return regions_; }
  EffectStats stats(ifpm_scene_effect effect) const override { return statistics_.effects[effect]; }
  ifpm_scene_counts operation_counts() const override;
  double step_seconds() const override { return step_seconds_; }
  double setup_seconds() const override { return setup_seconds_; }
  std::size_t setup_bytes() const override { return 0; }
  std::size_t step_bytes() const override { return 0; }

  const Config &config() const { return config_; }
  std::size_t dim() const { return dim_; }
  const std::vector<double> &velocity() const { return state_.v; }
  const std::vector<double> &density() const { return state_.rho; }
  std::vector<double> pressure() const;  // from the equation of state (0 without one)
  double kinetic_energy() const;         // sum_i m_i |v_i|^2 / 2
  double max_speed() const;
  bool has_exact_velocity() const { return exact_velocity_[0] != nullptr; }
  bool has_exact_pressure() const { return exact_pressure_ != nullptr; }
  FlowErrors errors();  // requires has_exact_velocity() or has_exact_pressure()

 private:
  struct Rates {
    std::vector<double> dx, dv, drho;
  };
  struct Statistics {
    std::array<EffectStats, IFPM_SCENE_EFFECT_COUNT> effects{};
    std::size_t rhs_evaluations = 0, approximator_builds = 0, stencil_builds = 0, stencil_applications = 0;
    std::size_t gradient_applications = 0, laplacian_applications = 0;
  };

  double stable_step(double max_speed) const;
  void calibrate_extrapolation();
  double equation_of_state(double rho) const;
  double inverse_equation_of_state(double p) const;
  // The rates of state s at time t (one stage: an approximator built on s.x).
  void rates(double t, const FlowState &s, Rates &out);
  // out = s + a * r, component by component.
  void advance(const FlowState &s, double a, const Rates &r, FlowState &out) const;
  void check_state(const FlowState &s, double t) const;
  void wrap_into_box(FlowState &s) const;
  void integrate(double t);  // the state at t + dt into next_

  const Config config_;
  const FlowConfig &flow_;
  std::size_t n_ = 0, dim_ = 0;
  double h_ = 0, spacing_ = 0, mean_volume_ = 0;
  std::vector<double> mass_;
  std::vector<unsigned> regions_;  // all fluid (IFPM_SCENE_REGION_INTERIOR) until walls come
  std::unique_ptr<FlowOperators> operators_;
  bool need_laplacian_ = false;

  FlowState state_, next_, stage_;
  Rates k1_, k2_, k3_, k4_;
  // The rates of the last evaluation at state_ itself (the constructor's; verlet's every step's,
  // which it makes at its predicted v and rho): used as the first stage when rates_current_.
  std::optional<Rates> cached_rates_;
  bool rates_current_ = true;

  // scratch of a stage
  double extrapolation_ratio_ = 0;  // scene.laplacian = extrapolated: e_div_grad / e_trace, else 0
  std::vector<double> velocity_gradients_, second_derivatives_;
  std::vector<double> fields_, gradients_, component_, laplacian_, concentration_gradient_, volumes_;

  Coordinates points_;  // the moved positions, for [exact]
  std::array<std::unique_ptr<FieldExpression>, 3> exact_velocity_;
  std::unique_ptr<FieldExpression> exact_pressure_;

  double dt_ = 0;
  std::size_t steps_taken_ = 0, total_steps_ = 0;
  Statistics statistics_;
  double step_seconds_ = 0, setup_seconds_ = 0;
};

}  // namespace ifpm::scene

#endif
