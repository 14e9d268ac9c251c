#include "flow_engine.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <string>

#include "scene_error.hpp"
#include "scoped_timer.hpp"

namespace ifpm::scene {
namespace {

// dt = auto: the weakly compressible limits (doc/scenes.md): acoustic CFL, viscous diffusion
// (Morris et al.'s constant) and the body force (Monaghan's). The acoustic constant is above
// the usual 0.25, within the verlet predictor-corrector's measured margin (doc/scenes.md).
constexpr double acoustic_courant = 0.4;  // dt <= 0.4 h / (c0 + |v|max)
constexpr double viscous_safety = 0.125;   // dt <= 0.125 h^2 / nu
constexpr double force_safety = 0.25;      // dt <= 0.25 sqrt(h / |f|)
constexpr double tait_gamma = 7;
constexpr std::size_t min_auto_steps = 100;

const char *const axis_names[] = {"x", "y", "z"};

}  // namespace

FlowEngine::FlowEngine(const Config &config)
    : config_(config), flow_(*config_.flow), points_({}, config_.dim) {
  const auto start = std::chrono::steady_clock::now();
  const ParticleLayout layout = make_layout(config_);
  n_ = layout.n, dim_ = layout.dim;
  h_ = config_.h_factor * layout.mean_spacing;
  spacing_ = layout.mean_spacing;
  mean_volume_ = std::accumulate(layout.volumes.begin(), layout.volumes.end(), 0.0) / static_cast<double>(n_);
  regions_.assign(n_, IFPM_SCENE_REGION_INTERIOR);
  points_ = Coordinates(layout.positions, dim_);

  state_.x = layout.positions;
  state_.v.assign(n_ * dim_, 0.0);
  state_.rho.assign(n_, flow_.density);
  for (std::size_t d = 0; d < dim_; ++d) {
    FieldExpression component(flow_.velocity[d], config_.where(std::string("flow.") + "uvw"[d]), points_);
    const std::vector<double> &values = component.evaluate(0.0);
    for (std::size_t i = 0; i < n_; ++i) state_.v[i * dim_ + d] = values[i];
  }
  if (flow_.pressure) {
    FieldExpression pressure(*flow_.pressure, config_.where("flow.p"), points_);
    const std::vector<double> &p = pressure.evaluate(0.0);
    for (std::size_t i = 0; i < n_; ++i) {
      state_.rho[i] = inverse_equation_of_state(p[i]);
      if (!(std::isfinite(state_.rho[i]) && state_.rho[i] > 0))
        throw SceneError(config_.where("flow.p") + ": the pressure " + std::to_string(p[i]) + " at particle " +
                             std::to_string(i) + " gives no positive density (its equation of state)",
                         IFPM_EDOM);
    }
  }
  mass_.resize(n_);
  for (std::size_t i = 0; i < n_; ++i) mass_[i] = state_.rho[i] * layout.volumes[i];

  if (flow_.exact_velocity)
    for (std::size_t d = 0; d < dim_; ++d)
      exact_velocity_[d] = std::make_unique<FieldExpression>(
          (*flow_.exact_velocity)[d], config_.where(std::string("exact.") + "uvw"[d]), points_);
  if (flow_.exact_pressure)
    exact_pressure_ = std::make_unique<FieldExpression>(*flow_.exact_pressure, config_.where("exact.p"), points_);

  need_laplacian_ = flow_.viscosity || flow_.density_diffusion;
  operators_ = std::make_unique<FlowOperators>(config_, layout, need_laplacian_);

  const double dt_target = config_.dt ? *config_.dt : stable_step(max_speed());
  const double ratio = config_.t_end / dt_target;
  if (!(ratio <= 1e9)) throw SceneError(config_.where("time.dt") + ": t_end / dt is more than 10^9 steps");
  total_steps_ = std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(ratio * (1 - 1e-12))));
  dt_ = config_.t_end / static_cast<double>(total_steps_);

  // The rates of the initial state: they check that the method accepts the particles (a box
  // too small for the support is refused here) and give the first step its first stage.
  try {
    cached_rates_.emplace();
    rates(0.0, state_, *cached_rates_);  // which calibrates an extrapolated Laplacian first
  } catch (const FieldDiverged &error) {
    throw SceneError(config_.name + ": the initial state: " + error.what(), IFPM_EDOM);
  }
  setup_seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// The extrapolated Laplacian: the Hessian's trace H and div(grad) D with order-2 gradients are
