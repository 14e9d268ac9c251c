/* IFPM_PARAM_ORDER = 2: FPM and IFPM recover value, gradient and Hessian exactly for every
   quadratic, at every particle (faces and corners of the box included) and at target points;
   their measured convergence on random particles for a smooth field; apply_many and owned-first
   plans at order 2 as at order 1; SPH refuses order 2; ifpm_approx_apply_hessian's errors. */
#include "ifpm_test.h"

static const char *const methods[] = {"fpm", "ifpm"};

/* FPM of order 2 needs a wider support than order 1: with the cubic spline at h = 1.2 dx a few
   random particles (2 of 400 in 2D, 1 of 1000 in 3D) have too few neighbours on one side for
   the 6 or 10 moments and fall back (ILL_CONDITIONED); at h = 1.6 dx none did, corners included,
   with condition numbers up to 1e4. */
static const double fpm_h_factor = 1.6;

static size_t hessian_size(size_t dim) {
  return dim * (dim + 1) / 2;
}

/* A quadratic q(x) = c + b.x + x^T A x / 2 with coefficients of order 1 drawn from seed. */
typedef struct {
  double c, b[3], A[3][3];
} quadratic;

static quadratic random_quadratic(uint64_t seed) {
  quadratic q;
  q.c = 2 * test_uniform(&seed) - 1;
  for (int a = 0; a < 3; ++a) {
    q.b[a] = 4 * test_uniform(&seed) - 2;
    for (int b = a; b < 3; ++b) q.A[a][b] = q.A[b][a] = 4 * test_uniform(&seed) - 2;
  }
  return q;
}

static double quadratic_at(const quadratic *q, const double *x, size_t dim, double *grad, double *hess) {
  double f = q->c;
  for (size_t a = 0; a < dim; ++a) {
    f += q->b[a] * x[a];
    if (grad) grad[a] = q->b[a];
    for (size_t b = 0; b < dim; ++b) {
      f += 0.5 * q->A[a][b] * x[a] * x[b];
      if (grad) grad[a] += q->A[a][b] * x[b];
    }
  }
  if (hess)
    for (size_t a = 0, e = 0; a < dim; ++a)
      for (size_t b = a; b < dim; ++b, ++e) hess[e] = q->A[a][b];
  return f;
}

/* An approximator of method at order 2, the cubic spline at h = h_factor * dx (not initialised). */
static ifpm_approx *order2_approx(const char *method, size_t dim, double h) {
  return test_fixture_alloc((test_setup){.method = method, .dim = dim, .h = h, .order = 2});
}

/* n random points in the unit box, followed by its 2^dim corners and (2D, 3D) the centres of
   its 2 dim faces, which the random points rarely come near. Returns the total count. */
static double *box_points(size_t dim, size_t n_random, uint64_t seed, size_t *n) {
  const size_t corners = (size_t)1 << dim, faces = dim == 1 ? 0 : 2 * dim; /* 1D: faces are corners */
  *n = n_random + corners + faces;
  double *x = malloc(*n * dim * sizeof *x);
  for (size_t e = 0; e < n_random * dim; ++e) x[e] = test_uniform(&seed);
  /* 1D: a jittered row instead, (i + 0.1 + 0.8 u) / n. Uniform points on a line come within
     1e-4 dx of each other, and a Hessian from such a stencil amplifies the rounding of f by
     (dx / gap)^2, beyond the 1e-9 asserted here. */
  if (dim == 1)
    for (size_t i = 0; i < n_random; ++i)
      x[i] = ((double)i + 0.1 + 0.8 * test_uniform(&seed)) / (double)n_random;
  for (size_t c = 0; c < corners; ++c)
    for (size_t d = 0; d < dim; ++d) x[(n_random + c) * dim + d] = (double)((c >> d) & 1);
  for (size_t f = 0; f < faces; ++f)
    for (size_t d = 0; d < dim; ++d)
      x[(n_random + corners + f) * dim + d] = d == f / 2 ? (double)(f % 2) : 0.5;
  return x;
}


/* Plan a at m rows evaluating at y (m*dim) from the n sources x, then checks value, gradient and
   Hessian of three quadratics at every row to 1e-9 relative to the largest exact value,
   gradient and Hessian entry; no row may be degenerate. */
