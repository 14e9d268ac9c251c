/* IFPM of order 2 stays exact for quadratics where rounding allows it, or flags the row: random
   points on a line, whose nearest neighbours come within a tiny fraction of the spacing of each
   other, and regular grids, whose nearest sets cut shells of equidistant points. */
#include "ifpm_test.h"

/* The flags that say a row is not of full order; STENCIL_REPAIRED alone is. */
static const unsigned not_full_order =
    IFPM_FLAG_ILL_CONDITIONED | IFPM_FLAG_REDUCED_ORDER | IFPM_FLAG_ISOLATED;

/* q(x) = 0.3 + 1.7 x - 0.6 y + 0.4 z + (1.3 x^2 - 0.8 y^2 + 0.5 z^2) / 2 + 0.9 xy - 0.7 xz + 0.2 yz,
   its gradient and Hessian (upper triangle, row by row) on the first dim coordinates. */
static const double q_linear[3] = {1.7, -0.6, 0.4};
static const double q_hessian[3][3] = {{1.3, 0.9, -0.7}, {0.9, -0.8, 0.2}, {-0.7, 0.2, 0.5}};

static double quadratic_at(const double *x, size_t dim, double *grad, double *hess) {
  double f = 0.3;
  for (size_t a = 0; a < dim; ++a) {
    f += q_linear[a] * x[a];
    grad[a] = q_linear[a];
    for (size_t b = 0; b < dim; ++b) {
      f += 0.5 * q_hessian[a][b] * x[a] * x[b];
      grad[a] += q_hessian[a][b] * x[b];
    }
  }
  for (size_t a = 0, e = 0; a < dim; ++a)
    for (size_t b = a; b < dim; ++b, ++e) hess[e] = q_hessian[a][b];
  return f;
}

/* An IFPM approximator of order 2 initialised on the n points x (caller frees both). */
static ifpm_approx *order2_plan(size_t dim, size_t n, const double *x, ifpm_particles **p) {
  *p = test_particles(dim, n, x, 0);
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_ifpm, dim, NULL);
  assert_non_null(a);
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_ORDER, 2));
  IFPM_ASSERT_OK(ifpm_approx_init(a, *p));
  return a;
}

/* Errors of one plan on one field at every row. */
typedef struct {
  double value, grad, hess, laplacian;        /* largest errors over the rows of full order */
  double hess_rms_interior;                   /* RMS of the largest Hessian entry error, interior */
  size_t not_full, repaired;                  /* rows flagged not of full order; STENCIL_REPAIRED */
  double value_scale, grad_scale, hess_scale; /* largest exact |value|, |gradient entry|, |Hessian entry| */
  double f_scale;                             /* largest |f| */
} plan_errors;

typedef double (*field)(const double *x, size_t dim, double *grad, double *hess);

