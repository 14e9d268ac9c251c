/* Supports and stencils flat to rounding: particles on a line (2D) or a plane (3D) whose
   offsets across are a few ulps of the coordinates, as a flow's stagnation point leaves them.
   The systems are equilibrated per direction, so their condition estimate sees a regular
   system; the rows must still be repaired or flagged (doc/stability.md, "Resolved rows").

   Every case asserts, on every row, what the library promises (row_resolution.hpp):
   - a row of full order (no flag but SUPPORT_WIDENED or STENCIL_REPAIRED) has gradient weights
     G = max_d sum_j |dgrad_d / df_j| with G r <= COND_MAX and eps G (|x|_inf + r) <=
     1 / sqrt(COND_MAX), r its radius; the test knows a lower bound of r (FPM: the support 2h
     before any widening; IFPM: the distance to the nearest other particle), which makes these
     checks necessary conditions of the library's own, and it measures G exactly, from the
     responses to unit fields; and it reproduces the linear field;
   - any row: a finite value and gradient, the value of the linear field. */
#include "ifpm_test.h"

static const double cond_max = 1e8; /* IFPM_PARAM_COND_MAX's default */
static const double slope[3] = {2.0, -3.0, 0.5};

typedef struct {
  size_t dim, n;   /* sources */
  size_t m;        /* rows (targets, or n) */
  double *x;       /* n * dim */
  double *y;       /* m * dim: where the rows are (x for a full init) */
  double origin[3];
} cloud;

static double linear_at(const double *x, size_t dim, const double *origin) {
  double f = 1.5;
  for (size_t d = 0; d < dim; ++d) f += slope[d] * (x[d] - origin[d]);
  return f;
}

/* The coordinate `value` moved by `ulps` units in the last place (-1, 0, +1, ...). */
static double ulps_from(double value, int ulps) {
  for (; ulps > 0; --ulps) value = nextafter(value, INFINITY);
  for (; ulps < 0; ++ulps) value = nextafter(value, -INFINITY);
  return value;
}

/* Three layers 2.01 h apart across (y in 2D, z in 3D), the middle one at `across`; in each,
   a line of 21 (2D) or a 9 x 9 plane (3D) of particles spaced dx from `along` on, each moved
   across by -1, 0 or +1 ulp (a seeded draw). */
static cloud flat_layers(size_t dim, double along, double across, double dx, double h, uint64_t seed) {
  const size_t side = dim == 2 ? 21 : 9, per_layer = dim == 2 ? side : side * side;
  cloud c = {dim, 3 * per_layer, 3 * per_layer, NULL, NULL, {along, along, along}};
  c.origin[dim - 1] = across;
  c.x = malloc(c.n * dim * sizeof *c.x);
  for (size_t i = 0; i < c.n; ++i) {
    const size_t layer = i / per_layer, in_layer = i % per_layer;
    double *xi = &c.x[i * dim];
    xi[0] = along + dx * (double)(in_layer % side);
    if (dim == 3) xi[1] = along + dx * (double)(in_layer / side);
    const double level = across + ((double)layer - 1.0) * 2.01 * h;
    xi[dim - 1] = ulps_from(level, (int)(test_uniform(&seed) * 3.0) - 1);
  }
  c.y = c.x;
  return c;
}

/* Targets on the middle layer, halfway between its particles along the first axis. */
static void add_middle_targets(cloud *c, double dx) {
  const size_t dim = c->dim, per_layer = c->n / 3;
  c->m = per_layer;
  c->y = malloc(c->m * dim * sizeof *c->y);
  for (size_t t = 0; t < c->m; ++t) {
    const double *source = &c->x[(per_layer + t) * dim];
    for (size_t d = 0; d < dim; ++d) c->y[t * dim + d] = source[d];
    c->y[t * dim] += 0.5 * dx;
  }
}

static void free_cloud(cloud *c) {
  if (c->y != c->x) free(c->y);
  free(c->x);
}

typedef struct {
  double *value, *grad, *cond, *gain; /* gain: G per row */
  unsigned *flags;
} rows;

