/* Hard cases stay numerically stable. Each case asserts finite output everywhere, the flags it
   expects with bounds on how many particles carry them (set from the counts measured, which
   the comments quote), and accuracy on every particle, a flagged one held to what its flag
   promises (see assert_linear). */
#include "ifpm_test.h"

typedef struct {
  size_t dim, n;
  double *x, *f, *value, *grad, *cond;
  unsigned *flags;
} run_result;

static const double slope[3] = {2.0, -3.0, 0.5};

/* f = 1.5 + slope . (x - origin): linear, evaluated exactly enough in the shifted frame. */
static double linear_at(const double *x, size_t dim, const double *origin) {
  double f = 1.5;
  for (size_t d = 0; d < dim; ++d) f += slope[d] * (x[d] - (origin ? origin[d] : 0.0));
  return f;
}

/* IFPM_PARAM_SUPPORT_REPAIR of the runs: 1, the default, but for the cases of the fallbacks
   that the repair would otherwise spare (run_without_repair). */
static double support_repair = 1;

/* Runs method on the given positions (copied) with f linear; h <= 0 means ifpm's NULL kernel. */
static run_result run_linear(const char *method, size_t dim, size_t n, const double *x, double h,
                             double volume, const double *origin) {
  run_result r = {dim, n, malloc(n * dim * sizeof(double)), malloc(n * sizeof(double)),
                  malloc(n * sizeof(double)), malloc(n * dim * sizeof(double)),
                  malloc(n * sizeof(double)), malloc(n * sizeof(unsigned))};
  memcpy(r.x, x, n * dim * sizeof(double));
  for (size_t i = 0; i < n; ++i) r.f[i] = linear_at(&x[i * dim], dim, origin);
  ifpm_particles *p = test_particles(dim, n, x, volume);
  ifpm_kernel *k = h > 0 ? ifpm_kernel_alloc(ifpm_kernel_cubic_spline, dim, h) : NULL;
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_type_by_name(method), dim, k);
  assert_non_null(a);
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_REPAIR, support_repair));
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  IFPM_ASSERT_OK(ifpm_approx_apply(a, r.f, r.value, r.grad));
  IFPM_ASSERT_OK(ifpm_approx_diagnostics(a, r.cond, r.flags));
  size_t flagged = 0;
  for (size_t i = 0; i < n; ++i) {
    if (!isfinite(r.value[i])) fail_msg("%s: value[%zu] is not finite", method, i);
    for (size_t d = 0; d < dim; ++d)
      if (!isfinite(r.grad[i * dim + d])) fail_msg("%s: grad[%zu] is not finite", method, i);
    flagged += r.flags[i] != IFPM_FLAG_OK;
  }
  assert_int_equal(flagged, ifpm_approx_count_flagged(a));
  ifpm_approx_free(a);
  ifpm_kernel_free(k);
  ifpm_particles_free(p);
  return r;
}

/* run_linear with FPM's support repair off: the 0.1 fallbacks. */
static run_result run_without_repair(const char *method, size_t dim, size_t n, const double *x, double h,
                                     double volume) {
  support_repair = 0;
  run_result r = run_linear(method, dim, n, x, h, volume, NULL);
  support_repair = 1;
  return r;
}

static void free_result(run_result *r) {
  free(r->x); free(r->f); free(r->value); free(r->grad); free(r->cond); free(r->flags);
}

/* Value (relative) and gradient (absolute, slopes are O(1)) of the linear field on EVERY
   particle, each held to what its flags promise:
   - ISOLATED: f_i itself and gradient 0, exactly;
   - REDUCED_ORDER: the value (a linear field is affine along the directions the stencil spans,
     which the fit keeps); its gradient is right only along those directions, which the cases
     that build such sets check themselves;
   - anything else (OK, STENCIL_REPAIRED, ILL_CONDITIONED alone): full first order, the value
     and the whole gradient. */
