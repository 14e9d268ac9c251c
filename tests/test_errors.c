/* Every error condition, provoked explicitly: its code, a message naming the argument (and the
   first bad index for data), and outputs left untouched. Also the handler, strerror, version. */
#include "ifpm_test.h"

#define SENTINEL 12345.0

/* Output arrays are filled with SENTINEL before a call that must fail, and compared byte for
   byte after it: "nothing is written on failure" covers every output, not only the first. */
static void fill_sentinel(double *out, size_t count) {
  for (size_t e = 0; e < count; ++e) out[e] = SENTINEL;
}

static void assert_untouched_(const double *out, size_t count, const char *name) {
  const double sentinel = SENTINEL;
  for (size_t e = 0; e < count; ++e)
    if (memcmp(&out[e], &sentinel, sizeof sentinel) != 0)
      fail_msg("%s[%zu] = %.17g was written by a failing call", name, e, out[e]);
}
#define assert_untouched(out, count) assert_untouched_((out), (count), #out)

/* The same for the flags output (unsigned). */
#define FLAG_SENTINEL 0xA5A5A5A5u
static void assert_flags_untouched(const unsigned *flags, size_t count) {
  for (size_t e = 0; e < count; ++e)
    if (flags[e] != FLAG_SENTINEL)
      fail_msg("flags[%zu] = 0x%x was written by a failing call", e, flags[e]);
}

static void assert_message_contains(const char *needle) {
  if (strstr(ifpm_last_error(), needle) == NULL)
    fail_msg("last error \"%s\" does not contain \"%s\"", ifpm_last_error(), needle);
}

static void test_strerror_and_version(void **state) {
  (void)state;
  const int codes[] = {IFPM_SUCCESS, IFPM_EINVAL, IFPM_EDOM, IFPM_EBADLEN, IFPM_ENOMEM, IFPM_ESING, IFPM_ESTATE};
  for (int c = 0; c < 7; ++c) {
    assert_non_null(ifpm_strerror(codes[c]));
    for (int d = 0; d < c; ++d) assert_string_not_equal(ifpm_strerror(codes[c]), ifpm_strerror(codes[d]));
  }
  assert_string_equal(ifpm_strerror(999), "unknown error");
  assert_string_equal(ifpm_version(), IFPM_VERSION_STRING);
  char expected[64];
  snprintf(expected, sizeof expected, "%d.%d.%d", IFPM_VERSION_MAJOR, IFPM_VERSION_MINOR, IFPM_VERSION_PATCH);
  assert_string_equal(ifpm_version(), expected);
}

static void test_particles_alloc_errors(void **state) {
  (void)state;
  assert_null(ifpm_particles_alloc(0, 10));
  assert_message_contains("dim");
  assert_null(ifpm_particles_alloc(4, 10));
  assert_message_contains("dim is 4");
  assert_null(ifpm_particles_alloc(2, 0));
  assert_message_contains("n is 0");
  assert_int_equal(ifpm_last_errno(), IFPM_EINVAL);
  assert_null(ifpm_particles_alloc(3, (size_t)-1 / 2));
  assert_int_equal(ifpm_last_errno(), IFPM_ENOMEM);
}

static void test_positions_nan_and_inf(void **state) {
  (void)state;
  double x[16];
  for (int i = 0; i < 16; ++i) x[i] = i;
  ifpm_particles *p = test_particles(2, 8, x, 0);
  double bad[16];
  memcpy(bad, x, sizeof x);
  bad[2 * 7 + 1] = NAN;
  bad[2 * 7] = 99.0;
  assert_int_equal(ifpm_particles_set_positions(p, bad), IFPM_EDOM);
  assert_string_equal(ifpm_last_error(), "ifpm_particles_set_positions: x[2*7+1] is NaN");
  IFPM_ASSERT_NEAR(ifpm_particles_positions(p)[2 * 7], 14.0, 0); /* nothing written */
  bad[2 * 7 + 1] = 0;
  bad[3] = -INFINITY;
  assert_int_equal(ifpm_particles_set_positions(p, bad), IFPM_EDOM);
  assert_message_contains("x[2*1+1] is Inf");
  assert_int_equal(ifpm_particles_set_positions(NULL, x), IFPM_EINVAL);
  assert_message_contains("p is NULL");
  assert_int_equal(ifpm_particles_set_positions(p, NULL), IFPM_EINVAL);
  assert_message_contains("x is NULL");
  ifpm_particles_free(p);
}