/* interior: particles at least `margin` inside the unit box in every coordinate. */
static plan_errors measure(ifpm_approx *a, size_t dim, size_t n, const double *x, field fn, double margin) {
  const size_t nh = dim * (dim + 1) / 2;
  double *f = malloc(n * sizeof *f), *value = malloc(n * sizeof *value),
         *grad = malloc(n * dim * sizeof *grad), *hess = malloc(n * nh * sizeof *hess),
         *lap = malloc(n * sizeof *lap);
  unsigned *flags = malloc(n * sizeof *flags);
  double exact_grad[3], exact_hess[6];
  plan_errors e = {0};
  for (size_t i = 0; i < n; ++i) {
    f[i] = fn(&x[i * dim], dim, exact_grad, exact_hess);
    e.f_scale = fmax(e.f_scale, fabs(f[i]));
  }
  IFPM_ASSERT_OK(ifpm_approx_apply(a, f, value, grad));
  IFPM_ASSERT_OK(ifpm_approx_apply_hessian(a, f, hess));
  IFPM_ASSERT_OK(ifpm_approx_apply_laplacian(a, f, lap));
  IFPM_ASSERT_OK(ifpm_approx_diagnostics(a, NULL, flags));
  double interior_sum = 0;
  size_t interior = 0;
  for (size_t i = 0; i < n; ++i) {
    const double exact = fn(&x[i * dim], dim, exact_grad, exact_hess);
    double trace = 0, hess_error = 0;
    e.value_scale = fmax(e.value_scale, fabs(exact));
    for (size_t d = 0; d < dim; ++d) e.grad_scale = fmax(e.grad_scale, fabs(exact_grad[d]));
    for (size_t k = 0; k < nh; ++k) e.hess_scale = fmax(e.hess_scale, fabs(exact_hess[k]));
    for (size_t d = 0, k = 0; d < dim; k += dim - d, ++d) trace += exact_hess[k];
    for (size_t k = 0; k < nh; ++k) hess_error = fmax(hess_error, fabs(hess[i * nh + k] - exact_hess[k]));
    int inside = 1;
    for (size_t d = 0; d < dim; ++d) inside &= x[i * dim + d] >= margin && x[i * dim + d] <= 1 - margin;
    if (inside) {
      interior_sum += hess_error * hess_error;
      ++interior;
    }
    e.repaired += (flags[i] & IFPM_FLAG_STENCIL_REPAIRED) != 0;
    if (flags[i] & not_full_order) {
      ++e.not_full;
      continue;
    }
    e.value = fmax(e.value, fabs(value[i] - exact));
    for (size_t d = 0; d < dim; ++d) e.grad = fmax(e.grad, fabs(grad[i * dim + d] - exact_grad[d]));
    e.hess = fmax(e.hess, hess_error);
    e.laplacian = fmax(e.laplacian, fabs(lap[i] - trace));
  }
  e.hess_rms_interior = interior ? sqrt(interior_sum / (double)interior) : 0;
  free(f), free(value), free(grad), free(hess), free(lap), free(flags);
  return e;
}

/* The contract on a quadratic: rows of full order are exact to 1e-9 relative to the largest exact
   value, gradient entry and Hessian entry, the Hessian and Laplacian plus what the rounding of f
   alone costs a second difference at the mean spacing, 100 eps max|f| / spacing^2 (the
   tolerance of accuracy_cost --check: 2.2e-4 at 10^5 points on [0, 1], where no stencil of
   nearby points can do better than about eps / spacing^2 = 2.2e-6). */
static void assert_quadratic_contract(const char *what, const plan_errors *e, double spacing) {
  const double rounding = 100 * DBL_EPSILON * e->f_scale / (spacing * spacing);
  const double hess_tolerance = 1e-9 * e->hess_scale + rounding;
  print_message(
      "%s: largest errors value %.3g, gradient %.3g, Hessian %.3g, Laplacian %.3g (allowed %.3g); "
      "%zu repaired, %zu not of full order\n",
      what, e->value, e->grad, e->hess, e->laplacian, hess_tolerance, e->repaired, e->not_full);
  if (!(e->value <= 1e-9 * e->value_scale)) fail_msg("%s: value error %.3g", what, e->value);
  if (!(e->grad <= 1e-9 * e->grad_scale)) fail_msg("%s: gradient error %.3g", what, e->grad);
  if (!(e->hess <= hess_tolerance)) fail_msg("%s: Hessian error %.3g > %.3g", what, e->hess, hess_tolerance);
  if (!(e->laplacian <= 2 * hess_tolerance))
    fail_msg("%s: Laplacian error %.3g > %.3g", what, e->laplacian, 2 * hess_tolerance);
}

/* Random points on [0, 1], as accuracy_cost draws them (uniform numbers of 32 bits, so that at
   10^5 points two of them may coincide) and with 53 bits. Measured when written: while the
   nearest set was kept whenever its cond was below STENCIL_COND, the largest Hessian error at
   10^3 + 1 points (32 bits) was 4.5e-7 against 6.0e-8 allowed, nothing flagged (accuracy_cost's
   x^2: 1.8e-7, 1.1e-5 and 4.5e-3 at 10^3 + 1, 10^4 + 1 and 10^5 + 1 points, against 2.4e-8,
   2.2e-6 and 2.2e-4); with the Hessian gain measured, 5.7e-9, 5.3e-7 and 8.8e-5 (32 bits) and
   4.3e-9, 6.4e-7 and 6.8e-5 (53 bits) against 6.0e-8, 5.9e-6 and 5.9e-4, every row of full
   order, about half of them repaired. */