// both exact for quadratics, with leading truncation errors of one sign whose ratio r = e_D / e_H
// depends on the kernel and h, hardly on the mode, the disorder or the resolution (measured in
// doc/scenes.md): (r H - D) / (r - 1) cancels them. r is measured here on
// the box's lowest mode, prod_d cos(2 pi (x_d - lo_d) / L_d), at the initial particles: one
// Laplacian and 1 + dim gradient applications, counted in the totals (no effect's).
void FlowEngine::calibrate_extrapolation() {
  const std::size_t n = n_, dim = dim_;
  std::vector<double> f(n, 1.0), exact(n), trace(n), gradient(n * dim), second(n * dim * dim);
  double wavenumber2 = 0;
  for (std::size_t d = 0; d < dim; ++d) {
    const double k = 2 * 3.14159265358979323846 / (config_.hi[d] - config_.lo[d]);
    wavenumber2 += k * k;
    for (std::size_t i = 0; i < n; ++i) f[i] *= std::cos(k * (state_.x[i * dim + d] - config_.lo[d]));
  }
  for (std::size_t i = 0; i < n; ++i) exact[i] = -wavenumber2 * f[i];
  operators_->laplacian(f.data(), trace.data());
  operators_->gradients(1, f.data(), gradient.data());
  operators_->gradients(dim, gradient.data(), second.data());
  statistics_.laplacian_applications += 1, statistics_.gradient_applications += 1 + dim;
  double trace_error = 0, div_grad_error = 0, norm = 0;
  for (std::size_t i = 0; i < n; ++i) {
    double div_grad = 0;
    for (std::size_t d = 0; d < dim; ++d) div_grad += second[(i * dim + d) * dim + d];
    trace_error += (trace[i] - exact[i]) * exact[i];
    div_grad_error += (div_grad - exact[i]) * exact[i];
    norm += exact[i] * exact[i];
  }
  const double ratio = div_grad_error / trace_error;
  if (!(std::isfinite(ratio) && ratio > 1.2 && ratio < 10))
    throw SceneError(config_.where("scene.laplacian") + " = extrapolated: the truncation errors of the Hessian's "
                     "trace (" + std::to_string(trace_error / norm) + ") and of div(grad) (" +
                     std::to_string(div_grad_error / norm) +
                     ") on the box's lowest mode give no extrapolation (use hessian_trace)");
  extrapolation_ratio_ = ratio;
}

double FlowEngine::stable_step(double speed) const {
  double limit = config_.t_end / min_auto_steps;
  limit = std::min(limit, acoustic_courant * h_ / (flow_.sound_speed + speed));
  if (flow_.viscosity && *flow_.viscosity > 0) limit = std::min(limit, viscous_safety * h_ * h_ / *flow_.viscosity);
  if (flow_.body_force) {
    double norm2 = 0;
    for (std::size_t d = 0; d < dim_; ++d) norm2 += (*flow_.body_force)[d] * (*flow_.body_force)[d];
    if (norm2 > 0) limit = std::min(limit, force_safety * std::sqrt(h_ / std::sqrt(norm2)));
  }
  return limit;
}

double FlowEngine::equation_of_state(double rho) const {
  const double rho0 = flow_.density, c2 = flow_.sound_speed * flow_.sound_speed;
  if (flow_.pressure_force == EquationOfState::tait)
    return rho0 * c2 / tait_gamma * (std::pow(rho / rho0, tait_gamma) - 1) + flow_.background_pressure;
  return c2 * (rho - rho0) + flow_.background_pressure;
}

double FlowEngine::inverse_equation_of_state(double p) const {
  const double rho0 = flow_.density, c2 = flow_.sound_speed * flow_.sound_speed;
  const double excess = p - flow_.background_pressure;
  if (flow_.pressure_force == EquationOfState::tait) {
    const double base = 1 + tait_gamma * excess / (rho0 * c2);
    return base > 0 ? rho0 * std::pow(base, 1 / tait_gamma) : -1.0;
  }
  return rho0 + excess / c2;
}