static void test_volume_errors(void **state) {
  (void)state;
  ifpm_particles *p = ifpm_particles_alloc(1, 4);
  const double cases[3] = {0.0, -1.0, NAN};
  for (int c = 0; c < 3; ++c) {
    double v[4] = {1, 1, 1, 1};
    v[2] = cases[c];
    assert_int_equal(ifpm_particles_set_volumes(p, v), IFPM_EDOM);
    assert_message_contains("v[2]");
    assert_int_equal(ifpm_particles_volumes_uniform(p, cases[c]), IFPM_EDOM);
  }
  assert_int_equal(ifpm_particles_volumes_uniform(p, INFINITY), IFPM_EDOM);
  for (int i = 0; i < 4; ++i) IFPM_ASSERT_NEAR(ifpm_particles_volumes(p)[i], 1.0, 0);
  assert_int_equal(ifpm_particles_set_volumes(p, NULL), IFPM_EINVAL);
  assert_int_equal(ifpm_particles_volumes_uniform(NULL, 1.0), IFPM_EINVAL);
  /* Voronoi: particles outside [lo, hi], bad interval, coincident particles, dim != 1. */
  IFPM_ASSERT_OK(ifpm_particles_set_positions(p, (double[]){0.5, 1.5, 2.5, 3.5}));
  assert_int_equal(ifpm_particles_volumes_voronoi1d(p, 1.0, 4.0), IFPM_EDOM);
  assert_message_contains("x[0]");
  assert_int_equal(ifpm_particles_volumes_voronoi1d(p, 4.0, 0.0), IFPM_EDOM);
  assert_int_equal(ifpm_particles_volumes_voronoi1d(p, 0.0, NAN), IFPM_EDOM);
  /* two coincident particles split the cell between them; a third in the middle gets none */
  IFPM_ASSERT_OK(ifpm_particles_set_positions(p, (double[]){1.5, 1.5, 1.5, 3.5}));
  assert_int_equal(ifpm_particles_volumes_voronoi1d(p, 0.0, 4.0), IFPM_EDOM);
  assert_message_contains("coincident");
  for (int i = 0; i < 4; ++i) IFPM_ASSERT_NEAR(ifpm_particles_volumes(p)[i], 1.0, 0);
  ifpm_particles *p2 = ifpm_particles_alloc(2, 4);
  assert_int_equal(ifpm_particles_volumes_voronoi1d(p2, 0.0, 4.0), IFPM_EINVAL);
  assert_message_contains("dim 2");
  ifpm_particles_free(p2);
  ifpm_particles_free(p);
}

