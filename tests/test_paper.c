/* The paper's tables, with the settings of doc/paper.md: Tables 1-2 (10 particles on [0, 10],
   Voronoi volumes, h = 1), Table 4 (uniform particles on [0, 100], V = dx, h = 1.2 dx) and the
   2D analogue of Table 3 (5664 random particles in [0, 100]^2). */
#include "ifpm_test.h"

static const double table_x[10] = {0.3770, 2.3160, 3.9550, 4.8890, 6.2410,
                                   6.7910, 7.9620, 8.8520, 9.1330, 9.8800};
static const double table1_sph[10] = {0.8977, 1.2028, 1.1022, 1.0648, 1.0745,
                                      1.0971, 0.9539, 1.0076, 0.9476, 0.5817};
static const double table2_sph[10] = {0.3386, 2.8021, 4.5517, 5.0218, 6.8541,
                                      7.3309, 7.6692, 8.8754, 8.5581, 5.5330};

/* Value of each method on the Table 1-2 particles for f = 1 (linear = 0) or f = x (1). */
static void table_values(const char *method, int linear, double *value, double *grad) {
  ifpm_particles *p = test_particles(1, 10, table_x, 0);
  IFPM_ASSERT_OK(ifpm_particles_volumes_voronoi1d(p, 0.0, 10.0));
  ifpm_approx *a = test_fixture_alloc((test_setup){.method = method, .dim = 1, .h = 1.0});
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  double f[10];
  for (int i = 0; i < 10; ++i) f[i] = linear ? table_x[i] : 1.0;
  IFPM_ASSERT_OK(ifpm_approx_apply(a, f, value, grad));
  ifpm_approx_free(a);
  ifpm_particles_free(p);
}

static void test_table1_sph_column(void **state) {
  (void)state;
  double value[10];
  table_values("sph", 0, value, NULL);
  for (int i = 0; i < 10; ++i) IFPM_ASSERT_NEAR(value[i], table1_sph[i], 0.5e-4);
}

static void test_table2_sph_column(void **state) {
  (void)state;
  double value[10];
  table_values("sph", 1, value, NULL);
  for (int i = 0; i < 10; ++i) IFPM_ASSERT_NEAR(value[i], table2_sph[i], 0.5e-4);
}

/* FPM and IFPM reproduce 1 and x to rounding (the paper's error columns are ~1e-15). */
static void test_tables_1_2_fpm_ifpm_exact(void **state) {
  (void)state;
  const char *methods[] = {"fpm", "ifpm"};
  for (int m = 0; m < 2; ++m) {
    double value[10], grad[10];
    table_values(methods[m], 0, value, grad);
    for (int i = 0; i < 10; ++i) {
      IFPM_ASSERT_NEAR(value[i], 1.0, 8 * DBL_EPSILON);
      IFPM_ASSERT_NEAR(grad[i], 0.0, 16 * DBL_EPSILON);
    }
    table_values(methods[m], 1, value, grad);
    for (int i = 0; i < 10; ++i) {
      IFPM_ASSERT_NEAR(value[i], table_x[i], 16 * DBL_EPSILON * 10);
      IFPM_ASSERT_NEAR(grad[i], 1.0, 64 * DBL_EPSILON);
    }
  }
}

/* MSE of a method on n uniform particles over [0, 100] for f = x^power. */
static double table4_mse(const char *method, size_t n, int power) {
  const double dx = 100.0 / (double)(n - 1);
  double *x = malloc(n * sizeof *x), *f = malloc(n * sizeof *f), *value = malloc(n * sizeof *value);
  for (size_t k = 0; k < n; ++k) {
    x[k] = 100.0 * (double)k / (double)(n - 1);
    f[k] = pow(x[k], power);
  }
  ifpm_approx *a = test_fixture((test_setup){.method = method, .dim = 1, .h = 1.2 * dx, .n = n, .x = x, .volume = dx});
  IFPM_ASSERT_OK(ifpm_approx_apply(a, f, value, NULL));
  double sum = 0;
  for (size_t k = 0; k < n; ++k) sum += (value[k] - f[k]) * (value[k] - f[k]);
  ifpm_approx_free(a);
  free(x);
  free(f);
  free(value);
  return sum / (double)n;
}

/* Each printed value is matched to half a unit of its last printed digit. */
static void test_table4_sph(void **state) {
  (void)state;
  IFPM_ASSERT_NEAR(table4_mse("sph", 11, 0), 0.0089, 0.5e-4);
  IFPM_ASSERT_NEAR(table4_mse("sph", 11, 1), 54.6845, 0.5e-4);
  IFPM_ASSERT_NEAR(table4_mse("sph", 11, 2), 6.3848e5, 0.5e1);
  IFPM_ASSERT_NEAR(table4_mse("sph", 10001, 0), 1.3038e-5, 0.5e-9);
  IFPM_ASSERT_NEAR(table4_mse("sph", 10001, 1), 0.0598, 0.5e-4);
  IFPM_ASSERT_NEAR(table4_mse("sph", 10001, 2), 554.8744, 0.5e-4);
}