static void assert_exact_for_quadratics(const char *what, ifpm_approx *a, size_t dim, const double *x,
                                        size_t n, const double *y, size_t m) {
  const size_t nh = hessian_size(dim);
  double *f = malloc(n * sizeof *f), *value = malloc(m * sizeof *value),
         *grad = malloc(m * dim * sizeof *grad);
  double *hess = malloc(m * nh * sizeof *hess);
  unsigned *flags = malloc(m * sizeof *flags);
  IFPM_ASSERT_OK(ifpm_approx_diagnostics(a, NULL, flags));
  for (size_t i = 0; i < m; ++i)
    if (flags[i] & (IFPM_FLAG_ILL_CONDITIONED | IFPM_FLAG_REDUCED_ORDER | IFPM_FLAG_ISOLATED))
      fail_msg("%s %s %zuD: row %zu is degenerate (flags 0x%x)", what, ifpm_approx_name(a), dim, i, flags[i]);
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    const quadratic q = random_quadratic(seed);
    for (size_t j = 0; j < n; ++j) f[j] = quadratic_at(&q, &x[j * dim], dim, NULL, NULL);
    IFPM_ASSERT_OK(ifpm_approx_apply(a, f, value, grad));
    IFPM_ASSERT_OK(ifpm_approx_apply_hessian(a, f, hess));
    double value_scale = 0, grad_scale = 0, hess_scale = 0, exact_grad[3], exact_hess[6];
    for (size_t i = 0; i < m; ++i) {
      value_scale = fmax(value_scale, fabs(quadratic_at(&q, &y[i * dim], dim, exact_grad, exact_hess)));
      for (size_t d = 0; d < dim; ++d) grad_scale = fmax(grad_scale, fabs(exact_grad[d]));
      for (size_t e = 0; e < nh; ++e) hess_scale = fmax(hess_scale, fabs(exact_hess[e]));
    }
    for (size_t i = 0; i < m; ++i) {
      const double exact = quadratic_at(&q, &y[i * dim], dim, exact_grad, exact_hess);
      if (!(fabs(value[i] - exact) <= 1e-9 * value_scale))
        fail_msg("%s %s %zuD row %zu: value %.17g, exact %.17g", what, ifpm_approx_name(a), dim, i, value[i],
                 exact);
      for (size_t d = 0; d < dim; ++d)
        if (!(fabs(grad[i * dim + d] - exact_grad[d]) <= 1e-9 * grad_scale))
          fail_msg("%s %s %zuD row %zu: grad_%zu %.17g, exact %.17g", what, ifpm_approx_name(a), dim, i, d,
                   grad[i * dim + d], exact_grad[d]);
      for (size_t e = 0; e < nh; ++e)
        if (!(fabs(hess[i * nh + e] - exact_hess[e]) <= 1e-9 * hess_scale))
          fail_msg("%s %s %zuD row %zu: hess[%zu] %.17g, exact %.17g", what, ifpm_approx_name(a), dim, i, e,
                   hess[i * nh + e], exact_hess[e]);
    }
  }
  free(f), free(value), free(grad), free(hess), free(flags);
}

/* Random particles plus the box's corners and face centres, in 2D and 3D (and 1D). */
static void test_exact_for_quadratics_on_random_particles(void **state) {
  (void)state;
  const size_t random_count[3] = {60, 400, 1000};
  for (size_t dim = 1; dim <= 3; ++dim)
    for (int method = 0; method < 2; ++method) {
      size_t n;
      double *x = box_points(dim, random_count[dim - 1], 17 + dim, &n);
      const double dx = pow(1.0 / (double)n, 1.0 / (double)dim);
      const double h = fpm_h_factor * dx;
      ifpm_particles *p = test_particles(dim, n, x, pow(dx, (double)dim));
      ifpm_approx *a = order2_approx(methods[method], dim, h);
      IFPM_ASSERT_OK(ifpm_approx_init(a, p));
      assert_exact_for_quadratics("random", a, dim, x, n, x, n);
      ifpm_approx_free(a);
      ifpm_particles_free(p);
      free(x);
    }
}

/* A grid: every node of a face or corner, and IFPM's nearest six of an interior node, which cut
   the shell of four diagonal neighbours (two choices of two put six points on one conic, a
   singular set: IFPM averages the fits of the four others, tests/test_ifpm_order2.c); in 3D the
   nodes of a face, whose shells are one-sided, are repaired. */
static void test_exact_for_quadratics_on_a_grid(void **state) {
  (void)state;
  const size_t side[3] = {30, 20, 9};
  for (size_t dim = 1; dim <= 3; ++dim)
    for (int method = 0; method < 2; ++method) {
      size_t n;
      double *x = test_grid_points(dim, side[dim - 1], &n);
      const double dx = 1.0 / (double)(side[dim - 1] - 1);
      ifpm_particles *p = test_particles(dim, n, x, pow(dx, (double)dim));
      ifpm_approx *a = order2_approx(methods[method], dim, 1.2 * dx);
      IFPM_ASSERT_OK(ifpm_approx_init(a, p));
      assert_exact_for_quadratics("grid", a, dim, x, n, x, n);
      if (method == 1 && dim == 2) assert_int_equal(ifpm_approx_count_flagged(a), 0);
      if (method == 1 && dim == 3) assert_true(ifpm_approx_count_flagged(a) > 0); /* repairs exercised */
      ifpm_approx_free(a);
      ifpm_particles_free(p);
      free(x);
    }
}

