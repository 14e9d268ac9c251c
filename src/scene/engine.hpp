// The scene engine: the field on the particles and its time stepping by the method of lines,
//   du/dt = D lap(u) - v . grad(u) - k u + q(x, t),
// with only the terms the scene has, explicit Euler, Heun (rk2) or classical RK4, and the
// boundary condition imposed on the band after every stage. Counts and times every effect.
// A step computes the new field aside and commits it only once it is finite: a step that
// fails changes nothing, statistics included.
#ifndef IFPM_SCENE_ENGINE_HPP
#define IFPM_SCENE_ENGINE_HPP

#include <array>
#include <cstddef>
#include <memory>
#include <vector>

#include <ifpm/ifpm_scene.h>

#include "boundary.hpp"
#include "config.hpp"
#include "expression.hpp"
#include "layout.hpp"
#include "operators.hpp"
#include "simulation.hpp"

namespace ifpm::scene {

// What the engine does beside the operators: right-hand sides, source evaluations, impositions.
struct StageCounts {
  std::size_t rhs_evaluations = 0, source_evaluations = 0, boundary_impositions = 0;
};

// Everything a failed step or rhs puts back as it was.
struct Statistics {
  std::array<EffectStats, IFPM_SCENE_EFFECT_COUNT> effects{};
  StageCounts stages;
};

struct ErrorNorms {
  double l2 = 0, linf = 0, next_to_boundary_linf = 0;  // relative to max |exact|
};

class Engine : public Simulation {
 public:
  // Builds everything the scene needs and sets the initial field; throws SceneError (alike
  // on every process of distribution, which must outlive the engine).
  Engine(const Config &config, const Distribution &distribution);

  // One step; throws SceneError (IFPM_EDOM when the field diverged) leaving everything as it was.
  void step() override;
  // du/dt of the current field at the current time into dudt (n values), counted like one stage;
  // on failure the statistics are left as they were.
  void current_rhs(double *dudt);

  EffectStats stats(ifpm_scene_effect effect) const override { return statistics_.effects[effect]; }
  OperatorCounts total_counts() const;
  ifpm_scene_counts operation_counts() const override;

  const std::vector<double> &exact();  // at the current time; requires config.exact
  ErrorNorms errors();                 // requires config.exact

  const Config &config() const { return config_; }
  const ParticleLayout &layout() const { return layout_; }
  std::size_t size() const override { return layout_.n; }
  const std::vector<double> &positions() const override { return layout_.positions; }
  const std::vector<unsigned> &regions() const override { return regions_.region; }
  const std::vector<double> &field() const { return u_; }
  // Evolving particles whose pair-form Laplacian is not exact for quadratics (0 without one).
  std::size_t laplacian_inconsistent() const { return operators_ ? operators_->laplacian_inconsistent() : 0; }
  double time() const override;
  double dt() const override { return dt_; }
  std::size_t steps_taken() const override { return steps_taken_; }
  std::size_t total_steps() const override { return total_steps_; }
  double step_seconds() const override { return step_seconds_; }
  double setup_seconds() const override { return setup_seconds_; }
  const Distribution &distribution() const { return distribution_; }
  // Bytes received from the other processes while starting, and in the steps and rhs since.
  std::size_t setup_bytes() const override { return operators_ ? operators_->setup_bytes() : 0; }
  std::size_t step_bytes() const override { return total_counts().exchanged_bytes; }

 private:
  double stable_step() const;
  // du/dt of field u at time t into dudt (n values); 0 on the boundary band when a condition is given.
  void rhs(double t, const double *u, double *dudt);
  void impose(double t, double *u);
  void ensure_finite(const std::vector<double> &u, double t) const;
  void integrate(double t, double t_next);
  [[noreturn]] void diverged(double t, const std::string &reason) const;
  void axpy(double a, const std::vector<double> &x, const std::vector<double> &y, std::vector<double> &out);

  const Config config_;
  const Distribution &distribution_;
  ParticleLayout layout_;
  Regions regions_;
  std::vector<bool> fixed_;  // the band, when a boundary condition sets it
  Coordinates points_;       // every particle, for the source and the exact solution
  std::unique_ptr<Operators> operators_;
  std::unique_ptr<FieldExpression> source_, exact_;
  std::unique_ptr<BoundaryCondition> boundary_;

  // u_ the field; stage_ the stages' fields and then the new field, swapped in when finite
  std::vector<double> u_, stage_, k1_, k2_, k3_, k4_, gradient_, laplacian_;
  double dt_ = 0;
  std::size_t steps_taken_ = 0, total_steps_ = 0;
  Statistics statistics_;
  double step_seconds_ = 0, setup_seconds_ = 0;
};

}  // namespace ifpm::scene

#endif
