// What a flow reports of itself: the measures of its state (pressure, kinetic energy, largest
// speed), its errors against [exact] with PySPH's definitions, and its operation counts.
#include <algorithm>
#include <cmath>
#include <numeric>

#include "flow_engine.hpp"

namespace ifpm::scene {

double largest_speed(const std::vector<double> &v, std::size_t dim) {
  double largest2 = 0;
  for (std::size_t i = 0; i < v.size() / dim; ++i) {
    double speed2 = 0;
    for (std::size_t d = 0; d < dim; ++d) speed2 += v[i * dim + d] * v[i * dim + d];
    largest2 = std::max(largest2, speed2);
  }
  return std::sqrt(largest2);
}

std::vector<double> FlowEngine::pressure() const {
  std::vector<double> p(n_, 0.0);
  if (flow_.pressure_force)
    for (std::size_t i = 0; i < n_; ++i) p[i] = equation_of_state(state_.rho[i]);
  return p;
}

double FlowEngine::kinetic_energy() const {
  double energy = 0;
  for (std::size_t i = 0; i < n_; ++i) {
    double speed2 = 0;
    for (std::size_t d = 0; d < dim_; ++d) speed2 += state_.v[i * dim_ + d] * state_.v[i * dim_ + d];
    energy += 0.5 * mass_[i] * speed2;
  }
  return energy;
}

double FlowEngine::max_speed() const {
  return largest_speed(state_.v, dim_);
}

ifpm_scene_counts FlowEngine::operation_counts() const {
  ifpm_scene_counts counts{};
  counts.approximator_builds = statistics_.approximator_builds;
  counts.laplacian_stencil_builds = statistics_.stencil_builds;
  counts.rhs_evaluations = statistics_.rhs_evaluations;
  counts.gradient_applications = statistics_.gradient_applications;
  counts.laplacian_applications = statistics_.laplacian_applications;
  counts.stencil_applications = statistics_.stencil_applications;
  return counts;
}

FlowErrors FlowEngine::errors() {
  points_.move_to(state_.x);
  const double t = time();
  FlowErrors errors;
  if (has_exact_velocity()) {
    std::vector<double> exact(n_ * dim_);
    for (std::size_t d = 0; d < dim_; ++d) {
      exact_velocity_[d]->points_moved();
      const std::vector<double> &component = exact_velocity_[d]->evaluate(t);
      for (std::size_t i = 0; i < n_; ++i) exact[i * dim_ + d] = component[i];
    }
    double difference = 0, exact_sum = 0, largest = 0, largest_exact = 0;
    for (std::size_t i = 0; i < n_; ++i) {
      double speed2 = 0, exact2 = 0;
      for (std::size_t d = 0; d < dim_; ++d) {
        speed2 += state_.v[i * dim_ + d] * state_.v[i * dim_ + d];
        exact2 += exact[i * dim_ + d] * exact[i * dim_ + d];
      }
      const double speed = std::sqrt(speed2), exact_speed = std::sqrt(exact2);
      difference += std::fabs(speed - exact_speed), exact_sum += exact_speed;
      largest = std::max(largest, speed), largest_exact = std::max(largest_exact, exact_speed);
      errors.exact_kinetic_energy += 0.5 * mass_[i] * exact2;
    }
    // Where the exact flow is at rest the errors are absolute.
    errors.l1_velocity = difference / (exact_sum > 0 ? exact_sum : static_cast<double>(n_));
    errors.linf_velocity = std::fabs(largest - largest_exact) / (largest_exact > 0 ? largest_exact : 1.0);
  }
  if (has_exact_pressure()) {
    exact_pressure_->points_moved();
    const std::vector<double> &exact = exact_pressure_->evaluate(t);
    const std::vector<double> p = pressure();
    const double mean = std::accumulate(p.begin(), p.end(), 0.0) / static_cast<double>(n_);
    const double mean_exact = std::accumulate(exact.begin(), exact.end(), 0.0) / static_cast<double>(n_);
    double difference = 0, largest_exact = 0;
    for (std::size_t i = 0; i < n_; ++i) {
      difference += std::fabs((p[i] - mean) - (exact[i] - mean_exact));
      largest_exact = std::max(largest_exact, std::fabs(exact[i]));
    }
    errors.l1_pressure = difference / static_cast<double>(n_) / (largest_exact > 0 ? largest_exact : 1.0);
  }
  return errors;
}

}  // namespace ifpm::scene
