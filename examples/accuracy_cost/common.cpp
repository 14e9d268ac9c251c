#include "common.hpp"

#include <gsl/gsl_rng.h>
#include <sys/resource.h>

#include <algorithm>
#include <cmath>
#include <new>

namespace accuracy_cost {

void check(int status, const char *call) {
  if (status != IFPM_SUCCESS)
    throw IfpmError(std::string(call) + " failed (" + ifpm_strerror(status) + "): " + ifpm_last_error());
}

const char *layout_name(Layout layout) { return layout == Layout::uniform ? "uniform" : "random"; }

namespace {

std::size_t integer_power(std::size_t base, std::size_t exponent) {
  std::size_t result = 1;
  for (std::size_t e = 0; e < exponent; ++e) result *= base;
  return result;
}

void fill_cell_centred_grid(ParticleSetup &setup, std::size_t per_side) {
  const std::size_t dim = setup.dim;
  for (std::size_t i = 0; i < setup.n; ++i) {
    std::size_t rest = i;
    for (std::size_t d = 0; d < dim; ++d) {
      setup.positions[i * dim + d] = (static_cast<double>(rest % per_side) + 0.5) * setup.spacing;
      rest /= per_side;
    }
  }
}

void fill_random(ParticleSetup &setup) {
  std::unique_ptr<gsl_rng, void (*)(gsl_rng *)> rng(gsl_rng_alloc(gsl_rng_mt19937), gsl_rng_free);
  if (!rng) throw std::bad_alloc();
  gsl_rng_set(rng.get(), random_seed);
  for (double &coordinate : setup.positions) coordinate = setup.length * gsl_rng_uniform(rng.get());
}

}  // namespace

ParticleSetup make_unit_box_set(std::size_t dim, std::size_t nominal_n, Layout layout) {
  ParticleSetup setup;
  setup.dim = dim;
  setup.length = 1.0;
  setup.layout = layout;
  if (layout == Layout::uniform) {
    const auto per_side = static_cast<std::size_t>(
        std::max(1.0, std::round(std::pow(static_cast<double>(nominal_n), 1.0 / static_cast<double>(dim)))));
    setup.n = integer_power(per_side, dim);
    setup.spacing = 1.0 / static_cast<double>(per_side);
    setup.positions.resize(setup.n * dim);
    fill_cell_centred_grid(setup, per_side);
  } else {
    setup.n = nominal_n;
    setup.spacing = std::pow(1.0 / static_cast<double>(nominal_n), 1.0 / static_cast<double>(dim));
    setup.positions.resize(setup.n * dim);
    fill_random(setup);
  }
  setup.h = h_over_spacing * setup.spacing;
  setup.volume = 1.0 / static_cast<double>(setup.n);
  return setup;
}

ParticleSetup make_paper_1d_set(std::size_t n) {
  ParticleSetup setup;
  setup.dim = 1;
  setup.n = n;
  setup.length = 100.0;
  setup.layout = Layout::uniform;
  setup.spacing = setup.length / static_cast<double>(n - 1);
  setup.positions.resize(n);
  for (std::size_t k = 0; k < n; ++k)
    setup.positions[k] = setup.length * static_cast<double>(k) / static_cast<double>(n - 1);
  setup.h = h_over_spacing * setup.spacing;
  setup.volume = setup.spacing;
  return setup;
}

ParticlesPtr make_particles(const ParticleSetup &setup) {
  ParticlesPtr particles(ifpm_particles_alloc(setup.dim, setup.n), ifpm_particles_free);
  if (!particles) throw IfpmError(std::string("ifpm_particles_alloc failed: ") + ifpm_last_error());
  check(ifpm_particles_set_positions(particles.get(), setup.positions.data()),
        "ifpm_particles_set_positions");
  check(ifpm_particles_volumes_uniform(particles.get(), setup.volume), "ifpm_particles_volumes_uniform");
  return particles;
}

ApproxPtr make_approx(const std::string &method, std::size_t dim, double h, int threads,
                      PlanSettings settings) {
  const ifpm_approx_type *type = ifpm_approx_type_by_name(method.c_str());
  if (!type) throw IfpmError(std::string("ifpm_approx_type_by_name failed: ") + ifpm_last_error());
  KernelPtr kernel(nullptr, ifpm_kernel_free);
  if (method != "ifpm") {  // IFPM's weights do not involve the kernel
    kernel.reset(ifpm_kernel_alloc(ifpm_kernel_cubic_spline, dim, h));
    if (!kernel) throw IfpmError(std::string("ifpm_kernel_alloc failed: ") + ifpm_last_error());
  }
  ApproxPtr approx(ifpm_approx_alloc(type, dim, kernel.get()), ifpm_approx_free);
  if (!approx) throw IfpmError(std::string("ifpm_approx_alloc failed: ") + ifpm_last_error());
  check(ifpm_approx_set_param(approx.get(), IFPM_PARAM_THREADS, threads), "ifpm_approx_set_param(THREADS)");
  if (settings.order != 1)
    check(ifpm_approx_set_param(approx.get(), IFPM_PARAM_ORDER, settings.order),
          "ifpm_approx_set_param(ORDER)");
  if (settings.laplacian != IFPM_LAPLACIAN_AUTO)
    check(ifpm_approx_set_param(approx.get(), IFPM_PARAM_LAPLACIAN, settings.laplacian),
          "ifpm_approx_set_param(LAPLACIAN)");
  return approx;
}

namespace {

constexpr double pi = 3.14159265358979323846;

double one(const double *, std::size_t) {
  return 1.0;
}
void one_gradient(const double *, std::size_t dim, double *grad) {
  std::fill(grad, grad + dim, 0.0);
}
void zero_hessian(const double *, std::size_t dim, double *hess) {
  std::fill(hess, hess + hessian_components(dim), 0.0);
}

// Walks the upper triangle (a, b), b >= a, in the order of ifpm_approx_apply_hessian().
template <class Entry>
void fill_upper_triangle(std::size_t dim, double *hess, Entry &&entry) {
  std::size_t k = 0;
  for (std::size_t a = 0; a < dim; ++a)
    for (std::size_t b = a; b < dim; ++b) hess[k++] = entry(a, b);
}

double linear(const double *x, std::size_t dim) {
  double sum = 1.0;
  for (std::size_t d = 0; d < dim; ++d) sum += x[d];
  return sum;
}
void linear_gradient(const double *, std::size_t dim, double *grad) { std::fill(grad, grad + dim, 1.0); }

double quadratic(const double *x, std::size_t dim) {
  double sum = 0.0;
  for (std::size_t d = 0; d < dim; ++d) sum += x[d] * x[d];
  return sum;
}
void quadratic_gradient(const double *x, std::size_t dim, double *grad) {
  for (std::size_t d = 0; d < dim; ++d) grad[d] = 2.0 * x[d];
}
void quadratic_hessian(const double *, std::size_t dim, double *hess) {
  fill_upper_triangle(dim, hess, [](std::size_t a, std::size_t b) { return a == b ? 2.0 : 0.0; });
}

// sin(pi x) cos(pi y) cos(pi z): the first coordinate takes the sine, the others the cosine.
double smooth_factor(const double *x, std::size_t d) {
  return d == 0 ? std::sin(pi * x[0]) : std::cos(pi * x[d]);
}
double smooth_factor_derivative(const double *x, std::size_t d) {
  return d == 0 ? pi * std::cos(pi * x[0]) : -pi * std::sin(pi * x[d]);
}
double smooth(const double *x, std::size_t dim) {
  double product = 1.0;
  for (std::size_t d = 0; d < dim; ++d) product *= smooth_factor(x, d);
  return product;
}
void smooth_gradient(const double *x, std::size_t dim, double *grad) {
  for (std::size_t d = 0; d < dim; ++d) {
    grad[d] = smooth_factor_derivative(x, d);
    for (std::size_t e = 0; e < dim; ++e)
      if (e != d) grad[d] *= smooth_factor(x, e);
  }
}
// Every factor's second derivative is -pi^2 times the factor itself.
void smooth_hessian(const double *x, std::size_t dim, double *hess) {
  fill_upper_triangle(dim, hess, [&](std::size_t a, std::size_t b) {
    double entry = a == b ? -pi * pi * smooth_factor(x, a)
                          : smooth_factor_derivative(x, a) * smooth_factor_derivative(x, b);
    for (std::size_t e = 0; e < dim; ++e)
      if (e != a && e != b) entry *= smooth_factor(x, e);
    return entry;
  });
}

double paper_x(const double *x, std::size_t) {
  return x[0];
}
void paper_x_gradient(const double *, std::size_t, double *grad) {
  grad[0] = 1.0;
}
double paper_x2(const double *x, std::size_t) {
  return x[0] * x[0];
}
void paper_x2_gradient(const double *x, std::size_t, double *grad) {
  grad[0] = 2.0 * x[0];
}
void paper_x2_hessian(const double *, std::size_t, double *hess) {
  hess[0] = 2.0;
}

}  // namespace

const std::vector<TestFunction> &unit_box_functions() {
  static const std::vector<TestFunction> functions = {
      {"one", "1", one, one_gradient, zero_hessian},
      {"linear", "1+x+y+z", linear, linear_gradient, zero_hessian},
      {"quadratic", "x^2+y^2+z^2", quadratic, quadratic_gradient, quadratic_hessian},
      {"smooth", "sin(pi x)cos(pi y)cos(pi z)", smooth, smooth_gradient, smooth_hessian},
  };
  return functions;
}

const std::vector<TestFunction> &paper_functions() {
  static const std::vector<TestFunction> functions = {
      {"one", "1", one, one_gradient, zero_hessian},
      {"x", "x", paper_x, paper_x_gradient, zero_hessian},
      {"x2", "x^2", paper_x2, paper_x2_gradient, paper_x2_hessian},
  };
  return functions;
}

Field sample(const TestFunction &function, const ParticleSetup &setup) {
  Field field;
  field.values.resize(setup.n);
  field.gradients.resize(setup.n * setup.dim);
  for (std::size_t i = 0; i < setup.n; ++i) {
    const double *x = &setup.positions[i * setup.dim];
    field.values[i] = function.value(x, setup.dim);
    function.gradient(x, setup.dim, &field.gradients[i * setup.dim]);
  }
  return field;
}

SecondDerivatives sample_second_derivatives(const TestFunction &function, const ParticleSetup &setup) {
  const std::size_t components = hessian_components(setup.dim);
  SecondDerivatives exact;
  exact.hessians.resize(setup.n * components);
  exact.laplacians.resize(setup.n);
  for (std::size_t i = 0; i < setup.n; ++i) {
    double *hess = &exact.hessians[i * components];
    function.hessian(&setup.positions[i * setup.dim], setup.dim, hess);
    double trace = 0;
    for (std::size_t a = 0, k = 0; a < setup.dim; k += setup.dim - a, ++a) trace += hess[k];
    exact.laplacians[i] = trace;
  }
  return exact;
}

std::vector<char> interior_mask(const ParticleSetup &setup) {
  const std::size_t dim = setup.dim;
  std::vector<double> low(setup.positions.begin(), setup.positions.begin() + dim), high = low;
  for (std::size_t i = 0; i < setup.n; ++i)
    for (std::size_t d = 0; d < dim; ++d) {
      low[d] = std::min(low[d], setup.positions[i * dim + d]);
      high[d] = std::max(high[d], setup.positions[i * dim + d]);
    }
  const double margin = 2.0 * setup.h;
  std::vector<char> interior(setup.n, 1);
  for (std::size_t i = 0; i < setup.n; ++i)
    for (std::size_t d = 0; d < dim; ++d) {
      const double x = setup.positions[i * dim + d];
      if (x < low[d] + margin || x > high[d] - margin) interior[i] = 0;
    }
  return interior;
}

namespace {

// Accumulates per-particle errors into OperatorErrors.
struct ErrorSums {
  double interior_sum = 0, sum = 0;
  OperatorErrors errors;
  void add(double error, bool inside) {
    sum += error * error;
    errors.max = std::max(errors.max, error);
    if (!inside) return;
    interior_sum += error * error;
    errors.max_interior = std::max(errors.max_interior, error);
    ++errors.interior;
  }
  OperatorErrors finish(std::size_t n) {
    errors.rms = n ? std::sqrt(sum / static_cast<double>(n)) : 0.0;
    errors.rms_interior =
        errors.interior ? std::sqrt(interior_sum / static_cast<double>(errors.interior)) : 0.0;
    return errors;
  }
};

// The squared Frobenius norm of a symmetric matrix given by its upper triangle.
double frobenius2(const double *upper, std::size_t dim) {
  double sum = 0;
  for (std::size_t a = 0, k = 0; a < dim; ++a)
    for (std::size_t b = a; b < dim; ++b, ++k) sum += (a == b ? 1.0 : 2.0) * upper[k] * upper[k];
  return sum;
}

}  // namespace

OperatorErrors compare_hessians(const std::vector<double> &approximation, const std::vector<double> &exact,
                                std::size_t dim, const std::vector<char> &interior) {
  const std::size_t components = hessian_components(dim), n = interior.size();
  ErrorSums sums;
  std::vector<double> difference(components);
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t k = 0; k < components; ++k)
      difference[k] = approximation[i * components + k] - exact[i * components + k];
    sums.add(std::sqrt(frobenius2(difference.data(), dim)), interior[i] != 0);
  }
  return sums.finish(n);
}

