/* Approximators: FPM and IFPM reproduce constants and linear fields (value and gradient) in
   1D, 2D and 3D on random and uniform sets; SPH does not; the plan/apply life cycle and the
   parameter interface. */
#include <stdbool.h>

#include "ifpm_test.h"

typedef enum { LAYOUT_UNIFORM, LAYOUT_RANDOM } layout_t;

typedef struct {
  size_t dim, n;
  double *x;
  double spacing;
} point_set;

/* About `target` particles in the unit box: a grid with the same count per axis, or random. */
static point_set make_set(size_t dim, size_t target, layout_t layout, uint64_t seed) {
  point_set s = {dim, 0, NULL, 0};
  const size_t per_axis = (size_t)llround(pow((double)target, 1.0 / (double)dim));
  if (layout == LAYOUT_UNIFORM) {
    s.n = 1;
    for (size_t d = 0; d < dim; ++d) s.n *= per_axis;
    s.x = malloc(s.n * dim * sizeof *s.x);
    for (size_t i = 0; i < s.n; ++i) {
      size_t rest = i;
      for (size_t d = 0; d < dim; ++d) {
        s.x[i * dim + d] = (double)(rest % per_axis) / (double)(per_axis - 1);
        rest /= per_axis;
      }
    }
    s.spacing = 1.0 / (double)(per_axis - 1);
  } else {
    s.n = target;
    s.x = test_random_points(s.n, dim, 1.0, seed);
    s.spacing = pow(1.0 / (double)s.n, 1.0 / (double)dim);
  }
  return s;
}

/* What a reproduction run found: the largest relative error of value and gradient for f = const
   and f linear over every particle (an ISOLATED one is checked here instead, exactly: FPM and
   IFPM keep f_i with gradient 0 there), and how the particles were flagged. */
typedef struct {
  double worst;
  size_t repaired; /* flags exactly STENCIL_REPAIRED: a full-order stencil, held to the same error */
  size_t isolated; /* flags exactly ISOLATED | REDUCED_ORDER */
  size_t widened;  /* flags exactly SUPPORT_WIDENED: a full-order system on a wider support */
  size_t other;    /* any other flags */
} reproduction;

static reproduction reproduction_errors(const char *method, size_t dim, layout_t layout) {
  point_set s = make_set(dim, dim == 1 ? 200 : dim == 2 ? 900 : 1000, layout, 11 + dim);
  ifpm_approx *a = test_fixture((test_setup){.method = method, .dim = dim, .h = 1.2 * s.spacing, .n = s.n,
                                             .x = s.x, .volume = 1.0 / (double)s.n});
  double *f = malloc(s.n * sizeof *f), *value = malloc(s.n * sizeof *value);
  double *grad = malloc(s.n * dim * sizeof *grad);
  unsigned *flags = malloc(s.n * sizeof *flags);
  IFPM_ASSERT_OK(ifpm_approx_diagnostics(a, NULL, flags));
  /* SPH's isolated particle is f_i W(0) V_i, no promise: it counts in SPH's error like the rest. */
  const bool corrected = strcmp(method, "sph") != 0;
  reproduction result = {0, 0, 0, 0, 0};
  for (size_t i = 0; i < s.n; ++i) {
    result.repaired += flags[i] == IFPM_FLAG_STENCIL_REPAIRED;
    result.isolated += flags[i] == (IFPM_FLAG_ISOLATED | IFPM_FLAG_REDUCED_ORDER);
    result.widened += flags[i] == IFPM_FLAG_SUPPORT_WIDENED;
    result.other += flags[i] != IFPM_FLAG_OK && flags[i] != IFPM_FLAG_STENCIL_REPAIRED &&
                    flags[i] != (IFPM_FLAG_ISOLATED | IFPM_FLAG_REDUCED_ORDER) && flags[i] != IFPM_FLAG_SUPPORT_WIDENED;
  }
  assert_int_equal(result.repaired + result.isolated + result.widened + result.other, ifpm_approx_count_flagged(a));
  for (int linear = 0; linear < 2; ++linear) {
    for (size_t i = 0; i < s.n; ++i) f[i] = linear ? test_linear_at(&s.x[i * dim], dim) : 4.0;
    IFPM_ASSERT_OK(ifpm_approx_apply(a, f, value, grad));
    for (size_t i = 0; i < s.n; ++i) {
      if (corrected && (flags[i] & IFPM_FLAG_ISOLATED)) {
        IFPM_ASSERT_NEAR(value[i], f[i], 0);
        for (size_t d = 0; d < dim; ++d) IFPM_ASSERT_NEAR(grad[i * dim + d], 0, 0);
        continue;
      }
      result.worst = fmax(result.worst, fabs(value[i] - f[i]) / fmax(fabs(f[i]), 1.0));
      for (size_t d = 0; d < dim; ++d)
        result.worst = fmax(result.worst, fabs(grad[i * dim + d] - (linear ? TEST_SLOPE[d] : 0.0)) / 3.0);
    }
  }
  free(f);
  free(value);
  free(grad);
  free(flags);
  free(s.x);
  ifpm_approx_free(a);
  return result;
}

