#include "engine.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numeric>

#include "scene_error.hpp"
#include "scoped_timer.hpp"

namespace ifpm::scene {
namespace {

// dt = auto: fractions of the explicit stability limits, with a margin for the wider
// spectrum of the meshfree operators near boundaries and on irregular particles.
constexpr double diffusion_safety = 0.25;  // dt <= safety / (D sum_d 1/dx_d^2)
constexpr double advection_courant = 0.4;  // dt <= courant / sum_d |v_d|/dx_d
constexpr double reaction_safety = 0.5;    // dt <= safety / |k|
constexpr std::size_t min_auto_steps = 100;


}  // namespace

Engine::Engine(const Config &config, const Distribution &distribution)
    : config_(config),
      distribution_(distribution),
      layout_(make_layout(config_)),
      regions_(classify(config_, layout_)),
      points_(layout_.positions, layout_.dim) {
  const auto start = std::chrono::steady_clock::now();
  const std::size_t n = layout_.n;
  const bool need_gradient = config_.advection.has_value();
  const bool need_laplacian = config_.diffusion.has_value();
  fixed_.assign(n, false);
  if (config_.boundary != BoundaryKind::none)
    for (std::size_t b : regions_.band) fixed_[b] = true;
  if (need_gradient || need_laplacian)
    operators_ =
        std::make_unique<Operators>(config_, layout_, fixed_, need_gradient, need_laplacian, distribution_);
  if (config_.source)
    source_ = std::make_unique<FieldExpression>(*config_.source, config_.where("effects.source"), points_);
  if (config_.exact)
    exact_ = std::make_unique<FieldExpression>(*config_.exact, config_.where("output.exact"), points_);
  if (config_.boundary != BoundaryKind::none)
    boundary_ = std::make_unique<BoundaryCondition>(config_, layout_, regions_);

  const double dt_target = config_.dt ? *config_.dt : stable_step();
  // Equal steps that land on t_end: dt is shortened, never lengthened.
  const double ratio = config_.t_end / dt_target;
  if (!(ratio <= 1e9)) throw SceneError(config_.where("time.dt") + ": t_end / dt is more than 10^9 steps");
  total_steps_ = std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(ratio * (1 - 1e-12))));
  dt_ = config_.t_end / static_cast<double>(total_steps_);

  {
    FieldExpression initial(config_.initial, config_.where("field.initial"), points_);
    u_ = initial.evaluate(0.0);
  }
  impose(0.0, u_.data());
  for (std::vector<double> *scratch : {&stage_, &k1_, &k2_, &k3_, &k4_, &laplacian_}) scratch->assign(n, 0.0);
  if (need_gradient) gradient_.assign(n * layout_.dim, 0.0);
  setup_seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

double Engine::stable_step() const {
  double limit = config_.t_end / min_auto_steps;
  if (config_.diffusion && *config_.diffusion > 0) {
    double inverse_squares = 0;
    for (std::size_t d = 0; d < layout_.dim; ++d)
      inverse_squares += 1.0 / (layout_.spacing[d] * layout_.spacing[d]);
    limit = std::min(limit, diffusion_safety / (*config_.diffusion * inverse_squares));
    // A pair-form Laplacian has nonnegative weights: with D dt max_i sum_j w_ij <= 1 explicit
    // Euler keeps the maximum principle (doc/methods.md), whatever the particles' disorder.
    // The band a boundary condition sets does not evolve, so its rows do not count.
    if (operators_ && operators_->pair_laplacian()) {
      const double diagonal = operators_->largest_laplacian_diagonal();
      if (diagonal > 0) limit = std::min(limit, 1.0 / (*config_.diffusion * diagonal));
    }
  }
  if (config_.advection) {
    double rate = 0;
    for (std::size_t d = 0; d < layout_.dim; ++d)
      rate += std::fabs((*config_.advection)[d]) / layout_.spacing[d];
    if (rate > 0) limit = std::min(limit, advection_courant / rate);
  }
  if (config_.reaction && *config_.reaction != 0)
    limit = std::min(limit, reaction_safety / std::fabs(*config_.reaction));
  return limit;
}