static void assert_linear(const run_result *r, double value_tol, double grad_tol) {
  for (size_t i = 0; i < r->n; ++i) {
    const double *grad = &r->grad[i * r->dim];
    if (r->flags[i] & IFPM_FLAG_ISOLATED) {
      IFPM_ASSERT_NEAR(r->value[i], r->f[i], 0);
      for (size_t d = 0; d < r->dim; ++d) IFPM_ASSERT_NEAR(grad[d], 0, 0);
      continue;
    }
    IFPM_ASSERT_REL(r->value[i], r->f[i], value_tol, 1.0);
    if (r->flags[i] & IFPM_FLAG_REDUCED_ORDER) continue;
    for (size_t d = 0; d < r->dim; ++d) IFPM_ASSERT_NEAR(grad[d], slope[d], grad_tol);
  }
}

static void assert_linear_exact(const run_result *r, double tol) { assert_linear(r, tol, 4 * tol); }

static size_t count_with(const run_result *r, unsigned flag) {
  size_t count = 0;
  for (size_t i = 0; i < r->n; ++i) count += (r->flags[i] & flag) != 0;
  return count;
}

/* Particles whose flags are exactly `flags`. */
static size_t count_equal(const run_result *r, unsigned flags) {
  size_t count = 0;
  for (size_t i = 0; i < r->n; ++i) count += r->flags[i] == flags;
  return count;
}

/* A grid of side^dim points with spacing dx, point-major. */
static double *grid(size_t dim, size_t side, double dx) {
  size_t n = 1;
  for (size_t d = 0; d < dim; ++d) n *= side;
  double *x = malloc(n * dim * sizeof *x);
  for (size_t i = 0; i < n; ++i) {
    size_t rest = i;
    for (size_t d = 0; d < dim; ++d) {
      x[i * dim + d] = (double)(rest % side) * dx;
      rest /= side;
    }
  }
  return x;
}

/* Every fifth particle of a 2D grid duplicated: IFPM stencils with a coincident pair are
   repaired, FPM is unaffected (its moment sums just count the pair twice). */
static void test_coincident_particles(void **state) {
  (void)state;
  const size_t side = 12, base = side * side;
  double *g = grid(2, side, 0.1);
  const size_t n = base + base / 5;
  double *x = malloc(n * 2 * sizeof *x);
  memcpy(x, g, base * 2 * sizeof *x);
  for (size_t c = 0; c < base / 5; ++c) memcpy(&x[(base + c) * 2], &g[5 * c * 2], 2 * sizeof *x);
  run_result fpm = run_linear("fpm", 2, n, x, 0.12, 0.01, NULL);
  assert_int_equal(count_with(&fpm, ~0u), 0);
  assert_linear_exact(&fpm, 1e-12);
  /* IFPM repairs stencils around the pairs, 50 of the 172 measured, and flags nothing else. A
     repair that fired on sound stencils (up to 172) or left a singular one (0, or NaN) fails. */
  run_result ifpm = run_linear("ifpm", 2, n, x, 0, 0, NULL);
  assert_true(count_with(&ifpm, IFPM_FLAG_STENCIL_REPAIRED) > 0);
  IFPM_ASSERT_AT_MOST(count_with(&ifpm, IFPM_FLAG_STENCIL_REPAIRED), 60);
  assert_int_equal(count_equal(&ifpm, IFPM_FLAG_OK) + count_equal(&ifpm, IFPM_FLAG_STENCIL_REPAIRED),
                   n);
  assert_linear_exact(&ifpm, 1e-12); /* repaired to full order: exact like the rest */
  free_result(&fpm);
  free_result(&ifpm);
  free(g);
  free(x);
}

/* Particle 0's three nearest neighbours lie on one line (x = 1, y = -0.1, 0, 0.1): the
   paper's C is singular there; the repaired stencil reaches the off-line point. */
static void test_nearest_three_collinear(void **state) {
  (void)state;
  const double x[] = {0, 0, 1, -0.1, 1, 0, 1, 0.1, 0.2, 3, 3, 0.2, -2.5, -2.5, 4, -3};
  run_result r = run_linear("ifpm", 2, 8, x, 0, 0, NULL);
  assert_true(isinf(r.cond[0]));
  assert_int_equal(r.flags[0], IFPM_FLAG_STENCIL_REPAIRED);
  /* 5 of the 8 measured repaired (the outliers' nearest sets are long thin triangles), none
     degraded beyond that: every particle, repaired or not, reproduces the linear field. */
  assert_int_equal(count_equal(&r, IFPM_FLAG_OK) + count_equal(&r, IFPM_FLAG_STENCIL_REPAIRED), 8);
  assert_linear_exact(&r, 1e-12);
  free_result(&r);
}