static void test_fpm_ifpm_reproduce_linear_fields(void **state) {
  (void)state;
  const char *methods[] = {"fpm", "ifpm"};
  /* Bounds on the flagged particles, [method][dim - 1][uniform, random], with the counts
     measured when they were set:
     - FPM widens the support (SUPPORT_REPAIR, the default) of particles of the random sets
       whose support holds too few neighbours: in 1D those whose gaps on both sides exceed the
       support 2.4 dx (expected 200 e^-4.8 = 1.6; 3 measured, the 0.1 behaviour isolated them)
       and others with faint neighbours (1D 12 of 200, 2D 4 of 900, 3D 0 of 1000 measured); it flags nothing else
       and isolates no one.
     - IFPM repairs thin nearest simplices of the random sets (1D 7 of 200, 2D 62 of 900, 3D
       83 of 1000 measured) and, on the 3D grid, face particles whose four nearest -- five at
       one distance up to the rounding of k/9 -- lie in the face (58 measured). A repair firing
       on well-conditioned stencils, or a degenerate one left unrepaired, breaks these. */
  const size_t max_widened[2][3][2] = {{{0, 18}, {0, 8}, {0, 3}}, {{0, 0}, {0, 0}, {0, 0}}};
  const size_t max_repaired[2][3][2] = {{{0, 0}, {0, 0}, {0, 0}}, {{0, 12}, {0, 80}, {75, 110}}};
  for (int m = 0; m < 2; ++m)
    for (size_t dim = 1; dim <= 3; ++dim)
      for (int layout = 0; layout < 2; ++layout) {
        const reproduction r = reproduction_errors(methods[m], dim, (layout_t)layout);
        const char *layout_name = layout ? "random" : "uniform";
        if (r.isolated != 0 || r.widened > max_widened[m][dim - 1][layout] ||
            r.repaired > max_repaired[m][dim - 1][layout] || r.other != 0)
          fail_msg("%s %zuD %s: %zu isolated (none expected), %zu widened (at most %zu), %zu repaired (at most %zu), "
                   "%zu flagged otherwise",
                   methods[m], dim, layout_name, r.isolated, r.widened, max_widened[m][dim - 1][layout], r.repaired,
                   max_repaired[m][dim - 1][layout], r.other);
        /* every particle but the isolated ones, repaired or not: full first order */
        if (!(r.worst <= 1e-12))
          fail_msg("%s %zuD %s: relative error %.3g > 1e-12", methods[m], dim, layout_name, r.worst);
      }
}

/* SPH's worst relative error on the random sets, measured: 604.57335582311487 (1D),
   59.945511248323676 (2D), 16.145281362213897 (3D), the gradients of boundary particles, which
   see half a kernel. SPH solves nothing: these are kernel sums, which a change of summation
   order moves by rounding (~1e-15 relative); pinned to 1e-9 relative, a million times that,
   so that any change to SPH's sums, kernels or supports fails here (not just an exact one). */
static void test_sph_does_not_reproduce_linear_fields(void **state) {
  (void)state;
  const double measured[3] = {604.57335582311487, 59.945511248323676, 16.145281362213897};
  for (size_t dim = 1; dim <= 3; ++dim)
    IFPM_ASSERT_REL(reproduction_errors("sph", dim, LAYOUT_RANDOM).worst, measured[dim - 1], 1e-9, 0);
}

