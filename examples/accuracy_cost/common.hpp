// Shared pieces of the accuracy/cost report: particle layouts, test functions, handles of the
// public C API with error checks, timing and error measures. Everything here goes through
// <ifpm/ifpm.h> only, exactly as a user comparing the methods would.
#ifndef ACCURACY_COST_COMMON_HPP
#define ACCURACY_COST_COMMON_HPP

#include <chrono>
#include <cstddef>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <ifpm/ifpm.h>

namespace accuracy_cost {

// Any failing library call becomes an IfpmError carrying ifpm_last_error(); the driver catches
// it per configuration, reports it and goes on with the next one.
struct IfpmError : std::runtime_error {
  using std::runtime_error::runtime_error;
};
void check(int status, const char *call);

using ParticlesPtr = std::unique_ptr<ifpm_particles, void (*)(ifpm_particles *)>;
using KernelPtr = std::unique_ptr<ifpm_kernel, void (*)(ifpm_kernel *)>;
using ApproxPtr = std::unique_ptr<ifpm_approx, void (*)(ifpm_approx *)>;

enum class Layout { uniform, random };
const char *layout_name(Layout layout);

// A particle set as the benchmark builds it, before it is handed to the library.
struct ParticleSetup {
  std::size_t dim = 0;
  std::size_t n = 0;
  double length = 1.0;  // the box is [0, length]^dim
  Layout layout = Layout::uniform;
  std::vector<double> positions;  // n*dim, point-major
  double spacing = 0;             // mean particle spacing
  double h = 0;                   // smoothing length, 1.2 * spacing
  double volume = 0;              // every particle's volume
};

// Fixed seed of the random layouts: every run of the benchmark sees the same particles.
constexpr unsigned long random_seed = 20240501;
// h = 1.2 * mean spacing, as in the paper (about 18 neighbours within 2h in 2D).
constexpr double h_over_spacing = 1.2;

// [0,1]^dim with about `nominal_n` particles. Uniform: a cell-centred grid of m^dim points,
// m = round(nominal_n^(1/dim)), so spacing 1/m and volume 1/n = box volume / n exactly.
// Random: nominal_n points uniform in the box (GSL mt19937, random_seed), spacing (1/n)^(1/dim).
ParticleSetup make_unit_box_set(std::size_t dim, std::size_t nominal_n, Layout layout);

// The paper's 1D setting (Table 4, Fig. 3/4): x_k = 100 k/(n-1), k = 0..n-1, V = dx, h = 1.2 dx.
ParticleSetup make_paper_1d_set(std::size_t n);

ParticlesPtr make_particles(const ParticleSetup &setup);

// What a plan is asked for besides its method: the Taylor order (IFPM_PARAM_ORDER, 1 or 2) and
// the operator of ifpm_approx_apply_laplacian() (IFPM_PARAM_LAPLACIAN).
struct PlanSettings {
  int order = 1;
  int laplacian = IFPM_LAPLACIAN_AUTO;
};

// An approximator of `method` ("sph", "fpm", "ifpm") with the cubic spline kernel of smoothing
// length h (IFPM needs no kernel) and `threads` OpenMP threads. Not yet initialised.
ApproxPtr make_approx(const std::string &method, std::size_t dim, double h, int threads,
                      PlanSettings settings = {});

struct TestFunction {
  const char *id;       // short name used in the CSV
  const char *formula;  // what it is, for humans
  double (*value)(const double *x, std::size_t dim);
  void (*gradient)(const double *x, std::size_t dim, double *grad);
  // dim(dim+1)/2 components, the upper triangle row by row as ifpm_approx_apply_hessian() writes it
  void (*hessian)(const double *x, std::size_t dim, double *hess);
};
// On [0,1]^dim: one, linear 1+x+y+z, quadratic x^2+y^2+z^2, smooth sin(pi x)cos(pi y)cos(pi z).
const std::vector<TestFunction> &unit_box_functions();
// The paper's Table 4 fields on [0,100]: 1, x, x^2.
const std::vector<TestFunction> &paper_functions();

struct Field {
  std::vector<double> values;     // n
  std::vector<double> gradients;  // n*dim
};
Field sample(const TestFunction &function, const ParticleSetup &setup);

// The exact second derivatives at the particles.
struct SecondDerivatives {
  std::vector<double> hessians;    // n * dim(dim+1)/2, upper triangle row by row
  std::vector<double> laplacians;  // n, the Hessians' traces
};
SecondDerivatives sample_second_derivatives(const TestFunction &function, const ParticleSetup &setup);

constexpr std::size_t hessian_components(std::size_t dim) {
  return dim * (dim + 1) / 2;
}

// The particles at least the support radius 2h inside the particles' bounding box (not the box:
// on a random set the outermost particle may lie more than 2h from the face, and it is a face
// particle all the same): the rows whose stencils (kernel support, IFPM's nearest sets, the
// Laplacians' candidates) are not cut by the boundary, barring holes in the cloud.
std::vector<char> interior_mask(const ParticleSetup &setup);

// Mean over particles of the squared error, and the largest error; for the gradient the
// error of a particle is the Euclidean norm of its error vector.
struct Errors {
  double mse_value = 0, max_value = 0, mse_grad = 0, max_grad = 0;
};
Errors compare(const Field &approximation, const Field &exact, std::size_t dim);

// Error of a second-derivative output, as root mean square and largest value over the interior
// particles (interior_mask) and over all. A particle's error is the Frobenius norm of its
// Hessian's error matrix (the off-diagonal entries count twice), or |error| of its Laplacian.
struct OperatorErrors {
  double rms_interior = 0, max_interior = 0, rms = 0, max = 0;
  std::size_t interior = 0;  // particles in the interior
};
OperatorErrors compare_hessians(const std::vector<double> &approximation, const std::vector<double> &exact,
                                std::size_t dim, const std::vector<char> &interior);
OperatorErrors compare_laplacians(const std::vector<double> &approximation, const std::vector<double> &exact,
                                  const std::vector<char> &interior);
// The largest Frobenius norm of the exact Hessians: the scale a relative Hessian error refers to.
double largest_hessian_norm(const std::vector<double> &hessians, std::size_t dim);

using Clock = std::chrono::steady_clock;
template <class Work>
double seconds(Work &&work) {
  const Clock::time_point start = Clock::now();
  work();
  return std::chrono::duration<double>(Clock::now() - start).count();
}
double median(std::vector<double> samples);

// How a median is taken: `runs` timed runs after `warm_up` untimed ones.
struct Repeats {
  int warm_up = 1, runs = 5;
};
// One warm-up, then 5 runs below 10^5 particles and 3 from there on; a positive `override_runs`
// (--repeats) gives that many runs instead.
Repeats repeats_for(std::size_t n, int override_runs);

// Initialises a fresh approximator warm_up + runs times (the previous one freed first, so only
// one plan is alive) and returns the last one with the median init time.
struct TimedPlan {
  ApproxPtr approx{nullptr, ifpm_approx_free};
  double init_seconds = 0;
};
TimedPlan time_init(const std::string &method, const ParticleSetup &setup, const ifpm_particles &particles,
                    int threads, Repeats repeats, PlanSettings settings = {});

// Median of one value+gradient apply into `out`.
double time_apply(const ifpm_approx &approx, const std::vector<double> &f, Field &out, Repeats repeats);

// Median of one apply of `operation` (a call of the library returning its status).
template <class Operation>
double time_operation(Operation &&operation, const char *call, Repeats repeats) {
  std::vector<double> samples;
  for (int run = 0; run < repeats.warm_up + repeats.runs; ++run) {
    int status = IFPM_SUCCESS;
    const double elapsed = seconds([&] { status = operation(); });
    check(status, call);
    if (run >= repeats.warm_up) samples.push_back(elapsed);
  }
  return median(samples);
}

// Bytes of the plan's weights and indices: entries * (4 + 8 * weights per entry), dim+1 weights
// at order 1 and 1 + dim + dim(dim+1)/2 at order 2.
double plan_bytes(const ifpm_approx &approx, std::size_t dim, int order = 1);
// Peak resident set of the process so far (getrusage).
double peak_rss_bytes();

}  // namespace accuracy_cost

#endif