/* All particles on one line in 2D, one plane in 3D: the gradient across is unknowable.
   Every particle is flagged REDUCED_ORDER; value and the gradient along the set are exact, the
   component across is 0 (minimum norm), never NaN. */
static void test_particles_on_a_line_and_a_plane(void **state) {
  (void)state;
  const char *methods[] = {"fpm", "ifpm"};
  for (int m = 0; m < 2; ++m) {
    double line[2 * 40];
    for (int i = 0; i < 40; ++i) {
      line[2 * i] = 0.05 * i;
      line[2 * i + 1] = 0.0;
    }
    const double no_origin[3] = {0, 0, 0};
    run_result r2 = run_linear(methods[m], 2, 40, line, 0.06, 0.05, no_origin);
    assert_int_equal(count_with(&r2, IFPM_FLAG_REDUCED_ORDER), 40);
    for (size_t i = 0; i < 40; ++i) {
      IFPM_ASSERT_REL(r2.value[i], r2.f[i], 1e-12, 1.0);
      IFPM_ASSERT_NEAR(r2.grad[2 * i], slope[0], 1e-10);
      IFPM_ASSERT_NEAR(r2.grad[2 * i + 1], 0.0, 1e-10);
    }
    free_result(&r2);
    double *plane2 = grid(2, 8, 0.1), plane[3 * 64];
    for (int i = 0; i < 64; ++i) {
      plane[3 * i] = plane2[2 * i];
      plane[3 * i + 1] = plane2[2 * i + 1];
      plane[3 * i + 2] = 0.5;
    }
    run_result r3 = run_linear(methods[m], 3, 64, plane, 0.12, 0.01, no_origin);
    assert_int_equal(count_with(&r3, IFPM_FLAG_REDUCED_ORDER), 64);
    for (size_t i = 0; i < 64; ++i) {
      /* f includes 0.5 * z at z = 0.5: along the plane it is 1.75 + 2x - 3y */
      IFPM_ASSERT_REL(r3.value[i], r3.f[i], 1e-12, 1.0);
      IFPM_ASSERT_NEAR(r3.grad[3 * i], slope[0], 1e-10);
      IFPM_ASSERT_NEAR(r3.grad[3 * i + 1], slope[1], 1e-10);
      IFPM_ASSERT_NEAR(r3.grad[3 * i + 2], 0.0, 1e-10);
    }
    free_result(&r3);
    free(plane2);
  }
}

/* A particle far from all others: FPM keeps f_i with gradient 0, flagged; the rest exact. The
   support repair tries supports up to 1.25^8 times wider, all short of the others 70 away,
   and keeps the particle's own (not flagged SUPPORT_WIDENED), as with the repair off. */
static void test_isolated_particle(void **state) {
  (void)state;
  double *x = grid(2, 10, 0.1);
  x[2 * 99] = 50.0;
  x[2 * 99 + 1] = 50.0;
  run_result widened = run_linear("fpm", 2, 100, x, 0.12, 0.01, NULL);
  assert_int_equal(widened.flags[99], IFPM_FLAG_ISOLATED | IFPM_FLAG_REDUCED_ORDER);
  IFPM_ASSERT_NEAR(widened.value[99], widened.f[99], 0);
  assert_int_equal(count_with(&widened, ~0u), 1);
  free_result(&widened);
  run_result r = run_without_repair("fpm", 2, 100, x, 0.12, 0.01);
  assert_int_equal(r.flags[99], IFPM_FLAG_ISOLATED | IFPM_FLAG_REDUCED_ORDER);
  IFPM_ASSERT_NEAR(r.value[99], r.f[99], 0);
  IFPM_ASSERT_NEAR(r.grad[2 * 99], 0, 0);
  assert_int_equal(count_with(&r, ~0u), 1);
  assert_linear_exact(&r, 1e-12);
  run_result s = run_linear("sph", 2, 100, x, 0.12, 0.01, NULL);
  assert_int_equal(s.flags[99], IFPM_FLAG_ISOLATED);
  free_result(&r);
  free_result(&s);
  /* IFPM has no support radius: only a set of one particle is isolated. */
  run_result one = run_linear("ifpm", 2, 1, (double[]){0.3, 0.4}, 0, 0, NULL);
  assert_int_equal(one.flags[0], IFPM_FLAG_ISOLATED | IFPM_FLAG_REDUCED_ORDER);
  IFPM_ASSERT_NEAR(one.value[0], one.f[0], 0);
  free_result(&one);
  free(x);
}