/* Targets that are no particles: random points in the box and the box's corners and face
   centres, from random sources (IFPM's fit has the value as an unknown there; FPM solves at the
   point). A corner of the box holds a quarter (2D) or an eighth (3D) of a support that no
   particle sits at the centre of: FPM there needs h = 2.5 dx (at 1.6 dx a 2D corner had too few
   sources for 6 moments and fell back). */
static void test_exact_for_quadratics_at_targets(void **state) {
  (void)state;
  for (size_t dim = 2; dim <= 3; ++dim)
    for (int method = 0; method < 2; ++method) {
      const size_t n = dim == 2 ? 500 : 1500;
      double *x = test_random_points(n, dim, 1.0, 70 + dim);
      size_t m;
      double *y = box_points(dim, 200, 90 + dim, &m);
      const double dx = pow(1.0 / (double)n, 1.0 / (double)dim);
      ifpm_particles *p = test_particles(dim, n, x, pow(dx, (double)dim));
      ifpm_approx *a = order2_approx(methods[method], dim, 2.5 * dx);
      IFPM_ASSERT_OK(ifpm_approx_init_targets(a, p, y, m));
      assert_int_equal(ifpm_approx_size(a), m);
      assert_exact_for_quadratics("targets", a, dim, x, n, y, m);
      ifpm_approx_free(a);
      ifpm_particles_free(p);
      free(x), free(y);
    }
}

/* Root-mean-square errors of the gradient (err[0]) and Hessian (err[1]) over all particles and
   over the interior [0.2, 0.8]^dim (err[2], err[3]) of n random particles. */
static void smooth_errors(const char *method, size_t dim, size_t n, double err[4]) {
  double *x = test_random_points(n, dim, 1.0, 300 + dim);
  const double dx = pow(1.0 / (double)n, 1.0 / (double)dim);
  const size_t nh = hessian_size(dim);
  ifpm_approx *a = test_fixture((test_setup){.method = method, .dim = dim, .h = fpm_h_factor * dx, .order = 2,
                                             .n = n, .x = x, .volume = pow(dx, (double)dim)});
  double *f = malloc(n * sizeof *f), *grad = malloc(n * dim * sizeof *grad),
         *hess = malloc(n * nh * sizeof *hess);
  double exact_grad[3], exact_hess[6];
  for (size_t i = 0; i < n; ++i) f[i] = test_smooth_at(&x[i * dim], dim, exact_grad, exact_hess);
  IFPM_ASSERT_OK(ifpm_approx_apply(a, f, NULL, grad));
  IFPM_ASSERT_OK(ifpm_approx_apply_hessian(a, f, hess));
  double sum[4] = {0, 0, 0, 0};
  size_t count[2] = {0, 0};
  for (size_t i = 0; i < n; ++i) {
    test_smooth_at(&x[i * dim], dim, exact_grad, exact_hess);
    double grad_error = 0, hess_error = 0;
    for (size_t d = 0; d < dim; ++d) grad_error = fmax(grad_error, fabs(grad[i * dim + d] - exact_grad[d]));
    for (size_t e = 0; e < nh; ++e) hess_error = fmax(hess_error, fabs(hess[i * nh + e] - exact_hess[e]));
    int interior = 1;
    for (size_t d = 0; d < dim; ++d) interior &= x[i * dim + d] >= 0.2 && x[i * dim + d] <= 0.8;
    for (int region = 0; region < 1 + interior; ++region) {
      sum[2 * region] += grad_error * grad_error;
      sum[2 * region + 1] += hess_error * hess_error;
      ++count[region];
    }
  }
  for (int e = 0; e < 4; ++e) err[e] = sqrt(sum[e] / (double)count[e / 2]);
  ifpm_approx_free(a);
  free(x), free(f), free(grad), free(hess);
}

/* Measured orders over two refinements (n x 4 twice in 2D, n x 8 twice in 3D: dx / 2 a step,
   dx / 4 in all): the gradient's RMS error falls as dx^2, the Hessian's as dx. Each order is
   pinned near the value measured when it was set (on 3767484): over both steps, coarse to fine, to
   0.15 (the finest RMS within 4^0.15 = 23% of what the measured order predicts), and over the
   finer step alone, middle to fine, to 0.2 (2^0.2 = 15%), which a convergence that stalls
   towards the finest set breaks even where the whole span still looks right. Measured, [dim -
   2][method][gradient all, Hessian all, gradient interior [0.2, 0.8]^dim, Hessian interior],
   {both steps, finer step}. (Maxima converge too but noisily: the worst of n random stencils
   gets worse as n grows; IFPM's interior Hessian maximum stayed near 0.2-0.4 in 2D.) */