static void test_table4_fpm(void **state) {
  (void)state;
  IFPM_ASSERT_NEAR(table4_mse("fpm", 11, 2), 1.8257e3, 0.5e-1);
  IFPM_ASSERT_NEAR(table4_mse("fpm", 10001, 2), 2.2677e-9, 0.5e-13);
  /* Rounding noise only: the paper prints ~1e-33 .. 1e-28. */
  assert_true(table4_mse("fpm", 11, 0) <= 1e-24);
  assert_true(table4_mse("fpm", 11, 1) <= 1e-24);
  assert_true(table4_mse("fpm", 10001, 0) <= 1e-24);
  assert_true(table4_mse("fpm", 10001, 1) <= 1e-24);
}

/* IFPM, x^2: interior particles err by dx^2 (the mean of x-dx and x+dx squared), the two end
   particles by -2 dx^2 (extrapolation from one side). For n = 10001 that is
   (9999 + 2*4) dx^4 / 10001 = 1.0006e-8; the paper prints 1.0068e-8. */
static void test_table4_ifpm(void **state) {
  (void)state;
  IFPM_ASSERT_NEAR(table4_mse("ifpm", 11, 2), 1.5455e4, 0.5e0);
  const double dx = 0.01;
  const double expected = (9999.0 + 2 * 4.0) * pow(dx, 4) / 10001.0;
  IFPM_ASSERT_REL(table4_mse("ifpm", 10001, 2), expected, 1e-9, 0);
  IFPM_ASSERT_NEAR(table4_mse("ifpm", 10001, 2), 1.0006e-8, 0.5e-12);
  assert_true(table4_mse("ifpm", 11, 0) <= 1e-24);
  assert_true(table4_mse("ifpm", 11, 1) <= 1e-24);
  assert_true(table4_mse("ifpm", 10001, 0) <= 1e-24);
  assert_true(table4_mse("ifpm", 10001, 1) <= 1e-24);
}

/* Table 3's 2D analogue: FPM and IFPM reproduce 1 and x + y to rounding, SPH does not. The
   paper gives no seed (nor h, nor volumes): its own set gave SPH 0.0357 and 427.7, and this
   set's SPH MSE is pinned to the value measured here, as README's "The paper's tables" quotes it. */
static void test_table3_2d_magnitudes(void **state) {
  (void)state;
  const size_t n = 5664;
  double *x = test_random_points(n, 2, 100.0, 3);
  const double spacing = 100.0 / sqrt((double)n);
  double *one = malloc(n * sizeof *one), *linear = malloc(n * sizeof *linear);
  double *value = malloc(n * sizeof *value);
  for (size_t i = 0; i < n; ++i) {
    one[i] = 1.0;
    linear[i] = x[2 * i] + x[2 * i + 1];
  }
  const char *methods[] = {"sph", "fpm", "ifpm"};
  double mse[3][2];
  for (int m = 0; m < 3; ++m) {
    ifpm_approx *a = test_fixture((test_setup){.method = methods[m], .dim = 2, .h = 1.2 * spacing, .n = n, .x = x,
                                               .volume = 100.0 * 100.0 / (double)n});
    for (int f = 0; f < 2; ++f) {
      const double *field = f ? linear : one;
      IFPM_ASSERT_OK(ifpm_approx_apply(a, field, value, NULL));
      double sum = 0;
      for (size_t i = 0; i < n; ++i) sum += (value[i] - field[i]) * (value[i] - field[i]);
      mse[m][f] = sum / (double)n;
    }
    ifpm_approx_free(a);
  }
  /* SPH: measured 0.27156885204969583 and 2954.4479400674795. SPH solves nothing: its MSE is a
     sum of kernel sums, and a change of summation order moves it by rounding (~1e-15 relative);
     1e-9 relative leaves a million times that, and any change to the kernel, the supports, the
     volumes or SPH's sum fails it. */
  IFPM_ASSERT_REL(mse[0][0], 0.27156885204969583, 1e-9, 0);
  IFPM_ASSERT_REL(mse[0][1], 2954.4479400674795, 1e-9, 0);
  /* FPM, IFPM: MSE(1) is exactly 0 (the weights act on f_j - f_i, doc/paper.md); MSE(x + y)
     measured 9.2e-30 (FPM) and 6.6e-29 (IFPM), an RMS error of 0.07 and 0.18 ulps of the
     largest |f| = 200 (eps 200 = 4.4e-14). Bound: RMS 4 such ulps, (4 eps 200)^2 = 3.2e-26. */
  const double rounding = 4 * DBL_EPSILON * 200.0;
  for (int m = 1; m < 3; ++m) {
    IFPM_ASSERT_NEAR(mse[m][0], 0, 0);
    if (!(mse[m][1] <= rounding * rounding))
      fail_msg("%s: MSE(x+y) = %.3g, RMS error %.3g ulps of 200 (at most 4)", methods[m], mse[m][1],
               sqrt(mse[m][1]) / (DBL_EPSILON * 200.0));
  }
  free(x);
  free(one);
  free(linear);
  free(value);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_table1_sph_column),   cmocka_unit_test(test_table2_sph_column),
      cmocka_unit_test(test_tables_1_2_fpm_ifpm_exact), cmocka_unit_test(test_table4_sph),
      cmocka_unit_test(test_table4_fpm),          cmocka_unit_test(test_table4_ifpm),
      cmocka_unit_test(test_table3_2d_magnitudes),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