static void test_kernel_errors(void **state) {
  (void)state;
  assert_null(ifpm_kernel_type_by_name("cubic"));
  assert_message_contains("unknown kernel \"cubic\"");
  assert_null(ifpm_kernel_type_by_name(NULL));
  assert_null(ifpm_kernel_alloc(NULL, 2, 1.0));
  assert_message_contains("T is NULL");
  assert_null(ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 0, 1.0));
  assert_null(ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 4, 1.0));
  const double bad_h[] = {0.0, -1.0, NAN, INFINITY};
  for (int c = 0; c < 4; ++c) {
    assert_null(ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 2, bad_h[c]));
    assert_message_contains("h is");
  }
  assert_null(ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 3, 1e-120)); /* 1/h^3 overflows */
  assert_message_contains("overflows");
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_gaussian, 2, 1.0);
  double w = SENTINEL, grad[2] = {SENTINEL, SENTINEL};
  assert_int_equal(ifpm_kernel_eval(k, (double[]){0.1, NAN}, &w, grad), IFPM_EDOM);
  assert_message_contains("r[1] is NaN");
  assert_int_equal(ifpm_kernel_eval(k, (double[]){INFINITY, 0.1}, &w, grad), IFPM_EDOM);
  assert_message_contains("r[0] is Inf");
  assert_int_equal(ifpm_kernel_eval(NULL, (double[]){0, 0}, &w, grad), IFPM_EINVAL);
  assert_int_equal(ifpm_kernel_eval(k, NULL, &w, grad), IFPM_EINVAL);
  assert_untouched(&w, 1);
  assert_untouched(grad, 2);
  assert_int_equal(ifpm_kernel_eval(k, (double[]){0, 0}, NULL, grad), IFPM_EINVAL);
  assert_message_contains("w is NULL");
  assert_untouched(grad, 2);
  assert_null(ifpm_kernel_name(NULL));
  IFPM_ASSERT_NEAR(ifpm_kernel_h(NULL), 0, 0);
  ifpm_kernel_free(k);
  ifpm_kernel_free(NULL);
}

static void test_approx_alloc_errors(void **state) {
  (void)state;
  ifpm_kernel *k2 = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 2, 1.0);
  assert_null(ifpm_approx_type_by_name("FPM"));
  assert_message_contains("unknown method \"FPM\"");
  assert_null(ifpm_approx_type_by_name(NULL));
  assert_null(ifpm_approx_alloc(NULL, 2, k2));
  assert_null(ifpm_approx_alloc(ifpm_approx_fpm, 0, k2));
  assert_null(ifpm_approx_alloc(ifpm_approx_fpm, 4, k2));
  assert_null(ifpm_approx_alloc(ifpm_approx_fpm, 2, NULL));
  assert_message_contains("needs a kernel");
  assert_null(ifpm_approx_alloc(ifpm_approx_sph, 2, NULL));
  assert_null(ifpm_approx_alloc(ifpm_approx_fpm, 3, k2)); /* kernel dim 2, approximator 3 */
  assert_message_contains("kernel has dim 2");
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_ifpm, 3, NULL);
  assert_non_null(a);
  ifpm_approx_free(a);
  ifpm_kernel_free(k2);
}

static void test_param_errors(void **state) {
  (void)state;
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_ifpm, 2, NULL);
  assert_int_equal(ifpm_approx_set_param(a, IFPM_PARAM_ORDER, 3), IFPM_EINVAL);
  assert_message_contains("ORDER");
  assert_int_equal(ifpm_approx_set_param(a, IFPM_PARAM_ORDER, 1.5), IFPM_EINVAL);
  assert_int_equal(ifpm_approx_set_param(a, IFPM_PARAM_COND_MAX, 0.5), IFPM_EINVAL);
  assert_int_equal(ifpm_approx_set_param(a, IFPM_PARAM_COND_MAX, NAN), IFPM_EINVAL);
  assert_int_equal(ifpm_approx_set_param(a, IFPM_PARAM_COND_MAX, INFINITY), IFPM_EINVAL);
  assert_int_equal(ifpm_approx_set_param(a, IFPM_PARAM_STENCIL_COND, 0), IFPM_EINVAL);
  assert_int_equal(ifpm_approx_set_param(a, IFPM_PARAM_THREADS, -1), IFPM_EINVAL);
  assert_int_equal(ifpm_approx_set_param(a, IFPM_PARAM_THREADS, 1.5), IFPM_EINVAL);
  assert_int_equal(ifpm_approx_set_param(a, IFPM_PARAM_STRICT, 2), IFPM_EINVAL);
  assert_int_equal(ifpm_approx_set_param(a, (ifpm_param)99, 1), IFPM_EINVAL);
  assert_message_contains("unknown parameter key 99");
  double value = SENTINEL;
  assert_int_equal(ifpm_approx_get_param(a, (ifpm_param)0, &value), IFPM_EINVAL);
  assert_int_equal(ifpm_approx_get_param(NULL, IFPM_PARAM_ORDER, &value), IFPM_EINVAL);
  assert_untouched(&value, 1);
  assert_int_equal(ifpm_approx_get_param(a, IFPM_PARAM_ORDER, NULL), IFPM_EINVAL);
  assert_int_equal(ifpm_approx_set_param(NULL, IFPM_PARAM_ORDER, 1), IFPM_EINVAL);
  IFPM_ASSERT_OK(ifpm_approx_get_param(a, IFPM_PARAM_COND_MAX, &value));
  IFPM_ASSERT_NEAR(value, 1e8, 0); /* unchanged by the refused calls */
  ifpm_approx_free(a);
}