static const double measured_order[2][2][4][2] = {
    {{{1.965, 1.982}, {1.262, 1.216}, {1.987, 2.021}, {1.108, 1.121}},   /* FPM 2D */
     {{2.157, 2.091}, {1.092, 1.023}, {2.158, 2.030}, {1.143, 1.050}}},  /* IFPM 2D */
    {{{2.038, 1.883}, {1.403, 1.386}, {1.962, 2.002}, {1.255, 1.205}},   /* FPM 3D */
     {{2.313, 2.237}, {1.247, 1.176}, {1.967, 2.004}, {1.014, 1.134}}}}; /* IFPM 3D */

static void test_convergence_on_random_particles(void **state) {
  (void)state;
  static const char *const region[4] = {"gradient, all", "Hessian, all", "gradient, interior",
                                        "Hessian, interior"};
  const double margin[2] = {0.15, 0.2};
  for (size_t dim = 2; dim <= 3; ++dim)
    for (int method = 0; method < 2; ++method) {
      const size_t n0 = dim == 2 ? 1600 : 512, growth = dim == 2 ? 4 : 8;
      double coarse[4], middle[4], fine[4];
      smooth_errors(methods[method], dim, n0, coarse);
      smooth_errors(methods[method], dim, n0 * growth, middle);
      smooth_errors(methods[method], dim, n0 * growth * growth, fine);
      for (int e = 0; e < 4; ++e) {
        const double order[2] = {log(coarse[e] / fine[e]) / log(4.0),  /* dx falls by 4 */
                                 log(middle[e] / fine[e]) / log(2.0)}; /* by 2 */
        const double *expected = measured_order[dim - 2][method][e];
        print_message("%s %zuD %s: RMS %.3g %.3g %.3g, order %.3f, finer step %.3f\n", methods[method], dim,
                      region[e], coarse[e], middle[e], fine[e], order[0], order[1]);
        for (int span = 0; span < 2; ++span)
          if (!(fabs(order[span] - expected[span]) <= margin[span]))
            fail_msg("%s %zuD %s: order %.3f over %s, measured %.3f +- %.2f (RMS %.3g, %.3g, %.3g)",
                     methods[method], dim, region[e], order[span], span ? "the finer step" : "both steps",
                     expected[span], margin[span], coarse[e], middle[e], fine[e]);
      }
    }
}

/* The worst gradient error over n random particles of FPM of order 2 at h = 1.2 dx, with the
   support repair on or off; *widened counts the particles it widened. */
static double worst_fpm_gradient(size_t dim, size_t n, int repair, double stencil_cond, size_t *widened) {
  double *x = test_random_points(n, dim, 1.0, 900 + dim);
  const double dx = pow(1.0 / (double)n, 1.0 / (double)dim);
  ifpm_particles *p = test_particles(dim, n, x, pow(dx, (double)dim));
  ifpm_approx *a = order2_approx("fpm", dim, 1.2 * dx);
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_REPAIR, repair));
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_STENCIL_COND, stencil_cond));
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  double *f = malloc(n * sizeof *f), *grad = malloc(n * dim * sizeof *grad);
  unsigned *flags = malloc(n * sizeof *flags);
  double exact_grad[3], exact_hess[6], worst = 0;
  for (size_t i = 0; i < n; ++i) f[i] = test_smooth_at(&x[i * dim], dim, exact_grad, exact_hess);
  IFPM_ASSERT_OK(ifpm_approx_apply(a, f, NULL, grad));
  IFPM_ASSERT_OK(ifpm_approx_diagnostics(a, NULL, flags));
  *widened = 0;
  for (size_t i = 0; i < n; ++i) {
    test_smooth_at(&x[i * dim], dim, exact_grad, exact_hess);
    for (size_t d = 0; d < dim; ++d) worst = fmax(worst, fabs(grad[i * dim + d] - exact_grad[d]));
    *widened += (flags[i] & IFPM_FLAG_SUPPORT_WIDENED) != 0;
  }
  ifpm_approx_free(a);
  ifpm_particles_free(p);
  free(x), free(f), free(grad), free(flags);
  return worst;
}

/* At order 2 FPM's repair retries systems above 10 STENCIL_COND (fpm_widening.hpp says why): it makes
   the worst gradient better than no repair on random 2D and 3D sets and widens few particles.
   Measured when written (worst error, repair off / on, particles widened): 2D 0.831 / 0.00152,
   100 of 8000; 3D 0.231 / 0.217, 92 of 4000. Retried above STENCIL_COND itself (the earlier
   rule), 2D widened 820 of 8000 (worst 0.00738), which this case fails. */