static void free_rows(rows *r) {
  free(r->value); free(r->grad); free(r->cond); free(r->gain); free(r->flags);
}

/* G of every row: the largest over d of sum_j |dgrad_d/df_j|, from apply_many on unit fields
   in batches (grad is linear in f, so each response is one weight, the reference's included). */
static void measure_gains(const ifpm_approx *a, size_t n, size_t m, size_t dim, double *gain) {
  enum { batch = 32 };
  double *f = malloc(n * batch * sizeof *f), *grad = malloc(m * batch * dim * sizeof *grad);
  double *sums = calloc(m * dim, sizeof *sums);
  for (size_t first = 0; first < n; first += batch) {
    const size_t k = n - first < batch ? n - first : batch;
    for (size_t j = 0; j < n; ++j)
      for (size_t c = 0; c < k; ++c) f[j * k + c] = j == first + c ? 1.0 : 0.0;
    IFPM_ASSERT_OK(ifpm_approx_apply_many(a, k, f, NULL, grad));
    for (size_t i = 0; i < m; ++i)
      for (size_t c = 0; c < k; ++c)
        for (size_t d = 0; d < dim; ++d) sums[i * dim + d] += fabs(grad[(i * k + c) * dim + d]);
  }
  for (size_t i = 0; i < m; ++i) {
    gain[i] = 0;
    for (size_t d = 0; d < dim; ++d) gain[i] = fmax(gain[i], sums[i * dim + d]);
  }
  free(f); free(grad); free(sums);
}

/* Runs method (order, threads) on the cloud with the linear field: values, gradients,
   diagnostics and the measured gains of its rows. h <= 0: ifpm without a kernel. */
static rows run(const char *method, const cloud *c, double h, int order, int threads) {
  const size_t dim = c->dim, n = c->n, m = c->m;
  rows r = {malloc(m * sizeof(double)), malloc(m * dim * sizeof(double)), malloc(m * sizeof(double)),
            malloc(m * sizeof(double)), malloc(m * sizeof(unsigned))};
  double *f = malloc(n * sizeof *f);
  for (size_t i = 0; i < n; ++i) f[i] = linear_at(&c->x[i * dim], dim, c->origin);
  ifpm_particles *p = test_particles(dim, n, c->x, 0);
  IFPM_ASSERT_OK(ifpm_particles_volumes_uniform(p, pow(0.1, (double)dim)));
  ifpm_kernel *k = h > 0 ? ifpm_kernel_alloc(ifpm_kernel_cubic_spline, dim, h) : NULL;
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_type_by_name(method), dim, k);
  assert_non_null(a);
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_ORDER, order));
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_THREADS, threads));
  if (c->y == c->x)
    IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  else
    IFPM_ASSERT_OK(ifpm_approx_init_targets(a, p, c->y, m));
  IFPM_ASSERT_OK(ifpm_approx_apply(a, f, r.value, r.grad));
  IFPM_ASSERT_OK(ifpm_approx_diagnostics(a, r.cond, r.flags));
  measure_gains(a, n, m, dim, r.gain);
  ifpm_approx_free(a);
  ifpm_kernel_free(k);
  ifpm_particles_free(p);
  free(f);
  return r;
}

/* Distance from row t's point to the nearest source at a distance above 0. */
static double nearest_other(const cloud *c, size_t t) {
  double best = INFINITY;
  for (size_t j = 0; j < c->n; ++j) {
    double r2 = 0;
    for (size_t d = 0; d < c->dim; ++d) {
      const double r = c->x[j * c->dim + d] - c->y[t * c->dim + d];
      r2 += r * r;
    }
    if (r2 > 0) best = fmin(best, sqrt(r2));
  }
  return best;
}

static int full_order(unsigned flags) {
  return (flags & (IFPM_FLAG_ILL_CONDITIONED | IFPM_FLAG_REDUCED_ORDER | IFPM_FLAG_ISOLATED)) == 0;
}

/* The promises of the top of the file on every row; returns the rows of full order. h > 0:
   FPM's support radius 2h; else IFPM's nearest distance. */
