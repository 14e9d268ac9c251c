/* Kernels: names, values, normalisation (integral 1 in 1D, 2D, 3D), gradient against finite
   differences, compact support. */
#include "ifpm_test.h"

static const char *kernel_names[] = {"cubic_spline", "quintic_spline", "wendland_c2", "gaussian"};

static void test_lookup_and_properties(void **state) {
  (void)state;
  assert_ptr_equal(ifpm_kernel_type_by_name("cubic_spline"), ifpm_kernel_cubic_spline);
  assert_ptr_equal(ifpm_kernel_type_by_name("quintic_spline"), ifpm_kernel_quintic_spline);
  assert_ptr_equal(ifpm_kernel_type_by_name("wendland_c2"), ifpm_kernel_wendland_c2);
  assert_ptr_equal(ifpm_kernel_type_by_name("gaussian"), ifpm_kernel_gaussian);
  const double support_q[] = {2.0, 3.0, 2.0, 3.0};
  for (int t = 0; t < 4; ++t) {
    ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_type_by_name(kernel_names[t]), 2, 0.5);
    assert_non_null(k);
    assert_string_equal(ifpm_kernel_name(k), kernel_names[t]);
    IFPM_ASSERT_NEAR(ifpm_kernel_h(k), 0.5, 0);
    IFPM_ASSERT_NEAR(ifpm_kernel_support(k), 0.5 * support_q[t], 1e-15);
    assert_int_equal(ifpm_kernel_dim(k), 2);
    ifpm_kernel_free(k);
  }
}

/* The paper's cubic spline: W(q) = a (1 - 1.5 q^2 + 0.75 q^3), a 0.25 (2 - q)^3. */
static void test_cubic_spline_values(void **state) {
  (void)state;
  const double h = 1.7;
  const double norms[3] = {2.0 / (3.0 * h), 10.0 / (7.0 * M_PI * h * h), 1.0 / (M_PI * h * h * h)};
  for (size_t dim = 1; dim <= 3; ++dim) {
    ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, dim, h);
    const double qs[] = {0.0, 0.3, 0.999, 1.0, 1.5, 1.999, 2.0, 2.5};
    for (int s = 0; s < 8; ++s) {
      const double q = qs[s];
      double r[3] = {0, 0, 0}, w;
      r[dim - 1] = q * h;
      IFPM_ASSERT_OK(ifpm_kernel_eval(k, r, &w, NULL));
      const double shape = q < 1 ? 1 - 1.5 * q * q + 0.75 * q * q * q
                                 : q < 2 ? 0.25 * pow(2 - q, 3) : 0.0;
      IFPM_ASSERT_NEAR(w, norms[dim - 1] * shape, 1e-14 * norms[dim - 1]);
    }
    ifpm_kernel_free(k);
  }
}

/* Integral of W over its support by the midpoint rule in radial form. */
static double kernel_integral(const ifpm_kernel *k, size_t dim) {
  const double support = ifpm_kernel_support(k);
  const int steps = 200000;
  const double dr = support / steps;
  double sum = 0;
  for (int s = 0; s < steps; ++s) {
    const double radius = (s + 0.5) * dr;
    double r[3] = {radius, 0, 0}, w;
    ifpm_kernel_eval(k, r, &w, NULL);
    const double shell = dim == 1 ? 2.0 : dim == 2 ? 2.0 * M_PI * radius : 4.0 * M_PI * radius * radius;
    sum += w * shell * dr;
  }
  return sum;
}

static void test_normalisation(void **state) {
  (void)state;
  for (int t = 0; t < 4; ++t)
    for (size_t dim = 1; dim <= 3; ++dim) {
      ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_type_by_name(kernel_names[t]), dim, 0.8);
      const double integral = kernel_integral(k, dim);
      if (!(fabs(integral - 1.0) <= 1e-7))
        fail_msg("%s %zuD: integral %.12f", kernel_names[t], dim, integral);
      ifpm_kernel_free(k);
    }
}

/* Gradient against central differences of W at random points inside the support. */
static void test_gradient_matches_finite_differences(void **state) {
  (void)state;
  uint64_t seed = 7;
  for (int t = 0; t < 4; ++t)
    for (size_t dim = 1; dim <= 3; ++dim) {
      const double h = 0.6;
      ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_type_by_name(kernel_names[t]), dim, h);
      const double support = ifpm_kernel_support(k);
      for (int s = 0; s < 50; ++s) {
        double r[3], grad[3], w;
        for (size_t d = 0; d < dim; ++d) r[d] = (2 * test_uniform(&seed) - 1) * support / sqrt((double)dim);
        IFPM_ASSERT_OK(ifpm_kernel_eval(k, r, &w, grad));
        double scale = 0;
        ifpm_kernel_eval(k, (double[3]){0, 0, 0}, &scale, NULL);
        for (size_t d = 0; d < dim; ++d) {
          const double step = 1e-6 * h;
          double plus[3] = {r[0], r[1], r[2]}, minus[3] = {r[0], r[1], r[2]}, wp, wm;
          plus[d] += step;
          minus[d] -= step;
          ifpm_kernel_eval(k, plus, &wp, NULL);
          ifpm_kernel_eval(k, minus, &wm, NULL);
          /* The truncated Gaussian jumps by e^-9 at its cutoff: skip points that straddle it. */
          double rp = 0, rm = 0;
          for (size_t e = 0; e < dim; ++e) { rp += plus[e] * plus[e]; rm += minus[e] * minus[e]; }
          if ((sqrt(rp) >= support) != (sqrt(rm) >= support)) continue;
          IFPM_ASSERT_NEAR(grad[d], (wp - wm) / (2 * step), 1e-6 * scale / h);
        }
      }
      ifpm_kernel_free(k);
    }
}

static void test_compact_support_and_symmetry(void **state) {
  (void)state;
  for (int t = 0; t < 4; ++t) {
    ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_type_by_name(kernel_names[t]), 3, 1.0);
    const double support = ifpm_kernel_support(k);
    double w, grad[3];
    IFPM_ASSERT_OK(ifpm_kernel_eval(k, (double[3]){support, 0, 0}, &w, grad));
    IFPM_ASSERT_NEAR(w, 0.0, 0);
    IFPM_ASSERT_OK(ifpm_kernel_eval(k, (double[3]){0, 0, 1e300}, &w, grad));
    IFPM_ASSERT_NEAR(w, 0.0, 0);
    IFPM_ASSERT_NEAR(grad[2], 0.0, 0);
    IFPM_ASSERT_OK(ifpm_kernel_eval(k, (double[3]){0, 0, 0}, &w, grad));
    assert_true(w > 0);
    IFPM_ASSERT_NEAR(grad[0], 0.0, 0);
    double w1, w2, g1[3], g2[3];
    ifpm_kernel_eval(k, (double[3]){0.3, -0.2, 0.4}, &w1, g1);
    ifpm_kernel_eval(k, (double[3]){-0.3, 0.2, -0.4}, &w2, g2);
    IFPM_ASSERT_NEAR(w1, w2, 0);
    for (int d = 0; d < 3; ++d) IFPM_ASSERT_NEAR(g1[d], -g2[d], 0);
    ifpm_kernel_free(k);
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_lookup_and_properties),
      cmocka_unit_test(test_cubic_spline_values),
      cmocka_unit_test(test_normalisation),
      cmocka_unit_test(test_gradient_matches_finite_differences),
      cmocka_unit_test(test_compact_support_and_symmetry),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