static void test_init_and_apply_errors(void **state) {
  (void)state;
  double x[8] = {0, 0, 1, 0, 0, 1, 1, 1};
  ifpm_particles *p2 = test_particles(2, 4, x, 0);
  ifpm_particles *p1 = test_particles(1, 8, x, 0);
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_ifpm, 2, NULL);
  double f[8] = {1, 2, 3, 4, 5, 6, 7, 8}, value[8], grad[16], cond[8];
  unsigned flags[8];
  fill_sentinel(value, 8);
  fill_sentinel(grad, 16);
  fill_sentinel(cond, 8);
  for (int i = 0; i < 8; ++i) flags[i] = FLAG_SENTINEL;
  /* apply and diagnostics before init */
  assert_int_equal(ifpm_approx_apply(a, f, value, grad), IFPM_ESTATE);
  assert_message_contains("before ifpm_approx_init");
  assert_int_equal(ifpm_approx_apply(a, f, NULL, grad), IFPM_ESTATE);
  assert_int_equal(ifpm_approx_diagnostics(a, cond, flags), IFPM_ESTATE);
  assert_message_contains("diagnostics before ifpm_approx_init");
  /* dimension mismatch */
  assert_int_equal(ifpm_approx_init(a, p1), IFPM_EBADLEN);
  assert_message_contains("particles have dim 1, approximator 2");
  assert_int_equal(ifpm_approx_init(NULL, p2), IFPM_EINVAL);
  assert_int_equal(ifpm_approx_init(a, NULL), IFPM_EINVAL);
  assert_int_equal(ifpm_approx_apply(a, f, value, grad), IFPM_ESTATE); /* still not initialised */
  assert_int_equal(ifpm_approx_diagnostics(a, cond, flags), IFPM_ESTATE);
  IFPM_ASSERT_OK(ifpm_approx_init(a, p2));
  /* NaN / Inf in the field, the last entry included */
  f[2] = NAN;
  assert_int_equal(ifpm_approx_apply(a, f, value, grad), IFPM_EDOM);
  assert_string_equal(ifpm_last_error(), "ifpm_approx_apply: f[2] is NaN");
  f[2] = INFINITY;
  assert_int_equal(ifpm_approx_apply(a, f, value, grad), IFPM_EDOM);
  assert_message_contains("f[2] is Inf");
  f[2] = 3;
  f[3] = -INFINITY;
  assert_int_equal(ifpm_approx_apply(a, f, NULL, grad), IFPM_EDOM);
  assert_message_contains("f[3] is Inf");
  f[3] = 4;
  assert_int_equal(ifpm_approx_apply(a, NULL, value, grad), IFPM_EINVAL);
  assert_int_equal(ifpm_approx_apply(NULL, f, value, grad), IFPM_EINVAL);
  assert_int_equal(ifpm_approx_diagnostics(NULL, cond, flags), IFPM_EINVAL);
  assert_untouched(value, 8);
  assert_untouched(grad, 16);
  assert_untouched(cond, 8);
  assert_flags_untouched(flags, 8);
  /* a failed init keeps the previous plan */
  assert_int_equal(ifpm_approx_init(a, p1), IFPM_EBADLEN);
  IFPM_ASSERT_OK(ifpm_approx_apply(a, f, value, grad));
  assert_int_equal(ifpm_approx_size(a), 4);
  IFPM_ASSERT_NEAR(value[3], 4.0, 1e-14);
  ifpm_approx_free(a);
  ifpm_particles_free(p1);
  ifpm_particles_free(p2);
}