/* FPM on a particle with one neighbour: the data fix only the derivative along the pair, and
   the fallback returns exactly that component (the minimum-norm gradient, isotropic), not one
   bent towards an axis by the scaling of the system. */
static void test_single_neighbour_gives_the_directional_derivative(void **state) {
  (void)state;
  const double h = 0.1, r[2] = {-0.1018, -0.0113}; /* |r| ~ 1.02 h, mostly along -x */
  const double x[] = {0, 0, r[0], r[1], 5, 5, 5.05, 5, 5, 5.05};
  run_result fpm = run_without_repair("fpm", 2, 5, x, h, 0.01);
  assert_int_equal(fpm.flags[0], IFPM_FLAG_ILL_CONDITIONED | IFPM_FLAG_REDUCED_ORDER);
  const double length = hypot(r[0], r[1]), unit[2] = {r[0] / length, r[1] / length};
  const double along = slope[0] * unit[0] + slope[1] * unit[1];
  IFPM_ASSERT_REL(fpm.value[0], fpm.f[0], 1e-12, 1.0);
  IFPM_ASSERT_NEAR(fpm.grad[0], along * unit[0], 1e-9);
  IFPM_ASSERT_NEAR(fpm.grad[1], along * unit[1], 1e-9);
  /* its partner sees the same pair from the other side; the far three are a proper triangle */
  assert_int_equal(fpm.flags[1], IFPM_FLAG_ILL_CONDITIONED | IFPM_FLAG_REDUCED_ORDER);
  IFPM_ASSERT_NEAR(fpm.grad[2], along * unit[0], 1e-9);
  IFPM_ASSERT_NEAR(fpm.grad[3], along * unit[1], 1e-9);
  assert_int_equal(count_with(&fpm, ~0u), 2);
  assert_linear(&fpm, 1e-12, 1e-12);
  free_result(&fpm);
}

/* 1000 particles within 1e-9 of a point beside a regular grid: nothing breaks, the grid and
   the cluster both reproduce linear fields. */
static void test_cluster_beside_a_grid(void **state) {
  (void)state;
  const size_t side = 20, base = side * side, cluster = 1000, n = base + cluster;
  double *g = grid(2, side, 0.05);
  double *x = malloc(n * 2 * sizeof *x);
  memcpy(x, g, base * 2 * sizeof *x);
  uint64_t seed = 4;
  for (size_t c = 0; c < cluster; ++c) {
    x[(base + c) * 2] = 0.5125 + 1e-9 * test_uniform(&seed);
    x[(base + c) * 2 + 1] = 0.5125 + 1e-9 * test_uniform(&seed);
  }
  /* FPM: a cluster particle's support, 2h = 0.12, also holds about 16 grid particles, which
     keep its moment matrix well conditioned and its gradient error at 3e-13 (measured). The
     grid particles around the cluster see it as one heavy point: their systems (cond above
     100) are retried wider, and the support repair widens the 11 of them (measured) whose
     wider supports condition better (cond 56 to 92). */
  run_result fpm = run_linear("fpm", 2, n, x, 0.06, 0.0025, NULL);
  size_t grid_widened = 0;
  for (size_t i = 0; i < base; ++i) grid_widened += fpm.flags[i] == IFPM_FLAG_SUPPORT_WIDENED;
  assert_int_equal(count_with(&fpm, ~0u), grid_widened);
  assert_true(grid_widened >= 4);
  IFPM_ASSERT_AT_MOST(grid_widened, 16);
  assert_linear(&fpm, 1e-12, 1e-10);
  /* IFPM: the cluster's nearest triangles are random, a few of them thin: 52 of its 1000
     measured repaired, and the three grid particles nearer to the cluster (at 0.5125, 0.5125)
     than to their grid neighbours (0.05): (0.5, 0.5), (0.55, 0.5), (0.5, 0.55). All repaired to
     full order. Inside the cluster f's own rounding, a few eps |f| ~ 1e-15, over offsets of
     1e-9 bounds the gradient's accuracy by ~1e-6 per stencil point times the stencil's
     condition number (<= 100): 1e-3 (measured 5e-4; 5e-6 on the repaired ones). Grid
     particles keep full accuracy. */
  run_result ifpm = run_linear("ifpm", 2, n, x, 0, 0, NULL);
  assert_linear(&ifpm, 1e-12, 1e-3);
  assert_int_equal(count_equal(&ifpm, IFPM_FLAG_OK) + count_equal(&ifpm, IFPM_FLAG_STENCIL_REPAIRED),
                   n);
  size_t grid_repaired = 0;
  for (size_t i = 0; i < base; ++i) grid_repaired += ifpm.flags[i] != IFPM_FLAG_OK;
  assert_int_equal(grid_repaired, 3);
  IFPM_ASSERT_AT_MOST(count_with(&ifpm, IFPM_FLAG_STENCIL_REPAIRED) - grid_repaired, 80);
  for (size_t i = 0; i < base; ++i) {
    IFPM_ASSERT_REL(ifpm.value[i], ifpm.f[i], 1e-12, 1.0);
    IFPM_ASSERT_NEAR(ifpm.grad[2 * i + 1], slope[1], 1e-9);
    IFPM_ASSERT_NEAR(fpm.grad[2 * i + 1], slope[1], 1e-10);
  }
  free_result(&fpm);
  free_result(&ifpm);
  free(g);
  free(x);
}