static void test_order_two_repair_helps(void **state) {
  (void)state;
  for (size_t dim = 2; dim <= 3; ++dim) {
    const size_t n = dim == 2 ? 8000 : 4000;
    size_t widened_off, widened_on;
    const double off = worst_fpm_gradient(dim, n, 0, 100, &widened_off);
    const double on = worst_fpm_gradient(dim, n, 1, 100, &widened_on);
    print_message("FPM order 2, %zuD, %zu random: worst gradient error %.3g without repair, %.3g with (%zu widened)\n",
                  dim, n, off, on, widened_on);
    assert_int_equal(widened_off, 0);
    if (!(on < off)) fail_msg("%zuD: the repair made the worst gradient %.3g, %.3g without it", dim, on, off);
    if (!(widened_on * 20 < n)) fail_msg("%zuD: the repair widened %zu of %zu particles", dim, widened_on, n);
  }
}

/* Order 1 is untouched by the order-2 code: an approximator set to order 2 and back to 1 plans
   exactly what a fresh one does. (test_paper's tables check order 1's values.) */
static void test_order_one_round_trip_is_order_one(void **state) {
  (void)state;
  const size_t n = 500, dim = 2;
  double *x = test_random_points(n, dim, 1.0, 5);
  ifpm_particles *p = test_particles(dim, n, x, 1.0 / (double)n);
  for (int method = 0; method < 2; ++method) {
    ifpm_approx *fresh = order2_approx(methods[method], dim, 1.2 / sqrt((double)n));
    IFPM_ASSERT_OK(ifpm_approx_set_param(fresh, IFPM_PARAM_ORDER, 1));
    ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, dim, 1.2 / sqrt((double)n));
    ifpm_approx *plain = ifpm_approx_alloc(ifpm_approx_type_by_name(methods[method]), dim, k);
    ifpm_kernel_free(k);
    IFPM_ASSERT_OK(ifpm_approx_init(fresh, p));
    IFPM_ASSERT_OK(ifpm_approx_init(plain, p));
    double order;
    IFPM_ASSERT_OK(ifpm_approx_get_param(fresh, IFPM_PARAM_ORDER, &order));
    IFPM_ASSERT_NEAR(order, 1, 0);
    double *f = malloc(n * sizeof *f), g1[2 * 500], g2[2 * 500], v1[500], v2[500];
    for (size_t i = 0; i < n; ++i) f[i] = exp(x[2 * i]) * cos(3 * x[2 * i + 1]);
    IFPM_ASSERT_OK(ifpm_approx_apply(fresh, f, v1, g1));
    IFPM_ASSERT_OK(ifpm_approx_apply(plain, f, v2, g2));
    assert_memory_equal(v1, v2, sizeof v1);
    assert_memory_equal(g1, g2, sizeof g1);
    assert_int_equal(ifpm_approx_stencil_entries(fresh), ifpm_approx_stencil_entries(plain));
    free(f);
    ifpm_approx_free(fresh);
    ifpm_approx_free(plain);
  }
  ifpm_particles_free(p);
  free(x);
}

/* apply_many at order 2 equals k applies bit for bit (k = 1 .. 6: a chunk, a full one, two). */
static void test_apply_many_equals_separate_applies(void **state) {
  (void)state;
  for (size_t dim = 1; dim <= 3; ++dim)
    for (int method = 0; method < 2; ++method) {
      const size_t n = 700;
      double *x = test_random_points(n, dim, 1.0, 50 + dim);
      const double dx = pow(1.0 / (double)n, 1.0 / (double)dim);
      ifpm_particles *p = test_particles(dim, n, x, pow(dx, (double)dim));
      ifpm_approx *a = order2_approx(methods[method], dim, 2.0 * dx);
      IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_THREADS, 2));
      IFPM_ASSERT_OK(ifpm_approx_init(a, p));
      for (size_t k = 1; k <= 6; ++k) {
        double *f = malloc(n * k * sizeof *f), *value = malloc(n * k * sizeof *value);
        double *grad = malloc(n * k * dim * sizeof *grad), *one_f = malloc(n * sizeof *one_f);
        double *one_value = malloc(n * sizeof *one_value), *one_grad = malloc(n * dim * sizeof *one_grad);
        for (size_t i = 0; i < n; ++i)
          for (size_t c = 0; c < k; ++c)
            f[i * k + c] = cos(2.0 * x[i * dim] + (double)c) * (1 + x[i * dim + dim - 1]);
        IFPM_ASSERT_OK(ifpm_approx_apply_many(a, k, f, value, grad));
        for (size_t c = 0; c < k; ++c) {
          for (size_t i = 0; i < n; ++i) one_f[i] = f[i * k + c];
          IFPM_ASSERT_OK(ifpm_approx_apply(a, one_f, one_value, one_grad));
          for (size_t i = 0; i < n; ++i)
            if (memcmp(&value[i * k + c], &one_value[i], sizeof(double)) ||
                memcmp(&grad[(i * k + c) * dim], &one_grad[i * dim], dim * sizeof(double)))
              fail_msg("%s %zuD k=%zu field %zu particle %zu differs from a single apply", methods[method],
                       dim, k, c, i);
        }
        free(f), free(value), free(grad), free(one_f), free(one_value), free(one_grad);
      }
      ifpm_approx_free(a);
      ifpm_particles_free(p);
      free(x);
    }
}

