/* Shared helpers of the cmocka test programs. */
#ifndef IFPM_TEST_H
#define IFPM_TEST_H

#include <float.h>
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include <ifpm/ifpm.h>

#ifndef M_PI /* strict C11 (the tests check the headers under it) has no M_PI */
#define M_PI 3.14159265358979323846
#endif

/* cmocka 1.1.5 has no double comparison (assert_float_equal casts to float): |a - b| <= tol,
   with the values printed on failure. NaN never passes. */
#define IFPM_ASSERT_NEAR(a, b, tol)                                                         \
  do {                                                                                      \
    const double ifpm_a_ = (a), ifpm_b_ = (b), ifpm_tol_ = (tol);                           \
    if (!(fabs(ifpm_a_ - ifpm_b_) <= ifpm_tol_))                                            \
      fail_msg("%s = %.17g, %s = %.17g: |difference| %.3g > %.3g", #a, ifpm_a_, #b, ifpm_b_, \
               fabs(ifpm_a_ - ifpm_b_), ifpm_tol_);                                         \
  } while (0)

/* |a - b| <= rel * max(|b|, floor): a relative tolerance with a floor for values near 0. */
#define IFPM_ASSERT_REL(a, b, rel, floor_) \
  IFPM_ASSERT_NEAR((a), (b), (rel) * fmax(fabs((double)(b)), (floor_)))

/* A count within a bound, both printed on failure: bounds on how many particles are flagged
   are stated with the count measured when the bound was set (see the caller's comment). */