/* IFPM interior particles of a uniform 1D set: central difference, value error dx^2 for x^2. */
static void test_ifpm_quadratic_error_is_dx_squared(void **state) {
  (void)state;
  const size_t n = 101;
  const double dx = 0.01;
  double x[101], f[101], value[101], grad[101];
  for (size_t i = 0; i < n; ++i) {
    x[i] = (double)i * dx;
    f[i] = x[i] * x[i];
  }
  ifpm_particles *p = test_particles(1, n, x, dx);
  ifpm_approx *a = test_approx("ifpm", NULL, p);
  IFPM_ASSERT_OK(ifpm_approx_apply(a, f, value, grad));
  for (size_t i = 1; i + 1 < n; ++i) {
    IFPM_ASSERT_NEAR(value[i] - f[i], dx * dx, 1e-14);
    IFPM_ASSERT_NEAR(grad[i], 2 * x[i], 1e-12);
  }
  IFPM_ASSERT_NEAR(value[0] - f[0], -2 * dx * dx, 1e-14); /* extrapolated from x1, x2 */
  ifpm_approx_free(a);
  ifpm_particles_free(p);
}

/* value or grad may be NULL; the other output is the same as with both. */
static void test_apply_optional_outputs(void **state) {
  (void)state;
  point_set s = make_set(2, 400, LAYOUT_RANDOM, 5);
  ifpm_approx *a = test_fixture((test_setup){.method = "fpm", .dim = 2, .kernel = ifpm_kernel_wendland_c2,
                                             .h = 1.3 * s.spacing, .n = s.n, .x = s.x, .volume = 1.0 / (double)s.n});
  double *f = malloc(s.n * sizeof *f), *v1 = malloc(s.n * sizeof *v1), *v2 = malloc(s.n * sizeof *v2);
  double *g1 = malloc(2 * s.n * sizeof *g1), *g2 = malloc(2 * s.n * sizeof *g2);
  for (size_t i = 0; i < s.n; ++i) f[i] = sin(3 * s.x[2 * i]) * cos(2 * s.x[2 * i + 1]);
  IFPM_ASSERT_OK(ifpm_approx_apply(a, f, v1, g1));
  IFPM_ASSERT_OK(ifpm_approx_apply(a, f, v2, NULL));
  IFPM_ASSERT_OK(ifpm_approx_apply(a, f, NULL, g2));
  IFPM_ASSERT_OK(ifpm_approx_apply(a, f, NULL, NULL));
  assert_memory_equal(v1, v2, s.n * sizeof *v1);
  assert_memory_equal(g1, g2, 2 * s.n * sizeof *g1);
  free(f); free(v1); free(v2); free(g1); free(g2); free(s.x);
  ifpm_approx_free(a);
}

/* Every kernel gives FPM its linear reproduction; the kernel copy outlives the caller's. */
static void test_fpm_with_every_kernel(void **state) {
  (void)state;
  const char *kernels[] = {"cubic_spline", "quintic_spline", "wendland_c2", "gaussian"};
  point_set s = make_set(2, 500, LAYOUT_RANDOM, 9);
  ifpm_particles *p = test_particles(2, s.n, s.x, 1.0 / (double)s.n);
  double *f = malloc(s.n * sizeof *f), *value = malloc(s.n * sizeof *value);
  double *grad = malloc(2 * s.n * sizeof *grad);
  for (size_t i = 0; i < s.n; ++i) f[i] = test_linear_at(&s.x[2 * i], 2);
  for (int kk = 0; kk < 4; ++kk) {
    ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_type_by_name(kernels[kk]), 2, 1.2 * s.spacing);
    ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_fpm, 2, k);
    ifpm_kernel_free(k); /* the approximator keeps its own copy */
    IFPM_ASSERT_OK(ifpm_approx_init(a, p));
    IFPM_ASSERT_OK(ifpm_approx_apply(a, f, value, grad));
    for (size_t i = 0; i < s.n; ++i) {
      IFPM_ASSERT_REL(value[i], f[i], 1e-12, 1.0);
      IFPM_ASSERT_NEAR(grad[2 * i], TEST_SLOPE[0], 1e-10);
      IFPM_ASSERT_NEAR(grad[2 * i + 1], TEST_SLOPE[1], 1e-10);
    }
    ifpm_approx_free(a);
  }
  free(f); free(value); free(grad); free(s.x);
  ifpm_particles_free(p);
}