/* Owned particles first (targets NULL) at order 2: rows, Hessians, cond and flags are a full
   init's bytes. */
static void test_owned_first_rows_equal_a_full_init(void **state) {
  (void)state;
  const size_t n = 900, m = 350;
  for (size_t dim = 1; dim <= 3; ++dim)
    for (int method = 0; method < 2; ++method) {
      const size_t nh = hessian_size(dim);
      double *x = test_random_points(n, dim, 1.0, 40 + dim);
      const double dx = pow(1.0 / (double)n, 1.0 / (double)dim);
      ifpm_particles *p = test_particles(dim, n, x, pow(dx, (double)dim));
      ifpm_approx *full = order2_approx(methods[method], dim, fpm_h_factor * dx);
      ifpm_approx *owned = order2_approx(methods[method], dim, fpm_h_factor * dx);
      IFPM_ASSERT_OK(ifpm_approx_init(full, p));
      IFPM_ASSERT_OK(ifpm_approx_init_targets(owned, p, NULL, m));
      double *f = malloc(n * sizeof *f), *value = malloc(n * sizeof *value),
             *grad = malloc(n * dim * sizeof *grad);
      double *hess = malloc(n * nh * sizeof *hess), *cond = malloc(n * sizeof *cond);
      double *owned_value = malloc(m * sizeof *owned_value),
             *owned_grad = malloc(m * dim * sizeof *owned_grad);
      double *owned_hess = malloc(m * nh * sizeof *owned_hess), *owned_cond = malloc(m * sizeof *owned_cond);
      unsigned *flags = malloc(n * sizeof *flags), *owned_flags = malloc(m * sizeof *owned_flags);
      for (size_t i = 0; i < n; ++i)
        f[i] = sin(4.0 * x[i * dim]) + x[i * dim + dim - 1] * x[i * dim + dim - 1];
      IFPM_ASSERT_OK(ifpm_approx_apply(full, f, value, grad));
      IFPM_ASSERT_OK(ifpm_approx_apply_hessian(full, f, hess));
      IFPM_ASSERT_OK(ifpm_approx_apply(owned, f, owned_value, owned_grad));
      IFPM_ASSERT_OK(ifpm_approx_apply_hessian(owned, f, owned_hess));
      IFPM_ASSERT_OK(ifpm_approx_diagnostics(full, cond, flags));
      IFPM_ASSERT_OK(ifpm_approx_diagnostics(owned, owned_cond, owned_flags));
      assert_memory_equal(value, owned_value, m * sizeof(double));
      assert_memory_equal(grad, owned_grad, m * dim * sizeof(double));
      assert_memory_equal(hess, owned_hess, m * nh * sizeof(double));
      assert_memory_equal(cond, owned_cond, m * sizeof(double));
      assert_memory_equal(flags, owned_flags, m * sizeof(unsigned));
      free(f), free(value), free(grad), free(hess), free(cond), free(flags);
      free(owned_value), free(owned_grad), free(owned_hess), free(owned_cond), free(owned_flags);
      ifpm_approx_free(full);
      ifpm_approx_free(owned);
      ifpm_particles_free(p);
      free(x);
    }
}

/* Fewer particles than a quadratic has unknowns (5 in 3D, for 10): every particle falls back
   (REDUCED_ORDER), its outputs are finite, and strict mode refuses the plan. */