/* Spacing 1 in x and 1e-6 in y: equilibrated systems see no degeneracy in FPM; IFPM walks off
   each particle's column to find an independent stencil. */
static void test_spacing_ratio_1e6(void **state) {
  (void)state;
  const size_t nx = 6, ny = 30, n = nx * ny;
  double *x = malloc(n * 2 * sizeof *x);
  for (size_t i = 0; i < n; ++i) {
    x[2 * i] = (double)(i % nx);
    x[2 * i + 1] = 1e-6 * (double)(i / nx);
  }
  /* Every particle's nearest three lie in its own column (1e-6 apart): all 180 are repaired,
     all to full order (measured gradient error 1.3e-9: f's rounding over offsets of 1e-6). */
  run_result ifpm = run_linear("ifpm", 2, n, x, 0, 0, NULL);
  assert_int_equal(count_equal(&ifpm, IFPM_FLAG_STENCIL_REPAIRED), n);
  assert_linear_exact(&ifpm, 1e-9);
  /* FPM scales its moments by h (1.2) in both directions and still sees a regular set: nothing
     flagged (measured), gradient error 1.3e-10 measured. */
  run_result fpm = run_linear("fpm", 2, n, x, 1.2, 1e-6, NULL);
  assert_int_equal(count_with(&fpm, ~0u), 0);
  assert_linear(&fpm, 1e-12, 1e-8);
  free_result(&ifpm);
  free_result(&fpm);
  free(x);
}

/* Shifting every position by 1e8, or scaling by 1e-6, leaves the relative accuracy and the
   flags: both methods work in offsets scaled by h (FPM) or the stencil's size (IFPM), so an
   absolute tolerance or an unscaled system anywhere would flag (or break) these sets. */