/* After the particles move, init again: the new plan follows the new positions. */
static void test_reinit_after_move(void **state) {
  (void)state;
  point_set s = make_set(2, 300, LAYOUT_RANDOM, 21);
  ifpm_particles *p = test_particles(2, s.n, s.x, 1.0 / (double)s.n);
  ifpm_approx *a = test_approx("ifpm", NULL, p);
  for (size_t e = 0; e < 2 * s.n; ++e) s.x[e] = 5.0 + 2.0 * s.x[e]; /* moved and stretched */
  IFPM_ASSERT_OK(ifpm_particles_set_positions(p, s.x));
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  double *f = malloc(s.n * sizeof *f), *value = malloc(s.n * sizeof *value);
  double *grad = malloc(2 * s.n * sizeof *grad);
  for (size_t i = 0; i < s.n; ++i) f[i] = test_linear_at(&s.x[2 * i], 2);
  IFPM_ASSERT_OK(ifpm_approx_apply(a, f, value, grad));
  for (size_t i = 0; i < s.n; ++i) {
    IFPM_ASSERT_REL(value[i], f[i], 1e-12, 1.0);
    IFPM_ASSERT_NEAR(grad[2 * i + 1], TEST_SLOPE[1], 1e-10);
  }
  assert_int_equal(ifpm_approx_size(a), s.n);
  free(f); free(value); free(grad); free(s.x);
  ifpm_approx_free(a);
  ifpm_particles_free(p);
}

/* ifpm_approx_clear forgets the plan (apply, diagnostics and the Laplacian refuse with
   IFPM_ESTATE and write nothing, the counts read 0), keeps the parameters, and the next init
   gives the bits of a fresh approximator's; NULL and a never-initialised approximator are no-ops. */
static void test_clear_forgets_the_plan(void **state) {
  (void)state;
  ifpm_approx_clear(NULL);
  point_set s = make_set(2, 400, LAYOUT_RANDOM, 23);
  ifpm_particles *p = test_particles(2, s.n, s.x, 1.0 / (double)s.n);
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 2, 1.3 * s.spacing);
  double *f = malloc(s.n * sizeof *f), *value = malloc(s.n * sizeof *value);
  double *grad = malloc(2 * s.n * sizeof *grad), *fresh_value = malloc(s.n * sizeof *fresh_value);
  double *fresh_grad = malloc(2 * s.n * sizeof *fresh_grad);
  for (size_t i = 0; i < s.n; ++i) f[i] = sin(3 * s.x[2 * i]) * cos(2 * s.x[2 * i + 1]);

  ifpm_approx *fresh = ifpm_approx_alloc(ifpm_approx_fpm, 2, k);
  IFPM_ASSERT_OK(ifpm_approx_set_param(fresh, IFPM_PARAM_COND_MAX, 1e6));
  IFPM_ASSERT_OK(ifpm_approx_init(fresh, p));
  IFPM_ASSERT_OK(ifpm_approx_apply(fresh, f, fresh_value, fresh_grad));

  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_fpm, 2, k);
  ifpm_approx_clear(a); /* nothing to forget yet */
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_COND_MAX, 1e6));
  for (int round = 0; round < 3; ++round) {
    IFPM_ASSERT_OK(ifpm_approx_init(a, p));
    assert_int_equal(ifpm_approx_size(a), s.n);
    ifpm_approx_clear(a);
    assert_int_equal(ifpm_approx_size(a), 0);
    assert_int_equal(ifpm_approx_sources(a), 0);
    assert_int_equal(ifpm_approx_stencil_entries(a), 0);
    for (size_t i = 0; i < s.n; ++i) value[i] = -7.0;
    assert_int_equal(ifpm_approx_apply(a, f, value, grad), IFPM_ESTATE);
    assert_int_equal(ifpm_approx_diagnostics(a, NULL, NULL), IFPM_ESTATE);
    assert_int_equal(ifpm_approx_apply_laplacian(a, f, value), IFPM_ESTATE);
    for (size_t i = 0; i < s.n; ++i) assert_true(value[i] == -7.0);
  }
  double cond_max = 0;
  IFPM_ASSERT_OK(ifpm_approx_get_param(a, IFPM_PARAM_COND_MAX, &cond_max));
  IFPM_ASSERT_NEAR(cond_max, 1e6, 0);
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  IFPM_ASSERT_OK(ifpm_approx_apply(a, f, value, grad));
  assert_memory_equal(value, fresh_value, s.n * sizeof *value);
  assert_memory_equal(grad, fresh_grad, 2 * s.n * sizeof *grad);
  ifpm_approx_clear(a);
  ifpm_approx_clear(a); /* twice is harmless */
  free(f), free(value), free(grad), free(fresh_value), free(fresh_grad), free(s.x);
  ifpm_approx_free(a);
  ifpm_approx_free(fresh);
  ifpm_kernel_free(k);
  ifpm_particles_free(p);
}