OperatorCounts Engine::total_counts() const {
  OperatorCounts total;
  for (const EffectStats &effect : statistics_.effects) {
    total.gradient_applications += effect.counts.gradient_applications;
    total.laplacian_applications += effect.counts.laplacian_applications;
    total.stencil_applications += effect.counts.stencil_applications;
    total.exchanged_bytes += effect.counts.exchanged_bytes;
  }
  return total;
}

ifpm_scene_counts Engine::operation_counts() const {
  const OperatorCounts total = total_counts();
  ifpm_scene_counts counts{};
  counts.approximator_builds = operators_ ? operators_->approximator_builds() : 0;
  counts.laplacian_stencil_builds = operators_ ? operators_->stencil_builds() : 0;
  counts.rhs_evaluations = statistics_.stages.rhs_evaluations;
  counts.gradient_applications = total.gradient_applications;
  counts.laplacian_applications = total.laplacian_applications;
  counts.stencil_applications = total.stencil_applications;
  counts.source_evaluations = statistics_.stages.source_evaluations;
  counts.boundary_impositions = statistics_.stages.boundary_impositions;
  return counts;
}

double Engine::time() const {
  return steps_taken_ == total_steps_ ? config_.t_end : static_cast<double>(steps_taken_) * dt_;
}

void Engine::impose(double t, double *u) {
  if (!boundary_) return;
  ScopedTimer timer(statistics_.effects[IFPM_SCENE_BOUNDARY].seconds);
  boundary_->impose(t, u);
  ++statistics_.stages.boundary_impositions;
  ++statistics_.effects[IFPM_SCENE_BOUNDARY].evaluations;
}

void Engine::rhs(double t, const double *u, double *dudt) {
  const std::size_t n = layout_.n, dim = layout_.dim;
  ++statistics_.stages.rhs_evaluations;
  std::fill(dudt, dudt + n, 0.0);
  if (config_.diffusion) {
    EffectStats &effect = statistics_.effects[IFPM_SCENE_DIFFUSION];
    ScopedTimer timer(effect.seconds);
    ++effect.evaluations;
    operators_->laplacian(u, laplacian_.data(), effect.counts);
    const double D = *config_.diffusion;
    for (std::size_t i = 0; i < n; ++i) dudt[i] += D * laplacian_[i];
  }
  if (config_.advection) {
    EffectStats &effect = statistics_.effects[IFPM_SCENE_ADVECTION];
    ScopedTimer timer(effect.seconds);
    ++effect.evaluations;
    operators_->gradient(u, gradient_.data(), effect.counts);
    const std::array<double, 3> &v = *config_.advection;
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t d = 0; d < dim; ++d) dudt[i] -= v[d] * gradient_[i * dim + d];
  }
  if (config_.reaction) {
    ScopedTimer timer(statistics_.effects[IFPM_SCENE_REACTION].seconds);
    ++statistics_.effects[IFPM_SCENE_REACTION].evaluations;
    const double k = *config_.reaction;
    for (std::size_t i = 0; i < n; ++i) dudt[i] -= k * u[i];
  }
  if (config_.source) {
    ScopedTimer timer(statistics_.effects[IFPM_SCENE_SOURCE].seconds);
    ++statistics_.effects[IFPM_SCENE_SOURCE].evaluations;
    const std::vector<double> &q = source_->evaluate(t);
    ++statistics_.stages.source_evaluations;
    for (std::size_t i = 0; i < n; ++i) dudt[i] += q[i];
  }
  if (boundary_)
    for (std::size_t b : regions_.band) dudt[b] = 0.0;
}

void Engine::diverged(double t, const std::string &reason) const {
  char message[300];
  std::snprintf(message, sizeof message,
                "%s: the time stepping diverged at t = %.6g (step %zu of %zu): dt = %.3g is too large for "
                "method %s, or the method is unstable for this scene: ",
                config_.name.c_str(), t, steps_taken_ + 1, total_steps_, dt_, config_.method_name.c_str());
  throw SceneError(message + reason, IFPM_EDOM);
}