static void test_random_line_is_exact_for_quadratics(void **state) {
  (void)state;
  const size_t counts[3] = {1001, 10001, 100001};
  for (int bits = 32; bits <= 53; bits += 21)
    for (int c = 0; c < 3; ++c) {
      const size_t n = counts[c];
      double *x = test_random_points(n, 1, 1.0, 2024 + (uint64_t)c);
      if (bits == 32)
        for (size_t i = 0; i < n; ++i) x[i] = floor(x[i] * 0x1.0p32) * 0x1.0p-32;
      ifpm_particles *p;
      ifpm_approx *a = order2_plan(1, n, x, &p);
      const plan_errors e = measure(a, 1, n, x, quadratic_at, 0);
      char what[64];
      snprintf(what, sizeof what, "1D random, %d bits, n = %zu", bits, n);
      assert_quadratic_contract(what, &e, 1.0 / (double)n);
      assert_int_equal(e.not_full, 0);
      ifpm_approx_free(a);
      ifpm_particles_free(p);
      free(x);
    }
}

/* Two particles at one point: a third particle whose nearest set holds both has a singular
   system; the particles themselves see each other at offset 0. Every row stays exact. */
static void test_coincident_pair_on_a_line(void **state) {
  (void)state;
  const size_t n = 2001;
  double *x = test_random_points(n, 1, 1.0, 77);
  x[1000] = x[999];
  ifpm_particles *p;
  ifpm_approx *a = order2_plan(1, n, x, &p);
  const plan_errors e = measure(a, 1, n, x, quadratic_at, 0);
  assert_quadratic_contract("1D random with a coincident pair", &e, 1.0 / (double)n);
  assert_int_equal(e.not_full, 0);
  assert_true(e.repaired > 0);
  ifpm_approx_free(a);
  ifpm_particles_free(p);
  free(x);
}

/* A cell-centred grid of side^dim points on [0, 1]^dim, the first axis fastest. */
static double *cell_grid(size_t dim, size_t side, size_t *n) {
  *n = 1;
  for (size_t d = 0; d < dim; ++d) *n *= side;
  double *x = malloc(*n * dim * sizeof *x);
  for (size_t i = 0; i < *n; ++i)
    for (size_t d = 0, rest = i; d < dim; ++d, rest /= side)
      x[i * dim + d] = ((double)(rest % side) + 0.5) / (double)side;
  return x;
}

/* Grids: quadratics exact everywhere; the nearest m of an interior node cut a shell of
   equidistant neighbours (2 of the 4 diagonals in 2D, 4 of the 12 edge neighbours in 3D), and the
   whole shell joins the stencil (2D: the average of the exact fits over the choices, 3D: least
   squares), so that no row but the outer layer's in 3D (whose shells are one-sided) is repaired
   and the Hessian of a smooth field converges at second order in the interior (symmetric
   stencils). Measured when written (interior: 0.2 from the faces; sides 20 and 40 in 2D, 10 and
   20 in 3D): interior Hessian RMS 2D 1.0e-2 -> 2.5e-3, 3D 3.3e-2 -> 8.3e-3 (order 2.00 both);
   repaired 2D none, 3D 488 and 2168 (the outer layer). With the nearest m taken by index, 2D
   0.163 -> 0.082 (order 0.99), 43 and 137 repaired. */