static void test_names_and_parameters(void **state) {
  (void)state;
  assert_ptr_equal(ifpm_approx_type_by_name("sph"), ifpm_approx_sph);
  assert_ptr_equal(ifpm_approx_type_by_name("fpm"), ifpm_approx_fpm);
  assert_ptr_equal(ifpm_approx_type_by_name("ifpm"), ifpm_approx_ifpm);
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_ifpm, 3, NULL);
  assert_string_equal(ifpm_approx_name(a), "ifpm");
  assert_int_equal(ifpm_approx_dim(a), 3);
  assert_int_equal(ifpm_approx_dim(NULL), 0);
  double value;
  IFPM_ASSERT_OK(ifpm_approx_get_param(a, IFPM_PARAM_ORDER, &value));
  IFPM_ASSERT_NEAR(value, 1.0, 0);
  IFPM_ASSERT_OK(ifpm_approx_get_param(a, IFPM_PARAM_COND_MAX, &value));
  IFPM_ASSERT_NEAR(value, 1e8, 0);
  IFPM_ASSERT_OK(ifpm_approx_get_param(a, IFPM_PARAM_STENCIL_COND, &value));
  IFPM_ASSERT_NEAR(value, 100, 0);
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_COND_MAX, 1e6));
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_THREADS, 2));
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_STRICT, 1));
  IFPM_ASSERT_OK(ifpm_approx_get_param(a, IFPM_PARAM_COND_MAX, &value));
  IFPM_ASSERT_NEAR(value, 1e6, 0);
  IFPM_ASSERT_OK(ifpm_approx_get_param(a, IFPM_PARAM_THREADS, &value));
  IFPM_ASSERT_NEAR(value, 2, 0);
  IFPM_ASSERT_OK(ifpm_approx_get_param(a, IFPM_PARAM_STRICT, &value));
  IFPM_ASSERT_NEAR(value, 1, 0);
  assert_int_equal(ifpm_approx_size(a), 0);
  assert_int_equal(ifpm_approx_count_flagged(a), 0);
  ifpm_approx_free(a);
  ifpm_approx_free(NULL);
}

/* Diagnostics of a regular interior set: every system well conditioned, nothing flagged. */
static void test_diagnostics_of_a_regular_set(void **state) {
  (void)state;
  point_set s = make_set(2, 400, LAYOUT_UNIFORM, 0);
  ifpm_particles *p = test_particles(2, s.n, s.x, s.spacing * s.spacing);
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 2, 1.2 * s.spacing);
  const char *methods[] = {"sph", "fpm", "ifpm"};
  double *cond = malloc(s.n * sizeof *cond);
  unsigned *flags = malloc(s.n * sizeof *flags);
  for (int m = 0; m < 3; ++m) {
    ifpm_approx *a = test_approx(methods[m], k, p);
    IFPM_ASSERT_OK(ifpm_approx_diagnostics(a, cond, flags));
    assert_int_equal(ifpm_approx_count_flagged(a), 0);
    for (size_t i = 0; i < s.n; ++i) {
      assert_int_equal(flags[i], IFPM_FLAG_OK);
      assert_true(cond[i] >= 1.0 && cond[i] < 100.0);
    }
    IFPM_ASSERT_OK(ifpm_approx_diagnostics(a, NULL, NULL));
    assert_true(ifpm_approx_stencil_entries(a) >= s.n);
    ifpm_approx_free(a);
  }
  free(cond); free(flags); free(s.x);
  ifpm_kernel_free(k);
  ifpm_particles_free(p);
}

/* SPH's stencils hold every particle strictly within the support and no other: their total
   against a brute-force count of the pairs, the squared distance summed coordinate by
   coordinate as the library sums it. Three sets per dimension:
   - a lattice of spacing 1/16 with support 3/16: many pairs lie exactly at the support
     (excluded) and many points exactly on the search grid's cell boundaries (its cells are
     as wide as the support);
   - random points;
   - along each axis, a point 1e-8 support past a cell boundary and one just inside its
     support 1e-9 support past the next boundary, which a cell range cut without its margin
     for rounding (or with a negative one) loses. */
static size_t pairs_within(const double *x, size_t n, size_t dim, double radius) {
  size_t pairs = 0;
  for (size_t i = 0; i < n; ++i)
    for (size_t j = 0; j < n; ++j) {
      double dist2 = 0;
      for (size_t d = 0; d < dim; ++d) dist2 += (x[j * dim + d] - x[i * dim + d]) * (x[j * dim + d] - x[i * dim + d]);
      pairs += dist2 < radius * radius;
    }
  return pairs;
}