OperatorErrors compare_laplacians(const std::vector<double> &approximation, const std::vector<double> &exact,
                                  const std::vector<char> &interior) {
  ErrorSums sums;
  for (std::size_t i = 0; i < interior.size(); ++i)
    sums.add(std::fabs(approximation[i] - exact[i]), interior[i] != 0);
  return sums.finish(interior.size());
}

double largest_hessian_norm(const std::vector<double> &hessians, std::size_t dim) {
  const std::size_t components = hessian_components(dim);
  double largest = 0;
  for (std::size_t i = 0; i + components <= hessians.size(); i += components)
    largest = std::max(largest, std::sqrt(frobenius2(&hessians[i], dim)));
  return largest;
}

Errors compare(const Field &approximation, const Field &exact, std::size_t dim) {
  Errors errors;
  const std::size_t n = exact.values.size();
  for (std::size_t i = 0; i < n; ++i) {
    const double value_error = std::fabs(approximation.values[i] - exact.values[i]);
    errors.mse_value += value_error * value_error;
    errors.max_value = std::max(errors.max_value, value_error);
    double grad_error2 = 0;
    for (std::size_t d = 0; d < dim; ++d) {
      const double e = approximation.gradients[i * dim + d] - exact.gradients[i * dim + d];
      grad_error2 += e * e;
    }
    errors.mse_grad += grad_error2;
    errors.max_grad = std::max(errors.max_grad, std::sqrt(grad_error2));
  }
  errors.mse_value /= static_cast<double>(n);
  errors.mse_grad /= static_cast<double>(n);
  return errors;
}