static void test_grids_fit_whole_shells(void **state) {
  (void)state;
  const size_t sides[2][2] = {{20, 40}, {10, 20}};
  for (size_t dim = 2; dim <= 3; ++dim) {
    double rms[2];
    for (int level = 0; level < 2; ++level) {
      const size_t side = sides[dim - 2][level];
      size_t n;
      double *x = cell_grid(dim, side, &n);
      ifpm_particles *p;
      ifpm_approx *a = order2_plan(dim, n, x, &p);
      char what[64];
      snprintf(what, sizeof what, "%zuD grid, side %zu", dim, side);
      const plan_errors q = measure(a, dim, n, x, quadratic_at, 0);
      assert_quadratic_contract(what, &q, 1.0 / (double)side);
      assert_int_equal(q.not_full, 0);
      /* only the outer layer's rows may be repaired (their shells are one-sided; 2D: none) */
      size_t boundary = n, inner = 1;
      for (size_t d = 0; d < dim; ++d) inner *= side - 2;
      boundary -= inner;
      IFPM_ASSERT_AT_MOST(q.repaired, dim == 2 ? 0 : boundary);
      const plan_errors s = measure(a, dim, n, x, test_smooth_at, 0.2);
      rms[level] = s.hess_rms_interior;
      ifpm_approx_free(a);
      ifpm_particles_free(p);
      free(x);
    }
    const double order = log(rms[0] / rms[1]) / log(2.0);
    print_message("%zuD grid: interior Hessian RMS %.3g -> %.3g, order %.2f\n", dim, rms[0], rms[1], order);
    if (!(order >= 1.7)) fail_msg("%zuD grid: interior Hessian order %.2f < 1.7", dim, order);
  }
}

/* The grid's weights do not depend on the order in which the particles are numbered: ties in
   the nearest set are taken as whole shells, not by index. A permuted grid gives each node the
   same Hessian of a smooth field to rounding. */
static void test_grid_numbering_does_not_matter(void **state) {
  (void)state;
  const size_t dim = 3, side = 8, nh = 6;
  size_t n;
  double *x = cell_grid(dim, side, &n);
  double *y = malloc(n * dim * sizeof *y);
  size_t *perm = malloc(n * sizeof *perm);
  for (size_t i = 0; i < n; ++i) perm[i] = (i * 131 + 7) % n; /* 131 is prime to 512 */
  for (size_t i = 0; i < n; ++i)
    for (size_t d = 0; d < dim; ++d) y[i * dim + d] = x[perm[i] * dim + d];
  ifpm_particles *p, *q;
  ifpm_approx *a = order2_plan(dim, n, x, &p), *b = order2_plan(dim, n, y, &q);
  double *f = malloc(n * sizeof *f), *g = malloc(n * sizeof *g), *ha = malloc(n * nh * sizeof *ha),
         *hb = malloc(n * nh * sizeof *hb), grad[3], hess[6];
  for (size_t i = 0; i < n; ++i) f[i] = test_smooth_at(&x[i * dim], dim, grad, hess);
  for (size_t i = 0; i < n; ++i) g[i] = f[perm[i]];
  IFPM_ASSERT_OK(ifpm_approx_apply_hessian(a, f, ha));
  IFPM_ASSERT_OK(ifpm_approx_apply_hessian(b, g, hb));
  for (size_t i = 0; i < n; ++i) {
    int interior = 1; /* a face node's repair may pick among equidistant candidates by index */
    for (size_t d = 0; d < dim; ++d) interior &= x[perm[i] * dim + d] > 2.0 / (double)side;
    for (size_t d = 0; d < dim; ++d) interior &= x[perm[i] * dim + d] < 1 - 2.0 / (double)side;
    if (!interior) continue;
    for (size_t k = 0; k < nh; ++k) IFPM_ASSERT_NEAR(hb[i * nh + k], ha[perm[i] * nh + k], 1e-9);
  }
  ifpm_approx_free(a), ifpm_approx_free(b);
  ifpm_particles_free(p), ifpm_particles_free(q);
  free(x), free(y), free(perm), free(f), free(g), free(ha), free(hb);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_random_line_is_exact_for_quadratics),
      cmocka_unit_test(test_coincident_pair_on_a_line),
      cmocka_unit_test(test_grids_fit_whole_shells),
      cmocka_unit_test(test_grid_numbering_does_not_matter),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