static void test_stencils_are_the_particles_within_the_support(void **state) {
  (void)state;
  for (size_t dim = 1; dim <= 3; ++dim) {
    for (int set = 0; set < 3; ++set) {
      const size_t per_axis = dim == 1 ? 161 : dim == 2 ? 41 : 12;
      size_t n = 1;
      for (size_t d = 0; d < dim; ++d) n *= per_axis;
      double *x = NULL, h = 1.5 / 16;
      if (set == 0) {
        x = malloc(n * dim * sizeof *x);
        for (size_t i = 0; i < n; ++i)
          for (size_t d = 0, rest = i; d < dim; ++d, rest /= per_axis) x[i * dim + d] = (double)(rest % per_axis) / 16;
      } else if (set == 1) {
        x = test_random_points(n, dim, 1.0, 90 + dim);
        h = 1.2 * pow(1.0 / (double)n, 1.0 / (double)dim);
      } else {
        n = 1 + 2 * dim;  /* the origin (the grid's corner), then a pair per axis */
        x = calloc(n * dim, sizeof *x);
        const double support = 2 * h;  /* the cubic spline's */
        for (size_t a = 0; a < dim; ++a) {
          x[(1 + 2 * a) * dim + a] = support * (1 + 1e-8);
          x[(2 + 2 * a) * dim + a] = support * (1 + 1e-8) + support * (1 - 1e-9);
        }
      }
      ifpm_particles *p = test_particles(dim, n, x, 1.0 / (double)n);
      ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, dim, h);
      ifpm_approx *a = test_approx("sph", k, p);
      const size_t expected = pairs_within(x, n, dim, ifpm_kernel_support(k));
      assert_true(expected > (set == 2 ? n : 4 * n)); /* neighbours besides the particle itself */
      assert_int_equal(ifpm_approx_stencil_entries(a), expected);
      ifpm_approx_free(a);
      ifpm_kernel_free(k);
      ifpm_particles_free(p);
      free(x);
    }
  }
}

/* 1D IFPM takes the two nearest other particles, ties in distance to the lower index: checked
 * against a brute-force choice on 3000 points rounded to multiples of 2^-16 (so that exact
 * duplicates and exact ties in distance occur), through the gradient of a random field,
 * g_i = (f_j1 - f_j2) / (x_j1 - x_j2), at every particle whose stencil was not repaired. */
static void test_ifpm_1d_nearest_two_with_ties(void **state) {
  (void)state;
  const size_t n = 3000;
  uint64_t seed = 7;
  double *x = malloc(n * sizeof *x), *f = malloc(n * sizeof *f), *grad = malloc(n * sizeof *grad);
  unsigned *flags = malloc(n * sizeof *flags);
  assert_non_null(x), assert_non_null(f), assert_non_null(grad), assert_non_null(flags);
  for (size_t i = 0; i < n; ++i) x[i] = floor(65536.0 * test_uniform(&seed)) / 65536.0, f[i] = test_uniform(&seed);
  ifpm_particles *p = test_particles(1, n, x, 0);
  ifpm_approx *a = test_approx("ifpm", NULL, p);
  IFPM_ASSERT_OK(ifpm_approx_apply(a, f, NULL, grad));
  IFPM_ASSERT_OK(ifpm_approx_diagnostics(a, NULL, flags));
  size_t checked = 0, decided_by_index = 0;
  for (size_t i = 0; i < n; ++i) {
    size_t best[3] = {n, n, n}; /* the three nearest by (distance^2, index) */
    for (size_t j = 0; j < n; ++j) {
      if (j == i) continue;
      const double d2 = (x[j] - x[i]) * (x[j] - x[i]);
      for (int r = 0; r < 3; ++r) {
        const double b2 = best[r] == n ? INFINITY : (x[best[r]] - x[i]) * (x[best[r]] - x[i]);
        if (d2 < b2 || (d2 == b2 && j < best[r])) {
          for (int s = 2; s > r; --s) best[s] = best[s - 1];
          best[r] = j;
          break;
        }
      }
    }
    if (fabs(x[best[1]] - x[i]) == fabs(x[best[2]] - x[i])) ++decided_by_index;
    if (flags[i] != IFPM_FLAG_OK) continue;
    const double expected = (f[best[0]] - f[best[1]]) / (x[best[0]] - x[best[1]]);
    IFPM_ASSERT_REL(grad[i], expected, 1e-9, 1e-9);
    ++checked;
  }
  print_message("%zu of %zu stencils checked, %zu with the second and third nearest at one distance\n", checked, n,
                decided_by_index);
  assert_true(checked > n / 2);
  assert_true(decided_by_index > 10);
  free(x), free(f), free(grad), free(flags);
  ifpm_approx_free(a);
  ifpm_particles_free(p);
}