static void test_offset_and_scale_invariance(void **state) {
  (void)state;
  const size_t n = 600;
  double *unit = test_random_points(n, 2, 1.0, 8);
  const double shifts[3] = {0, 1e8, 0}, scales[3] = {1, 1, 1e-6};
  /* Gradient tolerances: f's rounding, a few eps |f| (|f| ~ 1.5), over offsets of a spacing
     (0.04 scale) times IFPM's stencil condition (<= 100). At scale 1e-6 that is 1e-8 * 100;
     measured 3.3e-7 (IFPM) and 3.2e-9 (FPM). At scale 1 it is eps-sized: measured 1.4e-14. */
  const double grad_tol[3] = {1e-12, 1e-12, 1e-6};
  unsigned *unit_flags[2] = {NULL, NULL};
  for (int c = 0; c < 3; ++c) {
    double *x = malloc(n * 2 * sizeof *x);
    for (size_t e = 0; e < 2 * n; ++e) x[e] = shifts[c] + scales[c] * unit[e];
    const double origin[2] = {shifts[c], shifts[c]};
    const double spacing = scales[c] / sqrt((double)n);
    /* gradient of 1.5 + slope.(x - origin) is slope whatever the scale */
    run_result runs[2] = {run_linear("fpm", 2, n, x, 1.5 * spacing, spacing * spacing, origin),
                          run_linear("ifpm", 2, n, x, 0, 0, origin)};
    /* FPM: nothing flagged (each support holds ~28 particles); IFPM: 28 of 600 thin nearest
       triangles repaired to full order (measured, the same in all three frames). */
    assert_int_equal(count_with(&runs[0], ~0u), 0);
    assert_int_equal(count_equal(&runs[1], IFPM_FLAG_OK) + count_equal(&runs[1], IFPM_FLAG_STENCIL_REPAIRED),
                     n);
    IFPM_ASSERT_AT_MOST(count_with(&runs[1], IFPM_FLAG_STENCIL_REPAIRED), 40);
    for (int m = 0; m < 2; ++m) {
      assert_linear(&runs[m], 1e-12, grad_tol[c]);
      if (c == 0) {
        unit_flags[m] = malloc(n * sizeof(unsigned));
        memcpy(unit_flags[m], runs[m].flags, n * sizeof(unsigned));
      } else {
        size_t changed = 0;
        for (size_t i = 0; i < n; ++i) changed += runs[m].flags[i] != unit_flags[m][i];
        /* Shifting by 1e8 rounds positions by 1e-8, a relative 4e-7 of the spacing: that could
           move a condition number across STENCIL_COND for a particle or two, and did for none. */
        IFPM_ASSERT_AT_MOST(changed, c == 1 ? 2 : 0);
      }
    }
    free_result(&runs[0]);
    free_result(&runs[1]);
    free(x);
  }
  free(unit_flags[0]);
  free(unit_flags[1]);
  free(unit);
}

/* Uniform grid: four nearest at the same distance. Ties go to the lower index, so an interior
   stencil is (below, left, right), and the y-gradient of y^2 is the one-sided 2y - dy. */
static void test_uniform_grid_ties(void **state) {
  (void)state;
  const size_t side = 9;
  const double dy = 0.125;
  double *x = grid(2, side, dy);
  const size_t n = side * side;
  double f[81], value[81], grad[162];
  for (size_t i = 0; i < n; ++i) f[i] = x[2 * i + 1] * x[2 * i + 1];
  ifpm_particles *p = test_particles(2, n, x, 0);
  ifpm_approx *a = test_approx("ifpm", NULL, p);
  IFPM_ASSERT_OK(ifpm_approx_apply(a, f, value, grad));
  assert_int_equal(ifpm_approx_count_flagged(a), 0);
  for (size_t row = 1; row + 1 < side; ++row)
    for (size_t col = 1; col + 1 < side; ++col) {
      const size_t i = row * side + col;
      const double y = x[2 * i + 1];
      IFPM_ASSERT_NEAR(value[i], y * y, 1e-14);
      IFPM_ASSERT_NEAR(grad[2 * i + 1], 2 * y - dy, 1e-13);
      IFPM_ASSERT_NEAR(grad[2 * i], 0, 1e-13);
    }
  ifpm_approx_free(a);
  ifpm_particles_free(p);
  free(x);
}

/* The corners of a square grid: the support holds a quarter disc; both methods stay exact. */
static void test_corner_of_a_square(void **state) {
  (void)state;
  const size_t side = 15;
  double *x = grid(2, side, 1.0 / (side - 1));
  const size_t corners[4] = {0, side - 1, side * (side - 1), side * side - 1};
  const char *methods[] = {"fpm", "ifpm"};
  for (int m = 0; m < 2; ++m) {
    run_result r = run_linear(methods[m], 2, side * side, x, 1.2 / (side - 1), 1.0 / 196, NULL);
    for (int c = 0; c < 4; ++c) {
      const size_t i = corners[c];
      assert_int_equal(r.flags[i], IFPM_FLAG_OK);
      IFPM_ASSERT_REL(r.value[i], r.f[i], 1e-13, 1.0);
      IFPM_ASSERT_NEAR(r.grad[2 * i], slope[0], 1e-12);
      IFPM_ASSERT_NEAR(r.grad[2 * i + 1], slope[1], 1e-12);
    }
    free_result(&r);
  }
  free(x);
}