void FlowEngine::rates(double t, const FlowState &s, Rates &out) {
  (void)t;  // no effect depends on time yet; the integrators pass it for those that will
  const std::size_t n = n_, dim = dim_;
  const bool pressure = flow_.pressure_force.has_value(), shifting = flow_.shifting.has_value();
  ++statistics_.rhs_evaluations;
  volumes_.resize(n);
  for (std::size_t i = 0; i < n; ++i) volumes_[i] = mass_[i] / s.rho[i];
  operators_->rebuild(s.x.data(), volumes_.data());
  ++statistics_.approximator_builds;
  // At the start, on the initial particles' approximator.
  if (config_.laplacian == LaplacianKind::extrapolated && flow_.viscosity && extrapolation_ratio_ == 0)
    calibrate_extrapolation();  // the only Laplacian it replaces is viscosity's

  // One pass over the weights for every gradient the stage needs: v's components (the
  // divergence), then p, then rho for shifting.
  const std::size_t k = dim + (pressure ? 1 : 0) + (shifting ? 1 : 0);
  const std::size_t p_at = dim, rho_at = dim + (pressure ? 1 : 0);
  fields_.resize(n * k);
  gradients_.resize(n * k * dim);
  for (std::size_t i = 0; i < n; ++i) {
    double *f = &fields_[i * k];
    for (std::size_t c = 0; c < dim; ++c) f[c] = s.v[i * dim + c];
    if (pressure) f[p_at] = equation_of_state(s.rho[i]);
    if (shifting) f[rho_at] = s.rho[i];
  }
  operators_->gradients(k, fields_.data(), gradients_.data());
  statistics_.gradient_applications += k;
  const auto gradient = [&](std::size_t i, std::size_t c) { return &gradients_[(i * k + c) * dim]; };

  out.dx.assign(s.v.begin(), s.v.end());
  out.dv.assign(n * dim, 0.0);
  out.drho.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    double divergence = 0;
    for (std::size_t d = 0; d < dim; ++d) divergence += gradient(i, d)[d];
    out.drho[i] = -s.rho[i] * divergence;
  }
  if (pressure) {
    EffectStats &effect = statistics_.effects[IFPM_SCENE_PRESSURE];
    ScopedTimer timer(effect.seconds);
    ++effect.evaluations, ++effect.counts.gradient_applications;
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t d = 0; d < dim; ++d) out.dv[i * dim + d] -= gradient(i, p_at)[d] / s.rho[i];
  }
  const auto laplacian_of = [&](const double *f, EffectStats &effect) {
    operators_->laplacian(f, laplacian_.data());
    ++effect.counts.laplacian_applications, ++statistics_.laplacian_applications;
    if (operators_->pair_laplacian()) ++effect.counts.stencil_applications, ++statistics_.stencil_applications;
  };
  const std::size_t stencils_before = statistics_.stencil_applications;
  laplacian_.resize(n);
  component_.resize(n);
  if (flow_.viscosity) {
    EffectStats &effect = statistics_.effects[IFPM_SCENE_VISCOSITY];
    ScopedTimer timer(effect.seconds);
    ++effect.evaluations;
    const double r = extrapolation_ratio_;
    if (r > 0) {  // div(grad v_c): the gradients of v's gradient components, in one pass
      velocity_gradients_.resize(n * dim * dim);
      for (std::size_t i = 0; i < n; ++i)
        for (std::size_t c = 0; c < dim; ++c)
          for (std::size_t d = 0; d < dim; ++d) velocity_gradients_[(i * dim + c) * dim + d] = gradient(i, c)[d];
      second_derivatives_.resize(n * dim * dim * dim);
      operators_->gradients(dim * dim, velocity_gradients_.data(), second_derivatives_.data());
      effect.counts.gradient_applications += dim * dim, statistics_.gradient_applications += dim * dim;
    }
    for (std::size_t c = 0; c < dim; ++c) {
      for (std::size_t i = 0; i < n; ++i) component_[i] = s.v[i * dim + c];
      laplacian_of(component_.data(), effect);
      if (r > 0)
        for (std::size_t i = 0; i < n; ++i) {
          double div_grad = 0;
          for (std::size_t d = 0; d < dim; ++d) div_grad += second_derivatives_[((i * dim + c) * dim + d) * dim + d];
          laplacian_[i] = (r * laplacian_[i] - div_grad) / (r - 1);
        }
      for (std::size_t i = 0; i < n; ++i) out.dv[i * dim + c] += *flow_.viscosity * laplacian_[i];
    }
  }
  if (flow_.body_force) {
    EffectStats &effect = statistics_.effects[IFPM_SCENE_BODY_FORCE];
    ScopedTimer timer(effect.seconds);
    ++effect.evaluations;
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t d = 0; d < dim; ++d) out.dv[i * dim + d] += (*flow_.body_force)[d];
  }
  if (flow_.density_diffusion) {
    EffectStats &effect = statistics_.effects[IFPM_SCENE_DENSITY_DIFFUSION];
    ScopedTimer timer(effect.seconds);
    ++effect.evaluations;
    laplacian_of(s.rho.data(), effect);
    const double coefficient = *flow_.density_diffusion * h_ * flow_.sound_speed;
    for (std::size_t i = 0; i < n; ++i) out.drho[i] += coefficient * laplacian_[i];
  }
  if (statistics_.stencil_applications > stencils_before) ++statistics_.stencil_builds;  // one per stage
  if (shifting) {
    // du_s = -A h |v|max grad C: Sun et al.'s magnitude, a displacement of A h |v|max dt |grad C|
    // a step, with Lind et al.'s anti-clumping concentration gradient; the fields follow to
    // first order (the ALE terms du_s . grad).
    EffectStats &effect = statistics_.effects[IFPM_SCENE_SHIFTING];
    ScopedTimer timer(effect.seconds);
    ++effect.evaluations, ++effect.counts.gradient_applications;
    concentration_gradient_.resize(n * dim);
    operators_->concentration_gradient(spacing_, concentration_gradient_.data());
    const double scale = -*flow_.shifting * h_ * largest_speed(s.v, dim);
    for (std::size_t i = 0; i < n; ++i) {
      double shift[3] = {0, 0, 0};
      for (std::size_t d = 0; d < dim; ++d) shift[d] = scale * concentration_gradient_[i * dim + d];
      for (std::size_t d = 0; d < dim; ++d) {
        out.dx[i * dim + d] += shift[d];
        out.drho[i] += shift[d] * gradient(i, rho_at)[d];
        for (std::size_t c = 0; c < dim; ++c) out.dv[i * dim + c] += shift[d] * gradient(i, c)[d];
      }
    }
  }
}