/* The gradient of the linear interpolant through the dim + 1 points `nearest` (in 2D or 3D), by
 * Gaussian elimination with partial pivoting on [1, x_j] c = f_j; false if singular. */
static int interpolant_gradient(const double *x, const double *f, const size_t *nearest, size_t dim,
                                double *gradient) {
  double a[4][5];
  const size_t m = dim + 1;
  for (size_t r = 0; r < m; ++r) {
    a[r][0] = 1.0;
    for (size_t d = 0; d < dim; ++d) a[r][1 + d] = x[nearest[r] * dim + d];
    a[r][m] = f[nearest[r]];
  }
  for (size_t c = 0; c < m; ++c) {
    size_t pivot = c;
    for (size_t r = c + 1; r < m; ++r)
      if (fabs(a[r][c]) > fabs(a[pivot][c])) pivot = r;
    if (a[pivot][c] == 0) return 0;
    for (size_t e = 0; e <= m; ++e) {
      const double t = a[c][e];
      a[c][e] = a[pivot][e], a[pivot][e] = t;
    }
    for (size_t r = 0; r < m; ++r) {
      if (r == c) continue;
      const double factor = a[r][c] / a[c][c];
      for (size_t e = c; e <= m; ++e) a[r][e] -= factor * a[c][e];
    }
  }
  for (size_t d = 0; d < dim; ++d) gradient[d] = a[1 + d][m] / a[1 + d][1 + d];
  return 1;
}

/* 2D and 3D IFPM with STENCIL_SEARCH = 0 fits the dim + 1 nearest other particles, ties in
 * distance to the lower index: checked against a brute-force choice through the gradient of a
 * random field at every particle whose stencil was not repaired, on two sets of points rounded
 * to a lattice (exact ties and duplicates occur): one even, whose nearest sets come from a cell
 * grid, and one with half its points in a cluster a hundredth of the set wide, too crowded for
 * a grid, whose nearest sets come from the kd-tree. */
static void test_ifpm_nearest_sets_with_ties(void **state) {
  (void)state;
  const size_t n = 3000;
  for (size_t dim = 2; dim <= 3; ++dim) {
    for (int clustered = 0; clustered <= 1; ++clustered) {
      const double lattice = dim == 2 ? 256.0 : 32.0;
      uint64_t seed = 11 + dim + 2 * (uint64_t)clustered;
      double *x = malloc(n * dim * sizeof *x), *f = malloc(n * sizeof *f), *grad = malloc(n * dim * sizeof *grad);
      unsigned *flags = malloc(n * sizeof *flags);
      assert_non_null(x), assert_non_null(f), assert_non_null(grad), assert_non_null(flags);
      for (size_t i = 0; i < n; ++i) {
        const double width = clustered && i % 2 ? 0.01 : 1.0;
        for (size_t d = 0; d < dim; ++d)
          x[i * dim + d] = width * floor(lattice * test_uniform(&seed)) / lattice;
        f[i] = test_uniform(&seed);
      }
      ifpm_particles *p = test_particles(dim, n, x, 0);
      ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_ifpm, dim, NULL);
      IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_STENCIL_SEARCH, 0));
      IFPM_ASSERT_OK(ifpm_approx_init(a, p));
      IFPM_ASSERT_OK(ifpm_approx_apply(a, f, NULL, grad));
      IFPM_ASSERT_OK(ifpm_approx_diagnostics(a, NULL, flags));
      size_t checked = 0, decided_by_index = 0;
      for (size_t i = 0; i < n; ++i) {
        size_t best[5] = {n, n, n, n, n}; /* the dim + 2 nearest by (distance^2, index) */
        double best2[5] = {INFINITY, INFINITY, INFINITY, INFINITY, INFINITY};
        for (size_t j = 0; j < n; ++j) {
          if (j == i) continue;
          double d2 = 0;
          for (size_t d = 0; d < dim; ++d) d2 += (x[j * dim + d] - x[i * dim + d]) * (x[j * dim + d] - x[i * dim + d]);
          for (size_t r = 0; r < dim + 2; ++r)
            if (d2 < best2[r] || (d2 == best2[r] && j < best[r])) {
              for (size_t s = dim + 1; s > r; --s) best[s] = best[s - 1], best2[s] = best2[s - 1];
              best[r] = j, best2[r] = d2;
              break;
            }
        }
        if (best2[dim] == best2[dim + 1]) ++decided_by_index;
        double expected[3];
        if (flags[i] != IFPM_FLAG_OK || !interpolant_gradient(x, f, best, dim, expected)) continue;
        for (size_t d = 0; d < dim; ++d) IFPM_ASSERT_REL(grad[i * dim + d], expected[d], 1e-8, 1.0);
        ++checked;
      }
      print_message("%zuD%s: %zu of %zu stencils checked, %zu with the last nearest and the next at one distance\n",
                    dim, clustered ? ", clustered" : "", checked, n, decided_by_index);
      assert_true(checked > n / 2);
      assert_true(decided_by_index > 20);
      free(x), free(f), free(grad), free(flags);
      ifpm_approx_free(a);
      ifpm_particles_free(p);
    }
  }
}