/* COND_MAX decides what is degenerate: with COND_MAX = 1 every FPM system falls back (flagged,
   finite, still exact for constants); strict mode then refuses the first particle. */
static void test_cond_max_and_strict(void **state) {
  (void)state;
  double *x = test_random_points(200, 2, 1.0, 17);
  ifpm_particles *p = test_particles(2, 200, x, 1.0 / 200);
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 2, 0.12);
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_fpm, 2, k);
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_COND_MAX, 1.0));
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  assert_int_equal(ifpm_approx_count_flagged(a), 200);
  double f[200], value[200], grad[400];
  for (int i = 0; i < 200; ++i) f[i] = 3.0;
  IFPM_ASSERT_OK(ifpm_approx_apply(a, f, value, grad));
  for (int i = 0; i < 200; ++i) {
    IFPM_ASSERT_NEAR(value[i], 3.0, 1e-14);
    assert_true(isfinite(grad[2 * i]) && isfinite(grad[2 * i + 1]));
  }
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_STRICT, 1));
  assert_int_equal(ifpm_approx_init(a, p), IFPM_ESING);
  if (strstr(ifpm_last_error(), "particle 0 ") == NULL) fail_msg("%s", ifpm_last_error());
  ifpm_approx_free(a);
  ifpm_kernel_free(k);
  ifpm_particles_free(p);
  free(x);
}

/* Strict mode rejects what could not be repaired to full order, nothing else. Particle 0's
   nearest triple is collinear (cond +Inf) and is repaired to a full-order stencil: strict init
   succeeds, the flag is STENCIL_REPAIRED alone and the linear field is exact there. Particles
   all on one line get REDUCED_ORDER: strict init fails, naming particle 0. */
static void test_strict_accepts_full_order_repairs(void **state) {
  (void)state;
  const double x[] = {0, 0, 1, -0.1, 1, 0, 1, 0.1, 0.2, 3, 3, 0.2, -2.5, -2.5, 4, -3};
  ifpm_particles *p = test_particles(2, 8, x, 0);
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_ifpm, 2, NULL);
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_STRICT, 1));
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  double cond[8], f[8], value[8], grad[16];
  unsigned flags[8];
  IFPM_ASSERT_OK(ifpm_approx_diagnostics(a, cond, flags));
  assert_true(isinf(cond[0]));
  assert_int_equal(flags[0], IFPM_FLAG_STENCIL_REPAIRED);
  for (size_t i = 0; i < 8; ++i) f[i] = linear_at(&x[2 * i], 2, NULL);
  IFPM_ASSERT_OK(ifpm_approx_apply(a, f, value, grad));
  IFPM_ASSERT_REL(value[0], f[0], 1e-12, 1.0);
  IFPM_ASSERT_NEAR(grad[0], slope[0], 4e-12);
  IFPM_ASSERT_NEAR(grad[1], slope[1], 4e-12);
  ifpm_particles_free(p);

  double line[2 * 10];
  for (int i = 0; i < 10; ++i) line[2 * i] = 0.1 * i, line[2 * i + 1] = 0.0;
  p = test_particles(2, 10, line, 0);
  assert_int_equal(ifpm_approx_init(a, p), IFPM_ESING);
  if (strstr(ifpm_last_error(), "particle 0 ") == NULL) fail_msg("%s", ifpm_last_error());
  assert_int_equal(ifpm_approx_size(a), 8); /* the previous plan is kept */
  ifpm_approx_free(a);
  ifpm_particles_free(p);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_coincident_particles),
      cmocka_unit_test(test_nearest_three_collinear),
      cmocka_unit_test(test_particles_on_a_line_and_a_plane),
      cmocka_unit_test(test_isolated_particle),
      cmocka_unit_test(test_single_neighbour_gives_the_directional_derivative),
      cmocka_unit_test(test_cluster_beside_a_grid),
      cmocka_unit_test(test_spacing_ratio_1e6),
      cmocka_unit_test(test_offset_and_scale_invariance),
      cmocka_unit_test(test_uniform_grid_ties),
      cmocka_unit_test(test_corner_of_a_square),
      cmocka_unit_test(test_cond_max_and_strict),
      cmocka_unit_test(test_strict_accepts_full_order_repairs),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