void FlowEngine::advance(const FlowState &s, double a, const Rates &r, FlowState &out) const {
  out.x.resize(s.x.size()), out.v.resize(s.v.size()), out.rho.resize(s.rho.size());
  for (std::size_t i = 0; i < s.x.size(); ++i) out.x[i] = s.x[i] + a * r.dx[i];
  for (std::size_t i = 0; i < s.v.size(); ++i) out.v[i] = s.v[i] + a * r.dv[i];
  for (std::size_t i = 0; i < s.rho.size(); ++i) out.rho[i] = s.rho[i] + a * r.drho[i];
}

void FlowEngine::check_state(const FlowState &s, double t) const {
  char when[160];
  std::snprintf(when, sizeof when, "%s: at t = %.6g (step %zu of %zu, dt = %.3g, method %s): particle ",
                config_.name.c_str(), t, steps_taken_ + 1, total_steps_, dt_, config_.method_name.c_str());
  for (std::size_t i = 0; i < n_; ++i) {
    if (!(std::isfinite(s.rho[i]) && s.rho[i] > 0))
      throw SceneError(when + std::to_string(i) + ": its density became " +
                           (std::isfinite(s.rho[i]) ? "non-positive" : "non-finite") +
                           " (the step is too large, or the flow too violent for the sound speed)",
                       IFPM_EDOM);
    for (std::size_t d = 0; d < dim_; ++d) {
      if (!std::isfinite(s.v[i * dim_ + d]) || !std::isfinite(s.x[i * dim_ + d]))
        throw SceneError(when + std::to_string(i) + ": its velocity or position became non-finite", IFPM_EDOM);
      if (!(config_.periodic_axes & (1u << d)) &&
          (s.x[i * dim_ + d] < config_.lo[d] || s.x[i * dim_ + d] > config_.hi[d]))
        throw SceneError(when + std::to_string(i) + " left the box along " + axis_names[d] +
                             " (make the axis periodic, or keep the flow inside lo..hi)",
                         IFPM_EDOM);
    }
  }
}