void Engine::ensure_finite(const std::vector<double> &u, double t) const {
  for (std::size_t i = 0; i < u.size(); ++i)
    if (!std::isfinite(u[i]))
      diverged(t, "u[" + std::to_string(i) + "] is " + (std::isnan(u[i]) ? "NaN" : "Inf"));
}

void Engine::axpy(double a, const std::vector<double> &x, const std::vector<double> &y,
                  std::vector<double> &out) {
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = y[i] + a * x[i];
}

void Engine::current_rhs(double *dudt) {
  const Statistics before = statistics_;
  try {
    rhs(time(), u_.data(), dudt);
  } catch (...) {
    statistics_ = before;
    throw;
  }
}

void Engine::step() {
  const auto start = std::chrono::steady_clock::now();
  const double t = time();
  const double t_next = steps_taken_ + 1 == total_steps_ ? config_.t_end : (steps_taken_ + 1) * dt_;
  const Statistics before = statistics_;
  try {
    try {
      integrate(t, t_next);
    } catch (const FieldDiverged &error) {
      diverged(t, error.what());
    }
  } catch (...) {  // the field is untouched; the work of the failed step is not counted either
    statistics_ = before;
    throw;
  }
  u_.swap(stage_);
  ++steps_taken_;
  step_seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// The field at t_next into stage_, from u_, which stays as it was.
void Engine::integrate(double t, double t_next) {
  const double h = dt_;
  const std::size_t n = layout_.n;
  switch (config_.integrator) {
    case Integrator::euler:
      rhs(t, u_.data(), k1_.data());
      axpy(h, k1_, u_, stage_);
      break;
    case Integrator::rk2:  // Heun
      rhs(t, u_.data(), k1_.data());
      axpy(h, k1_, u_, stage_);
      impose(t_next, stage_.data());
      ensure_finite(stage_, t_next);
      rhs(t_next, stage_.data(), k2_.data());
      for (std::size_t i = 0; i < n; ++i) stage_[i] = u_[i] + 0.5 * h * (k1_[i] + k2_[i]);
      break;
    case Integrator::rk4: {
      const double t_half = t + 0.5 * h;
      rhs(t, u_.data(), k1_.data());
      axpy(0.5 * h, k1_, u_, stage_);
      impose(t_half, stage_.data());
      ensure_finite(stage_, t_half);
      rhs(t_half, stage_.data(), k2_.data());
      axpy(0.5 * h, k2_, u_, stage_);
      impose(t_half, stage_.data());
      ensure_finite(stage_, t_half);
      rhs(t_half, stage_.data(), k3_.data());
      axpy(h, k3_, u_, stage_);
      impose(t_next, stage_.data());
      ensure_finite(stage_, t_next);
      rhs(t_next, stage_.data(), k4_.data());
      for (std::size_t i = 0; i < n; ++i)
        stage_[i] = u_[i] + h / 6.0 * (k1_[i] + 2.0 * (k2_[i] + k3_[i]) + k4_[i]);
      break;
    }
    case Integrator::verlet:  // refused for field scenes when the scene is read (config.cpp)
      throw SceneError(config_.where("time.integrator") + ": verlet integrates flows only");
  }
  impose(t_next, stage_.data());
  ensure_finite(stage_, t_next);
}

const std::vector<double> &Engine::exact() {
  return exact_->evaluate(time());
}

ErrorNorms Engine::errors() {
  const std::vector<double> &e = exact();
  double scale = 0, sum2 = 0, linf = 0, near = 0;
  for (double value : e) scale = std::max(scale, std::fabs(value));
  if (!(scale > 0)) scale = 1.0;  // an exact solution that is 0 everywhere: absolute errors
  for (std::size_t i = 0; i < u_.size(); ++i) {
    const double difference = std::fabs(u_[i] - e[i]);
    sum2 += difference * difference;
    linf = std::max(linf, difference);
  }
  for (std::size_t i : regions_.next_to_band) near = std::max(near, std::fabs(u_[i] - e[i]));
  ErrorNorms norms;
  norms.l2 = std::sqrt(sum2 / static_cast<double>(u_.size())) / scale;
  norms.linf = linf / scale;
  norms.next_to_boundary_linf = near / scale;
  return norms;
}

}  // namespace ifpm::scene