/* apply refuses a field whose max |f| could overflow an output (outputs are bounded by
   max|f| (1 + 2 sum|w|)), whatever its sign, and writes nothing; a field of 1e300 on the same
   plan is accepted with finite outputs. Without the check, f = +-DBL_MAX gives differences
   f_j - f_i of Inf in IFPM's differenced sums. */
static void test_apply_refuses_a_field_that_could_overflow(void **state) {
  (void)state;
  const double x[8] = {0, 0, 1, 0, 0, 1, 1, 1};
  ifpm_particles *p = test_particles(2, 4, x, 0);
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_ifpm, 2, NULL);
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  double value[4], grad[8];
  const double huge[3][4] = {{DBL_MAX, -DBL_MAX, 1, 2}, {1, 2, 3, -DBL_MAX / 2}, {DBL_MAX / 4, 0, 0, 0}};
  for (int c = 0; c < 3; ++c) {
    fill_sentinel(value, 4);
    fill_sentinel(grad, 8);
    assert_int_equal(ifpm_approx_apply(a, huge[c], value, grad), IFPM_EDOM);
    assert_message_contains("ifpm_approx_apply: max |f| = ");
    assert_message_contains("would overflow");
    assert_untouched(value, 4);
    assert_untouched(grad, 8);
  }
  const double large[4] = {1e300, -1e300, 1e300, -1e300};
  IFPM_ASSERT_OK(ifpm_approx_apply(a, large, value, grad));
  for (int i = 0; i < 4; ++i) {
    IFPM_ASSERT_REL(value[i], large[i], 1e-14, 0); /* the affine fit through three corners */
    assert_true(isfinite(grad[2 * i]) && isfinite(grad[2 * i + 1]));
  }
  ifpm_approx_free(a);
  ifpm_particles_free(p);
}

/* SPH's weights are W V_j: with h = 1e-3 in 1D (W(0) = 667) and a volume of 1e306 they overflow.
   init refuses, naming the particle whose stencil overflowed (the others are far apart, each
   alone in its support), and keeps the previous plan. */
static void test_init_refuses_overflowing_weights(void **state) {
  (void)state;
  ifpm_particles *p = test_particles(1, 3, (double[]){0.0, 10.0, 20.0}, 0);
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 1, 1e-3);
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_sph, 1, k);
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  IFPM_ASSERT_OK(ifpm_particles_set_volumes(p, (double[]){1.0, 1.0, 1e306}));
  assert_int_equal(ifpm_approx_init(a, p), IFPM_EDOM);
  assert_message_contains("ifpm_approx_init: the weights of particle 2 overflow");
  /* the previous plan (volumes 1) is intact: value_i = f_i W(0) */
  double f[3] = {1, 2, 3}, value[3], grad[3];
  IFPM_ASSERT_OK(ifpm_approx_apply(a, f, value, grad));
  assert_int_equal(ifpm_approx_size(a), 3);
  IFPM_ASSERT_REL(value[2], 3.0 * 2.0 / 3.0 / 1e-3, 1e-15, 0);
  /* a volume that keeps W(0) V below DBL_MAX is accepted, and apply still refuses a field that
     would overflow its outputs */
  IFPM_ASSERT_OK(ifpm_particles_set_volumes(p, (double[]){1.0, 1.0, 1e305}));
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  fill_sentinel(value, 3);
  fill_sentinel(grad, 3);
  assert_int_equal(ifpm_approx_apply(a, f, value, grad), IFPM_EDOM);
  assert_message_contains("would overflow");
  assert_untouched(value, 3);
  assert_untouched(grad, 3);
  ifpm_approx_free(a);
  ifpm_kernel_free(k);
  ifpm_particles_free(p);
}