static void test_too_few_particles_fall_back(void **state) {
  (void)state;
  const size_t n = 5, dim = 3;
  const double x[15] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0.4, 0.5, 0.6};
  const double f[5] = {1, 2, 3, 4, 5};
  ifpm_particles *p = test_particles(dim, n, x, 0.2);
  for (int method = 0; method < 2; ++method) {
    ifpm_approx *a = order2_approx(methods[method], dim, 1.0);
    IFPM_ASSERT_OK(ifpm_approx_init(a, p));
    unsigned flags[5];
    double value[5], grad[15], hess[30];
    IFPM_ASSERT_OK(ifpm_approx_diagnostics(a, NULL, flags));
    for (size_t i = 0; i < n; ++i)
      if (!(flags[i] & IFPM_FLAG_REDUCED_ORDER))
        fail_msg("%s: particle %zu of 5 is not REDUCED_ORDER (flags 0x%x)", methods[method], i, flags[i]);
    IFPM_ASSERT_OK(ifpm_approx_apply(a, f, value, grad));
    IFPM_ASSERT_OK(ifpm_approx_apply_hessian(a, f, hess));
    for (size_t e = 0; e < 30; ++e) assert_true(isfinite(hess[e]) && (e >= 15 || isfinite(grad[e])));
    for (size_t i = 0; i < n; ++i) assert_true(isfinite(value[i]));
    IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_STRICT, 1));
    assert_int_equal(ifpm_approx_init(a, p), IFPM_ESING);
    ifpm_approx_free(a);
  }
  ifpm_particles_free(p);
}

/* SPH reproduces no polynomial: set_param refuses order 2 and the approximator stays at order 1. */
static void test_sph_refuses_order_two(void **state) {
  (void)state;
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 2, 0.1);
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_sph, 2, k);
  assert_int_equal(ifpm_approx_set_param(a, IFPM_PARAM_ORDER, 2), IFPM_EINVAL);
  assert_non_null(strstr(ifpm_last_error(), "sph"));
  double order = 0;
  IFPM_ASSERT_OK(ifpm_approx_get_param(a, IFPM_PARAM_ORDER, &order));
  IFPM_ASSERT_NEAR(order, 1, 0);
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_ORDER, 1));
  ifpm_approx_free(a);
  ifpm_kernel_free(k);
}

/* apply_hessian: NULL, before init, at order 1, NaN or huge f: the documented codes, nothing
   written. */
static void test_apply_hessian_errors(void **state) {
  (void)state;
  const size_t n = 50, dim = 2;
  double *x = test_random_points(n, dim, 1.0, 9), f[50], hess[3 * 50];
  for (size_t i = 0; i < n; ++i) f[i] = x[2 * i];
  for (size_t e = 0; e < 3 * n; ++e) hess[e] = 42.0;
  ifpm_particles *p = test_particles(dim, n, x, 0);
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_ifpm, dim, NULL);
  assert_int_equal(ifpm_approx_apply_hessian(NULL, f, hess), IFPM_EINVAL);
  assert_int_equal(ifpm_approx_apply_hessian(a, f, hess), IFPM_ESTATE);
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  assert_int_equal(ifpm_approx_apply_hessian(a, f, hess), IFPM_EINVAL); /* order 1 */
  assert_non_null(strstr(ifpm_last_error(), "order 1"));
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_ORDER, 2));
  assert_int_equal(ifpm_approx_apply_hessian(a, f, hess), IFPM_EINVAL); /* the plan is still order 1 */
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  assert_int_equal(ifpm_approx_apply_hessian(a, NULL, hess), IFPM_EINVAL);
  assert_int_equal(ifpm_approx_apply_hessian(a, f, NULL), IFPM_EINVAL);
  f[7] = NAN;
  assert_int_equal(ifpm_approx_apply_hessian(a, f, hess), IFPM_EDOM);
  assert_non_null(strstr(ifpm_last_error(), "f[7]"));
  f[7] = 1e308;
  assert_int_equal(ifpm_approx_apply_hessian(a, f, hess), IFPM_EDOM);
  for (size_t e = 0; e < 3 * n; ++e) IFPM_ASSERT_NEAR(hess[e], 42.0, 0);
  f[7] = x[14];
  IFPM_ASSERT_OK(ifpm_approx_apply_hessian(a, f, hess));
  for (size_t e = 0; e < 3 * n; ++e) IFPM_ASSERT_NEAR(hess[e], 0.0, 1e-9); /* a linear field */
  ifpm_approx_free(a);
  ifpm_particles_free(p);
  free(x);
}

/* The Laplacian of an order-2 plan (IFPM_LAPLACIAN_AUTO there is HESSIAN_TRACE): exact for the
   trace of every quadratic at every particle (random sets with the box's corners and faces) and
   at target points, equal to the trace of apply_hessian's Hessian to rounding; its diagonal is
   the sum of the diagonal weights (checked through the field e_i: lap_i(e_i) = -diagonal_i);
   HESSIAN_TRACE is refused at order 1. */