void FlowEngine::wrap_into_box(FlowState &s) const {
  for (std::size_t d = 0; d < dim_; ++d) {
    if (!(config_.periodic_axes & (1u << d))) continue;
    const double lo = config_.lo[d], period = config_.hi[d] - config_.lo[d];
    for (std::size_t i = 0; i < n_; ++i) {
      double &x = s.x[i * dim_ + d];
      if (x >= lo && x < lo + period) continue;
      x = lo + std::fmod(x - lo, period);
      if (x < lo) x += period;
      if (x >= lo + period) x = lo;  // rounding of a point just below lo
    }
  }
}

// The state at t + dt into next_, from state_, which stays as it was.
void FlowEngine::integrate(double t) {
  const double h = dt_;
  // The rates at state_: the constructor's for the first step, verlet's own evaluation after.
  if (!rates_current_) rates(t, state_, k1_);
  const Rates &first = rates_current_ ? *cached_rates_ : k1_;
  switch (config_.integrator) {
    case Integrator::euler:
      advance(state_, h, first, next_);
      break;
    case Integrator::rk2:  // Heun
      advance(state_, h, first, stage_);
      check_state(stage_, t + h);
      rates(t + h, stage_, k2_);
      advance(state_, 0.5 * h, first, next_);
      advance(next_, 0.5 * h, k2_, next_);
      break;
    case Integrator::rk4:
      advance(state_, 0.5 * h, first, stage_);
      check_state(stage_, t + 0.5 * h);
      rates(t + 0.5 * h, stage_, k2_);
      advance(state_, 0.5 * h, k2_, stage_);
      check_state(stage_, t + 0.5 * h);
      rates(t + 0.5 * h, stage_, k3_);
      advance(state_, h, k3_, stage_);
      check_state(stage_, t + h);
      rates(t + h, stage_, k4_);
      advance(state_, h / 6, first, next_);
      advance(next_, h / 3, k2_, next_);
      advance(next_, h / 3, k3_, next_);
      advance(next_, h / 6, k4_, next_);
      break;
    case Integrator::verlet:
      // Kick-drift-kick: x moves with the half-kicked velocity; v and rho are predicted to t + dt
      // for the one evaluation there, then kicked with the mean of the two rates.
      advance(state_, h, first, stage_);
      for (std::size_t i = 0; i < stage_.x.size(); ++i) stage_.x[i] += 0.5 * h * h * first.dv[i];
      check_state(stage_, t + h);
      rates(t + h, stage_, k2_);
      next_.x = stage_.x;
      next_.v.resize(state_.v.size()), next_.rho.resize(n_);
      for (std::size_t i = 0; i < state_.v.size(); ++i)
        next_.v[i] = state_.v[i] + 0.5 * h * (first.dv[i] + k2_.dv[i]);
      for (std::size_t i = 0; i < n_; ++i) next_.rho[i] = state_.rho[i] + 0.5 * h * (first.drho[i] + k2_.drho[i]);
      break;
  }
  check_state(next_, t + h);
}

void FlowEngine::step() {
  const auto start = std::chrono::steady_clock::now();
  const double t = time();
  const Statistics before = statistics_;
  try {
    try {
      integrate(t);
    } catch (const FieldDiverged &error) {
      char when[160];
      std::snprintf(when, sizeof when, "%s: the flow diverged at t = %.6g (step %zu of %zu, dt = %.3g, method %s): ",
                    config_.name.c_str(), t, steps_taken_ + 1, total_steps_, dt_, config_.method_name.c_str());
      throw SceneError(when + std::string(error.what()), IFPM_EDOM);
    }
  } catch (...) {
    statistics_ = before;
    throw;
  }
  wrap_into_box(next_);
  std::swap(state_, next_);
  ++steps_taken_;
  // Verlet's next step starts from the rates of this one's evaluation; the others evaluate anew.
  rates_current_ = config_.integrator == Integrator::verlet;
  if (rates_current_) std::swap(*cached_rates_, k2_);
  step_seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

double FlowEngine::time() const {
  return steps_taken_ == total_steps_ ? config_.t_end : static_cast<double>(steps_taken_) * dt_;
}

}  // namespace ifpm::scene