static size_t assert_rows(const cloud *c, const rows *r, double h, double grad_tol) {
  const size_t dim = c->dim;
  size_t kept = 0;
  for (size_t t = 0; t < c->m; ++t) {
    const double *y = &c->y[t * dim];
    IFPM_ASSERT_REL(r->value[t], linear_at(y, dim, c->origin), 1e-12, 1.0);
    for (size_t d = 0; d < dim; ++d)
      if (!isfinite(r->grad[t * dim + d])) fail_msg("row %zu: gradient %zu not finite", t, d);
    if (!full_order(r->flags[t])) continue;
    ++kept;
    const double radius = h > 0 ? 2 * h : nearest_other(c, t);
    double magnitude = 0;
    for (size_t d = 0; d < dim; ++d) magnitude = fmax(magnitude, fabs(y[d]));
    if (!(r->gain[t] * radius <= cond_max))
      fail_msg("row %zu (flags %u): amplification %.3g > %.3g", t, r->flags[t], r->gain[t] * radius, cond_max);
    const double position_error = DBL_EPSILON * r->gain[t] * (magnitude + radius);
    if (!(position_error <= 1 / sqrt(cond_max)))
      fail_msg("row %zu (flags %u): position error %.3g > %.3g", t, r->flags[t], position_error, 1 / sqrt(cond_max));
    for (size_t d = 0; d < dim; ++d) IFPM_ASSERT_NEAR(r->grad[t * dim + d], slope[d], grad_tol);
  }
  return kept;
}

/* The same rows, bit for bit, on 1 and 2 threads. */
static void assert_same_rows(const rows *a, const rows *b, size_t m, size_t dim) {
  assert_memory_equal(a->value, b->value, m * sizeof(double));
  assert_memory_equal(a->grad, b->grad, m * dim * sizeof(double));
  assert_memory_equal(a->flags, b->flags, m * sizeof(unsigned));
}

static size_t count_with(const rows *r, size_t m, unsigned flag) {
  size_t count = 0;
  for (size_t t = 0; t < m; ++t) count += (r->flags[t] & flag) != 0;
  return count;
}

/* One case: method at orders 1 and 2, on 1 and 2 threads. Every row is repaired to full order
   (measured): FPM widens each support once, which then reaches the layers 2.01 h away (all
   rows SUPPORT_WIDENED); IFPM takes a stencil off the layer, by its search (flag OK) or its
   repairs. Their gradients are exact to f's rounding: eps |f| (|f| <= 6) times G (at most 7.5
   for FPM at order 1, 60 for IFPM at order 2, measured) is 8e-14; measured at most 9.2e-14. */
static void check_case(const cloud *c, const char *method, double h) {
  for (int order = 1; order <= 2; ++order) {
    rows one = run(method, c, h, order, 1), two = run(method, c, h, order, 2);
    assert_same_rows(&one, &two, c->m, c->dim);
    assert_int_equal(assert_rows(c, &one, h, 1e-12), c->m);
    if (h > 0) assert_int_equal(count_with(&one, c->m, IFPM_FLAG_SUPPORT_WIDENED), c->m);
    free_rows(&one);
    free_rows(&two);
  }
}

static const double dx = 0.1, h = 0.25; /* a support of radius 0.5 holds 11 particles of a line */

/* The layers of flat_layers at (along, across), each method at its particles and then at targets
   on the middle layer. */
static void check_layers(size_t dim, double along, double across, uint64_t seed) {
  cloud c = flat_layers(dim, along, across, dx, h, seed);
  for (int at_targets = 0; at_targets < 2; ++at_targets) {
    if (at_targets) add_middle_targets(&c, dx);
    check_case(&c, "fpm", h);
    check_case(&c, "ifpm", 0);
  }
  free_cloud(&c);
}

static void test_line_near_a_quarter(void **state) {
  (void)state;
  check_layers(2, 0.0, 0.25, 1);
}

static void test_line_near_a_million(void **state) {
  (void)state;
  check_layers(2, 1e6, 1e6 + 0.25, 2);
}