/* Re-inits keep the temporaries one init freed for the next (large_memory.hpp): sizes chosen so
   that the sorted copy of the positions (16 bytes a particle) is just below 2 MB, when it comes
   from operator new, then exactly 2 MB, when it is mapped, then smaller and 2 MB again. Every
   plan gives a fresh approximator's bits, and a buffer handed to a request of the other kind
   would be freed wrongly (the ASan build reports the buffer leaked). SPH: the cheapest init
   that takes every temporary (its Laplacian keeps a copy of the sources too). */
static void test_reinit_across_the_temporaries_size_classes(void **state) {
  (void)state;
  enum { STEPS = 4, DIM = 2 };
  const size_t sizes[STEPS] = {131068, 131072, 70000, 131072};
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, DIM, 1.2 / sqrt(131072.0));
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_sph, DIM, k);
  for (int step = 0; step < STEPS; ++step) {
    const size_t n = sizes[step];
    double *x = test_random_points(n, DIM, 1.0, 7 + (uint64_t)step);
    double *f = malloc(n * sizeof *f), *value = malloc(n * sizeof *value);
    double *grad = malloc(n * DIM * sizeof *grad), *fresh_grad = malloc(n * DIM * sizeof *grad);
    double *fresh_value = malloc(n * sizeof *value);
    for (size_t i = 0; i < n; ++i) f[i] = test_linear_at(x + DIM * i, DIM) + x[DIM * i] * x[DIM * i + 1];
    ifpm_particles *p = test_particles(DIM, n, x, 1.0 / (double)n);
    ifpm_approx *fresh = test_approx("sph", k, p);
    IFPM_ASSERT_OK(ifpm_approx_apply(fresh, f, fresh_value, fresh_grad));
    IFPM_ASSERT_OK(ifpm_approx_init(a, p));
    IFPM_ASSERT_OK(ifpm_approx_apply(a, f, value, grad));
    assert_memory_equal(value, fresh_value, n * sizeof *value);
    assert_memory_equal(grad, fresh_grad, n * DIM * sizeof *grad);
    ifpm_approx_free(fresh);
    ifpm_particles_free(p);
    free(x), free(f), free(value), free(grad), free(fresh_value), free(fresh_grad);
  }
  ifpm_approx_free(a);
  ifpm_kernel_free(k);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_ifpm_1d_nearest_two_with_ties),
      cmocka_unit_test(test_ifpm_nearest_sets_with_ties),
      cmocka_unit_test(test_fpm_ifpm_reproduce_linear_fields),
      cmocka_unit_test(test_sph_does_not_reproduce_linear_fields),
      cmocka_unit_test(test_ifpm_quadratic_error_is_dx_squared),
      cmocka_unit_test(test_apply_optional_outputs),
      cmocka_unit_test(test_fpm_with_every_kernel),
      cmocka_unit_test(test_reinit_after_move),
      cmocka_unit_test(test_clear_forgets_the_plan),
      cmocka_unit_test(test_names_and_parameters),
      cmocka_unit_test(test_diagnostics_of_a_regular_set),
      cmocka_unit_test(test_stencils_are_the_particles_within_the_support),
      cmocka_unit_test(test_reinit_across_the_temporaries_size_classes),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