double median(std::vector<double> samples) {
  if (samples.empty()) return 0.0;
  std::sort(samples.begin(), samples.end());
  const std::size_t middle = samples.size() / 2;
  return samples.size() % 2 ? samples[middle] : 0.5 * (samples[middle - 1] + samples[middle]);
}

Repeats repeats_for(std::size_t n, int override_runs) {
  if (override_runs > 0) return {1, override_runs};
  return {1, n < 100000 ? 5 : 3};
}

TimedPlan time_init(const std::string &method, const ParticleSetup &setup, const ifpm_particles &particles,
                    int threads, Repeats repeats, PlanSettings settings) {
  TimedPlan timed;
  std::vector<double> samples;
  for (int run = 0; run < repeats.warm_up + repeats.runs; ++run) {
    timed.approx.reset();
    timed.approx = make_approx(method, setup.dim, setup.h, threads, settings);
    int status = IFPM_SUCCESS;
    const double elapsed = seconds([&] { status = ifpm_approx_init(timed.approx.get(), &particles); });
    check(status, "ifpm_approx_init");
    if (run >= repeats.warm_up) samples.push_back(elapsed);
  }
  timed.init_seconds = median(samples);
  return timed;
}

double time_apply(const ifpm_approx &approx, const std::vector<double> &f, Field &out, Repeats repeats) {
  std::vector<double> samples;
  for (int run = 0; run < repeats.warm_up + repeats.runs; ++run) {
    int status = IFPM_SUCCESS;
    const double elapsed = seconds(
        [&] { status = ifpm_approx_apply(&approx, f.data(), out.values.data(), out.gradients.data()); });
    check(status, "ifpm_approx_apply");
    if (run >= repeats.warm_up) samples.push_back(elapsed);
  }
  return median(samples);
}

double plan_bytes(const ifpm_approx &approx, std::size_t dim, int order) {
  const std::size_t weights = 1 + dim + (order == 2 ? hessian_components(dim) : 0);
  return static_cast<double>(ifpm_approx_stencil_entries(&approx)) *
         (4.0 + 8.0 * static_cast<double>(weights));
}

double peak_rss_bytes() {
  struct rusage usage {};
  if (getrusage(RUSAGE_SELF, &usage) != 0) return 0.0;
  return static_cast<double>(usage.ru_maxrss) * 1024.0;  // Linux reports kilobytes
}

}  // namespace accuracy_cost