/* Positions whose span squares to Inf cannot be searched: refused, not NaN. */
static void test_init_refuses_unsquarable_span(void **state) {
  (void)state;
  ifpm_particles *p = test_particles(1, 3, (double[]){-1e300, 0, 1e300}, 0);
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_ifpm, 1, NULL);
  assert_int_equal(ifpm_approx_init(a, p), IFPM_EDOM);
  assert_message_contains("too large a range");
  ifpm_approx_free(a);
  ifpm_particles_free(p);
}

/* Strict mode: a particle alone in its support makes FPM's init fail, naming it, unless the
   support repair widens its support (2 to 11.9 at most) enough to reach the others. */
static void test_strict_mode_singular(void **state) {
  (void)state;
  ifpm_particles *p = test_particles(1, 3, (double[]){0.0, 0.5, 10.0}, 0);
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 1, 1.0);
  ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_fpm, 1, k);
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_STRICT, 1));
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_REPAIR, 0));
  assert_int_equal(ifpm_approx_init(a, p), IFPM_ESING);
  assert_message_contains("particle 2");
  assert_int_equal(ifpm_approx_size(a), 0);
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_STRICT, 0));
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  assert_int_equal(ifpm_approx_count_flagged(a), 1);
  /* repaired: every particle full order (the two close ones widened too: two points each) */
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_STRICT, 1));
  IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_REPAIR, 1));
  IFPM_ASSERT_OK(ifpm_approx_init(a, p));
  unsigned flags[3];
  IFPM_ASSERT_OK(ifpm_approx_diagnostics(a, NULL, flags));
  for (int i = 0; i < 3; ++i) assert_int_equal(flags[i], IFPM_FLAG_SUPPORT_WIDENED);
  ifpm_approx_free(a);
  ifpm_kernel_free(k);
  ifpm_particles_free(p);
}

static int handler_calls;
static int handler_code;
static int handler_line;
static char handler_reason[256], handler_file[256];

static void recording_handler(const char *reason, const char *file, int line, int code) {
  ++handler_calls;
  handler_code = code;
  handler_line = line;
  snprintf(handler_reason, sizeof handler_reason, "%s", reason);
  assert_non_null(file);
  snprintf(handler_file, sizeof handler_file, "%s", file);
}

static void test_error_handler(void **state) {
  (void)state;
  assert_null(ifpm_set_error_handler(recording_handler));
  handler_calls = 0;
  assert_null(ifpm_particles_alloc(7, 1));
  assert_int_equal(handler_calls, 1);
  assert_int_equal(handler_code, IFPM_EINVAL);
  assert_string_equal(handler_reason, ifpm_last_error());
  assert_true(handler_line > 0); /* the library's own source line */
  assert_ptr_equal(ifpm_set_error_handler(NULL), recording_handler);
  assert_null(ifpm_particles_alloc(7, 1));
  assert_int_equal(handler_calls, 1);
}

/* ifpm_error() records a caller's error as the library records its own: the thread's message and
   code, and the handler with the caller's file and line; a NULL reason is the code's text,
   IFPM_SUCCESS records nothing, and a long reason is cut as the library's are. */
