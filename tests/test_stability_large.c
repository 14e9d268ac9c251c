/* 10^6 random 2D points with h = 1.2 dx: some particles have too few neighbours in their
   support for FPM's moment matrix, and some IFPM stencils are nearly collinear. Every output
   is finite, the special cases are flagged (counts bounded by what was measured), and every
   particle reproduces the linear field as far as its flags promise. */
#include "ifpm_test.h"

static void test_million_random_points(void **state) {
  (void)state;
  const size_t n = 1000000;
  double *x = test_random_points(n, 2, 1.0, 2024);
  double *f = malloc(n * sizeof *f), *value = malloc(n * sizeof *value);
  double *grad = malloc(2 * n * sizeof *grad), *cond = malloc(n * sizeof *cond);
  unsigned *flags = malloc(n * sizeof *flags);
  for (size_t i = 0; i < n; ++i) f[i] = 1.5 + 2.0 * x[2 * i] - 3.0 * x[2 * i + 1];
  ifpm_particles *p = test_particles(2, n, x, 1.0 / (double)n);
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 2, 1.2 / sqrt((double)n));
  const char *methods[] = {"fpm", "ifpm"};
  for (int m = 0; m < 2; ++m) {
    ifpm_approx *a = test_approx(methods[m], k, p);
    IFPM_ASSERT_OK(ifpm_approx_apply(a, f, value, grad));
    IFPM_ASSERT_OK(ifpm_approx_diagnostics(a, cond, flags));
    size_t reduced = 0, flagged = 0, repaired = 0, widened = 0;
    for (size_t i = 0; i < n; ++i) {
      assert_true(isfinite(value[i]) && isfinite(grad[2 * i]) && isfinite(grad[2 * i + 1]));
      flagged += flags[i] != IFPM_FLAG_OK;
      repaired += flags[i] == IFPM_FLAG_STENCIL_REPAIRED;
      widened += flags[i] == IFPM_FLAG_SUPPORT_WIDENED;
      if (flags[i] & IFPM_FLAG_ISOLATED) { /* f_i and gradient 0 */
        ++reduced;
        IFPM_ASSERT_NEAR(value[i], f[i], 0);
        IFPM_ASSERT_NEAR(grad[2 * i], 0, 0);
        IFPM_ASSERT_NEAR(grad[2 * i + 1], 0, 0);
        continue;
      }
      IFPM_ASSERT_REL(value[i], f[i], 1e-12, 1.0); /* every other particle keeps the value */
      if (flags[i] & IFPM_FLAG_REDUCED_ORDER) {
        ++reduced;
        continue;
      }
      IFPM_ASSERT_NEAR(grad[2 * i], 2.0, 1e-9);
      IFPM_ASSERT_NEAR(grad[2 * i + 1], -3.0, 1e-9);
    }
    assert_int_equal(flagged, ifpm_approx_count_flagged(a));
    printf("%s: %zu flagged, %zu reduced order\n", methods[m], flagged, reduced);
    /* FPM's support (2h = 2.4 dx) holds pi 2.4^2 = 18.1 neighbours on average; a few hundred
       particles have too few (at most 3 points, or neighbours that weigh less than a quarter
       of the particle itself): the support repair widens them (676 measured), to full order
       every one, and flags nothing else. An FPM that widened supports that are fine, or left
       a sparse one to the fallback, breaks it (test_stability.c builds the singular cases). */
    if (m == 0) {
      assert_int_equal(widened, flagged);
      IFPM_ASSERT_AT_MOST(flagged, 1000);
      assert_true(flagged >= 100);
      /* f = sin 3x + y: with the repair the worst gradient error over all 10^6 particles is
         0.0151 (measured; at an interior particle with cond 7.3). Left unrepaired, one whose
         four points nearly line up (cond 123) was off by 0.039, and on another random set a
         particle with one neighbour by 1.6 */
      double *smooth = malloc(n * sizeof *smooth), worst = 0;
      for (size_t i = 0; i < n; ++i) smooth[i] = sin(3 * x[2 * i]) + x[2 * i + 1];
      IFPM_ASSERT_OK(ifpm_approx_apply(a, smooth, value, grad));
      for (size_t i = 0; i < n; ++i) {
        const double e = fmax(fabs(grad[2 * i] - 3 * cos(3 * x[2 * i])), fabs(grad[2 * i + 1] - 1));
        worst = fmax(worst, e);
      }
      printf("fpm: worst gradient error of sin 3x + y %.3g\n", worst);
      assert_true(worst < 2e-2);
      free(smooth);
    }
    /* IFPM repairs the nearly collinear nearest three: 51361 (5.1%) measured, every one of them
       to full order (a random 2D set always has a spanning set nearby). */
    if (m == 1) {
      assert_true(flagged > n / 100);
      IFPM_ASSERT_AT_MOST(flagged, 60000);
      assert_int_equal(repaired, flagged);
      assert_int_equal(reduced, 0);
    }
    assert_int_equal(reduced, 0);
    ifpm_approx_free(a);
  }
  ifpm_kernel_free(k);
  ifpm_particles_free(p);
  free(x); free(f); free(value); free(grad); free(cond); free(flags);
}

int main(void) {
  const struct CMUnitTest tests[] = {cmocka_unit_test(test_million_random_points)};
  return cmocka_run_group_tests(tests, NULL, NULL);
}