static void test_laplacian_is_the_hessian_trace(void **state) {
  (void)state;
  const size_t random_count[3] = {60, 400, 1000};
  for (size_t dim = 1; dim <= 3; ++dim)
    for (int method = 0; method < 2; ++method) {
      size_t n;
      /* the sets of test_exact_for_quadratics_on_random_particles, where no row is degenerate
         (with seed 33 a corner of the 2D set has too few FPM neighbours and is flagged) */
      double *x = box_points(dim, random_count[dim - 1], 17 + dim, &n);
      const double dx = pow(1.0 / (double)n, 1.0 / (double)dim);
      ifpm_particles *p = test_particles(dim, n, x, pow(dx, (double)dim));
      ifpm_approx *a = order2_approx(methods[method], dim, fpm_h_factor * dx);
      double kind = -1;
      IFPM_ASSERT_OK(ifpm_approx_get_param(a, IFPM_PARAM_LAPLACIAN, &kind));
      assert_true(kind == IFPM_LAPLACIAN_AUTO);
      IFPM_ASSERT_OK(ifpm_approx_init(a, p));
      const quadratic q = random_quadratic(5 + dim);
      double trace = 0;
      for (size_t d = 0; d < dim; ++d) trace += q.A[d][d];
      double *f = malloc(n * sizeof *f), *lap = malloc(n * sizeof *lap), *diagonal = malloc(n * sizeof *diagonal);
      double *hess = malloc(n * hessian_size(dim) * sizeof *hess);
      unsigned *flags = malloc(n * sizeof *flags);
      for (size_t i = 0; i < n; ++i) f[i] = quadratic_at(&q, &x[i * dim], dim, NULL, NULL);
      IFPM_ASSERT_OK(ifpm_approx_apply_laplacian(a, f, lap));
      IFPM_ASSERT_OK(ifpm_approx_apply_hessian(a, f, hess));
      IFPM_ASSERT_OK(ifpm_approx_diagnostics(a, NULL, flags));
      for (size_t i = 0; i < n; ++i) {
        double hessian_trace = 0;
        for (size_t d = 0, e = 0; d < dim; e += dim - d, ++d) hessian_trace += hess[i * hessian_size(dim) + e];
        if (!(fabs(lap[i] - trace) <= 1e-9 * fmax(fabs(trace), 1.0)))
          fail_msg("%s %zuD: Laplacian of particle %zu is %.17g, the trace %.17g (the Hessian's %.17g), flags %u",
                   methods[method], dim, i, lap[i], trace, hessian_trace, flags[i]);
      }
      IFPM_ASSERT_OK(ifpm_approx_laplacian_diagnostics(a, diagonal, flags));
      for (size_t i = 0; i < n; i += n / 7 + 1) {
        for (size_t j = 0; j < n; ++j) f[j] = j == i ? 1.0 : 0.0;
        IFPM_ASSERT_OK(ifpm_approx_apply_laplacian(a, f, lap));
        IFPM_ASSERT_NEAR(lap[i], -diagonal[i], 1e-9 * fmax(fabs(diagonal[i]), 1.0));
        assert_int_equal(flags[i], 0);
      }
      /* at target points too (a plan at targets has no pair-form Laplacian, but a trace) */
      const double y[3] = {0.31, 0.47, 0.73};
      IFPM_ASSERT_OK(ifpm_approx_init_targets(a, p, y, 1));
      for (size_t i = 0; i < n; ++i) f[i] = quadratic_at(&q, &x[i * dim], dim, NULL, NULL);
      IFPM_ASSERT_OK(ifpm_approx_apply_laplacian(a, f, lap));
      IFPM_ASSERT_NEAR(lap[0], trace, 1e-9 * fmax(fabs(trace), 1.0));
      free(f), free(lap), free(diagonal), free(hess), free(flags), free(x);
      ifpm_approx_free(a);
      ifpm_particles_free(p);
    }
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_ifpm, 2, NULL);
  assert_int_equal(ifpm_approx_set_param(a, IFPM_PARAM_LAPLACIAN, IFPM_LAPLACIAN_HESSIAN_TRACE), IFPM_EINVAL);
  assert_non_null(strstr(ifpm_last_error(), "order 2 only"));
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_ORDER, 2));
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_LAPLACIAN, IFPM_LAPLACIAN_HESSIAN_TRACE));
  ifpm_approx_free(a);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_exact_for_quadratics_on_random_particles),
      cmocka_unit_test(test_exact_for_quadratics_on_a_grid),
      cmocka_unit_test(test_exact_for_quadratics_at_targets),
      cmocka_unit_test(test_convergence_on_random_particles),
      cmocka_unit_test(test_order_two_repair_helps),
      cmocka_unit_test(test_order_one_round_trip_is_order_one),
      cmocka_unit_test(test_apply_many_equals_separate_applies),
      cmocka_unit_test(test_owned_first_rows_equal_a_full_init),
      cmocka_unit_test(test_too_few_particles_fall_back),
      cmocka_unit_test(test_sph_refuses_order_two),
      cmocka_unit_test(test_apply_hessian_errors),
      cmocka_unit_test(test_laplacian_is_the_hessian_trace),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