static void test_error_recorded_by_a_caller(void **state) {
  (void)state;
  assert_null(ifpm_set_error_handler(recording_handler));
  handler_calls = 0;
  assert_int_equal(ifpm_error("binding: size(x) is 3, must be 4", "binding.f90", 12, IFPM_EBADLEN), IFPM_EBADLEN);
  assert_string_equal(ifpm_last_error(), "binding: size(x) is 3, must be 4");
  assert_int_equal(ifpm_last_errno(), IFPM_EBADLEN);
  assert_int_equal(handler_calls, 1);
  assert_int_equal(handler_code, IFPM_EBADLEN);
  assert_string_equal(handler_reason, "binding: size(x) is 3, must be 4");
  assert_string_equal(handler_file, "binding.f90");
  assert_int_equal(handler_line, 12);
  assert_int_equal(ifpm_error(NULL, NULL, 0, IFPM_EDOM), IFPM_EDOM);
  assert_string_equal(ifpm_last_error(), ifpm_strerror(IFPM_EDOM));
  assert_int_equal(handler_calls, 2);
  assert_string_equal(handler_file, "");
  assert_int_equal(handler_line, 0);
  assert_int_equal(ifpm_error("nothing", NULL, 0, IFPM_SUCCESS), IFPM_SUCCESS);
  assert_int_equal(handler_calls, 2);
  assert_string_equal(ifpm_last_error(), ifpm_strerror(IFPM_EDOM)); /* unchanged */
  static char reason[3001];
  memset(reason, 'y', 3000);
  assert_int_equal(ifpm_error(reason, NULL, 0, IFPM_EINVAL), IFPM_EINVAL);
  assert_int_equal(strlen(ifpm_last_error()), 1023);
  assert_string_equal(ifpm_last_error() + 1020, "...");
  assert_ptr_equal(ifpm_set_error_handler(NULL), recording_handler);
}

/* A message longer than ifpm_last_error()'s 1023 characters (one quoting a 3000-character scene
   value) is cut visibly: it ends in "...". */
static void test_long_message_is_cut_visibly(void **state) {
  (void)state;
  static const char scene_text[] =
      "[scene]\ndim = 1\nmethod = fpm\n[particles]\nlayout = grid\nn = 5\nlo = 0\nhi = 1\n"
      "[field]\ninitial = 1\n[effects]\nreaction = 2\n[time]\nt_end = 0.1\ndt = 0.01\n";
  ifpm_scene *scene = ifpm_scene_load_string(scene_text, "long.ini");
  if (scene == NULL) fail_msg("%s", ifpm_last_error());
  static char value[3001];
  memset(value, 'x', 3000);
  assert_int_equal(ifpm_scene_set(scene, "scene.method", value), IFPM_EINVAL);
  const char *message = ifpm_last_error();
  assert_int_equal(strlen(message), 1023);
  assert_string_equal(message + 1020, "...");
  assert_non_null(strstr(message, "[scene] method: unknown method"));
  /* a short message is whole */
  assert_int_equal(ifpm_scene_set(scene, "scene.method", "nonsense"), IFPM_EINVAL);
  assert_non_null(strstr(ifpm_last_error(), "'nonsense'"));
  assert_null(strstr(ifpm_last_error(), "..."));
  ifpm_scene_free(scene);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_strerror_and_version),
      cmocka_unit_test(test_particles_alloc_errors),
      cmocka_unit_test(test_positions_nan_and_inf),
      cmocka_unit_test(test_volume_errors),
      cmocka_unit_test(test_kernel_errors),
      cmocka_unit_test(test_approx_alloc_errors),
      cmocka_unit_test(test_param_errors),
      cmocka_unit_test(test_init_and_apply_errors),
      cmocka_unit_test(test_init_refuses_unsquarable_span),
      cmocka_unit_test(test_apply_refuses_a_field_that_could_overflow),
      cmocka_unit_test(test_init_refuses_overflowing_weights),
      cmocka_unit_test(test_strict_mode_singular),
      cmocka_unit_test(test_long_message_is_cut_visibly),
      cmocka_unit_test(test_error_handler),
      cmocka_unit_test(test_error_recorded_by_a_caller),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