#define IFPM_ASSERT_AT_MOST(count, bound)                                                     \
  do {                                                                                        \
    const size_t ifpm_count_ = (count), ifpm_bound_ = (bound);                                \
    if (!(ifpm_count_ <= ifpm_bound_)) fail_msg("%s = %zu > %zu", #count, ifpm_count_, ifpm_bound_); \
  } while (0)

/* value < bound, both printed on failure: error bounds stated with the value measured when the
   bound was set (see the caller's comment). NaN never passes. */
#define IFPM_ASSERT_BELOW(value, bound)                                                          \
  do {                                                                                           \
    const double ifpm_value_ = (value), ifpm_bound_ = (bound);                                   \
    if (!(ifpm_value_ < ifpm_bound_)) fail_msg("%s = %.6g, must be below %.6g", #value, ifpm_value_, ifpm_bound_); \
  } while (0)

#define IFPM_ASSERT_OK(call)                                                            \
  do {                                                                                  \
    int ifpm_rc_ = (call);                                                              \
    if (ifpm_rc_ != IFPM_SUCCESS)                                                       \
      fail_msg("%s returned %d (%s): %s", #call, ifpm_rc_, ifpm_strerror(ifpm_rc_),     \
               ifpm_last_error());                                                      \
  } while (0)

/* Deterministic uniform numbers in [0, 1) (SplitMix64), identical on every platform. */
static inline double test_uniform(uint64_t *state) {
  uint64_t z = (*state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  z ^= z >> 31;
  return (double)(z >> 11) * 0x1.0p-53;
}

/* n random points in [0, side)^dim, point-major; caller frees. */
static inline double *test_random_points(size_t n, size_t dim, double side, uint64_t seed) {
  double *x = malloc(n * dim * sizeof *x);
  for (size_t e = 0; e < n * dim; ++e) x[e] = side * test_uniform(&seed);
  return x;
}

/* The points of a regular grid of side^dim points on [0, 1]^dim (n = side^dim), point-major,
   the first axis fastest; caller frees. */
static inline double *test_grid_points(size_t dim, size_t side, size_t *n) {
  *n = 1;
  for (size_t d = 0; d < dim; ++d) *n *= side;
  double *x = malloc(*n * dim * sizeof *x);
  for (size_t i = 0; i < *n; ++i)
    for (size_t d = 0, rest = i; d < dim; ++d, rest /= side)
      x[i * dim + d] = (double)(rest % side) / (double)(side - 1);
  return x;
}

/* The linear field the reproduction tests use, 1.5 + TEST_SLOPE . x, and its gradient. */
static const double TEST_SLOPE[3] = {2.0, -3.0, 0.5};
static inline double test_linear_at(const double *x, size_t dim) {
  double f = 1.5;
  for (size_t d = 0; d < dim; ++d) f += TEST_SLOPE[d] * x[d];
  return f;
}

/* f = sin(2x + 0.5) cos(1.5y) exp(0.7z) on the first dim coordinates, its gradient and Hessian
   (upper triangle, row by row): the smooth field of the order-2 tests. */
static inline double test_smooth_at(const double *x, size_t dim, double *grad, double *hess) {
  const double X = x[0], Y = dim > 1 ? x[1] : 0, Z = dim > 2 ? x[2] : 0;
  const double s = sin(2 * X + 0.5), c = cos(2 * X + 0.5), cy = cos(1.5 * Y), sy = sin(1.5 * Y),
               ez = exp(0.7 * Z);
  const double g[3] = {2 * c * cy * ez, -1.5 * s * sy * ez, 0.7 * s * cy * ez};
  const double H[3][3] = {{-4 * s * cy * ez, -3 * c * sy * ez, 1.4 * c * cy * ez},
                          {-3 * c * sy * ez, -2.25 * s * cy * ez, -1.05 * s * sy * ez},
                          {1.4 * c * cy * ez, -1.05 * s * sy * ez, 0.49 * s * cy * ez}};
  for (size_t a = 0, e = 0; a < dim; ++a) {
    grad[a] = g[a];
    for (size_t b = a; b < dim; ++b, ++e) hess[e] = H[a][b];
  }
  return s * cy * ez;
}

/* A set of n particles at x with uniform volume v (v <= 0: keep the default 1). */
static inline ifpm_particles *test_particles(size_t dim, size_t n, const double *x, double v) {
  ifpm_particles *p = ifpm_particles_alloc(dim, n);
  assert_non_null(p);
  IFPM_ASSERT_OK(ifpm_particles_set_positions(p, x));
  if (v > 0) IFPM_ASSERT_OK(ifpm_particles_volumes_uniform(p, v));
  return p;
}

/* The fixture the cases build, "particles, kernel, approximator, init", in one call:
     ifpm_approx *a = test_fixture((test_setup){.method = "fpm", .dim = 2, .h = 1.2 * dx,
                                                .n = n, .x = x, .volume = dx * dx});
   Fields left out take the library's defaults: kernel NULL is the cubic spline, h <= 0 no
   kernel at all (ifpm needs none), threads 0 OpenMP's default, order 0 the default (1),
   volume <= 0 the default 1; targets non-null plans at the m points targets (init_targets)
   instead of at the particles. The particles and the kernel are freed before returning: the
   approximator keeps copies of both. */
typedef struct {
  const char *method;
  size_t dim;
  const ifpm_kernel_type *kernel;
  double h;
  int threads, order;
  size_t n;
  const double *x;
  double volume;
  const double *targets;
  size_t m;
} test_setup;

/* An approximator of s.method with s's kernel, threads and order, not yet initialised. */
static inline ifpm_approx *test_fixture_alloc(test_setup s) {
  ifpm_kernel *k = NULL;
  if (s.h > 0) {
    k = ifpm_kernel_alloc(s.kernel ? s.kernel : ifpm_kernel_cubic_spline, s.dim, s.h);
    assert_non_null(k);
  }
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_type_by_name(s.method), s.dim, k);
  ifpm_kernel_free(k);
  if (!a) fail_msg("ifpm_approx_alloc(%s, %zu): %s", s.method, s.dim, ifpm_last_error());
  if (s.threads) IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_THREADS, s.threads));
  if (s.order) IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_ORDER, s.order));
  return a;
}

/* test_fixture_alloc's approximator, initialised on the s.n particles at s.x. */
static inline ifpm_approx *test_fixture(test_setup s) {
  ifpm_approx *a = test_fixture_alloc(s);
  ifpm_particles *p = test_particles(s.dim, s.n, s.x, s.volume);
  IFPM_ASSERT_OK(s.targets ? ifpm_approx_init_targets(a, p, s.targets, s.m) : ifpm_approx_init(a, p));
  ifpm_particles_free(p);
  return a;
}

/* Approximator of the named method, initialised on p; kernel may be NULL for ifpm. */
static inline ifpm_approx *test_approx(const char *method, const ifpm_kernel *k,
                                       const ifpm_particles *p) {
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_type_by_name(method), ifpm_particles_dim(p), k);
  assert_non_null(a);
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  return a;
}

#endif