static void test_plane_near_a_quarter(void **state) {
  (void)state;
  check_layers(3, 0.0, 0.25, 3);
}

static void test_plane_near_a_million(void **state) {
  (void)state;
  check_layers(3, 1e6, 1e6 + 0.25, 4);
}

/* The Taylor-Green vortex's velocity, u = -cos 2 pi x sin 2 pi y, v = sin 2 pi x cos 2 pi y. */
static void taylor_green_velocity(const double *x, double *v) {
  v[0] = -cos(2 * M_PI * x[0]) * sin(2 * M_PI * x[1]);
  v[1] = sin(2 * M_PI * x[0]) * cos(2 * M_PI * x[1]);
}

/* A stagnation-point squeeze: the 50 x 50 cell-centred grid on the unit square, offset by 1e-15
   (4.5 ulps of 0.25) in x and y, advected by the Taylor-Green velocity for 280 RK4 steps of 0.02
   (positions wrapped into [0, 1): the field is 1-periodic). The grid's column at x = 0.25 passes
   the saddle (0.25, 0.25) just off its stable manifold and lingers there: its offsets across
   y = 0.25 are compressed to a few ulps while the rows beside it are pushed away. Before the
   rows were checked, FPM returned 4 rows of full order above the limits (G 2h up to 1.9e13),
   IFPM 89. */
static void test_taylor_green_squeeze(void **state) {
  (void)state;
  const size_t side = 50, n = side * side;
  cloud c = {2, n, n, malloc(n * 2 * sizeof(double)), NULL, {0, 0, 0}};
  for (size_t i = 0; i < n; ++i) {
    c.x[2 * i] = ((double)(i % side) + 0.5) / (double)side + 1e-15;
    c.x[2 * i + 1] = ((double)(i / side) + 0.5) / (double)side + 1e-15;
  }
  c.y = c.x;
  const double dt = 0.02;
  for (int step = 0; step < 280; ++step)
    for (size_t i = 0; i < n; ++i) {
      double *x = &c.x[2 * i], k[4][2], at[2];
      taylor_green_velocity(x, k[0]);
      for (int stage = 1; stage < 4; ++stage) {
        const double fraction = stage == 3 ? 1.0 : 0.5;
        for (int d = 0; d < 2; ++d) at[d] = x[d] + fraction * dt * k[stage - 1][d];
        taylor_green_velocity(at, k[stage]);
      }
      for (int d = 0; d < 2; ++d) {
        x[d] += dt / 6 * (k[0][d] + 2 * k[1][d] + 2 * k[2][d] + k[3][d]);
        x[d] -= floor(x[d]);
      }
    }
  /* Measured: FPM keeps every row at full order (order 1 widens 12 supports, order 2 none);
     IFPM flags 56 rows at order 1 ILL_CONDITIONED | REDUCED_ORDER (particles collapsed onto the
     saddles) and none at order 2. The linear field's gradient on the rows of full order errs by
     f's rounding times G (at most 1.2e4): at most 2.9e-12 measured. */
  const double spacing = 1.0 / (double)side;
  for (int order = 1; order <= 2; ++order) {
    const double fpm_h = (order == 1 ? 1.2 : 1.6) * spacing;
    rows fpm = run("fpm", &c, fpm_h, order, 1), ifpm = run("ifpm", &c, 0, order, 1);
    assert_int_equal(assert_rows(&c, &fpm, fpm_h, 1e-10), n);
    IFPM_ASSERT_AT_MOST(count_with(&fpm, n, IFPM_FLAG_SUPPORT_WIDENED), n / 100);
    IFPM_ASSERT_AT_MOST(n - assert_rows(&c, &ifpm, 0, 1e-10), 3 * n / 100);
    free_rows(&fpm);
    free_rows(&ifpm);
  }
  free_cloud(&c);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_line_near_a_quarter),
      cmocka_unit_test(test_line_near_a_million),
      cmocka_unit_test(test_plane_near_a_quarter),
      cmocka_unit_test(test_plane_near_a_million),
      cmocka_unit_test(test_taylor_green_squeeze),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
