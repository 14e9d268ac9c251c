/* The builds of the hot loops, baseline x86-64, AVX2 (apply's stencil pass, FPM's moment and
   weight loops) and AVX-512VL (apply's pass for several fields), give the same bytes: the program
   builds a set of plans and computes every output in-process (the default: the highest level the
   CPU has) and compares them with those of copies of itself run with IFPM_SIMD=baseline and
   IFPM_SIMD=avx2 (which write them to their stdout with --dump).
   Covered: sph, fpm and ifpm, dims 1-3, orders 1 and 2, k = 1..5 fields (value and gradient),
   FPM with each polynomial kernel and on a set with singular and coincident supports,
   the Hessian and the Hessian's trace (the order-2 Laplacian), and plans at targets that are no
   particles (weights relative to the nearest source).
   Each run also reports the path it took (ifpm_simd_path(), the first PATH_BYTES of a dump), which
   must be what IFPM_SIMD asked for as far as the CPU has it: otherwise an IFPM_SIMD that was not
   honoured would compare a build with itself and pass. */
#define _POSIX_C_SOURCE 200809L /* popen, readlink, setenv, unsetenv */
#include <unistd.h>

#include "ifpm_test.h"

enum { N = 400, TARGETS = 150, MAX_FIELDS = 5, PATH_BYTES = 16 };

/* The path the library must take with IFPM_SIMD=request (NULL: unset), from what the CPU has:
   the highest of baseline, AVX2 and AVX-512F with VL, capped by "baseline" or "avx2". */
static const char *expected_path(const char *request) {
  int avx2 = 0, avx512 = 0;
#if defined(__x86_64__) && defined(__GNUC__)
  __builtin_cpu_init();
  avx2 = __builtin_cpu_supports("avx2");
  avx512 = avx2 && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl");
#endif
  if (request != NULL && strcmp(request, "baseline") == 0) return "baseline";
  if (avx512 && !(request != NULL && strcmp(request, "avx2") == 0)) return "avx512vl";
  return avx2 ? "avx2" : "baseline";
}

/* All outputs, appended in a fixed order, and where each case begins (for the failure message). */
typedef struct {
  unsigned char *bytes;
  size_t size, capacity;
  size_t case_start[256];
  char case_name[256][80];
  size_t cases;
} Outputs;

static void append(Outputs *o, const void *data, size_t size) {
  if (o->size + size > o->capacity) {
    o->capacity = 2 * (o->size + size);
    o->bytes = realloc(o->bytes, o->capacity);
    assert_non_null(o->bytes);
  }
  memcpy(o->bytes + o->size, data, size);
  o->size += size;
}

static void begin_case(Outputs *o, const char *method, size_t dim, int order, const char *what) {
  assert_true(o->cases < 256);
  o->case_start[o->cases] = o->size;
  snprintf(o->case_name[o->cases], sizeof o->case_name[0], "%s %zuD order %d %s", method, dim, order, what);
  ++o->cases;
}

/* k fields at the n sources: smooth, different per field, of both signs. */
static double *fields(const double *x, size_t n, size_t dim, size_t k) {
  double *f = malloc(n * k * sizeof *f);
  for (size_t i = 0; i < n; ++i)
    for (size_t c = 0; c < k; ++c)
      f[i * k + c] =
          sin(3.0 * x[i * dim] + (double)c) * (1.0 + (double)c * x[i * dim + dim - 1]) - 0.3 * (double)c;
  return f;
}

/* Every apply of one plan (rows outputs, sources values per field) appended to o. */
static void apply_all(Outputs *o, const ifpm_approx *a, const char *method, size_t dim, int order,
                      const char *at, const double *x, size_t rows) {
  const size_t hessian = dim * (dim + 1) / 2;
  double *value = malloc(rows * MAX_FIELDS * sizeof *value);
  double *grad = malloc(rows * MAX_FIELDS * dim * sizeof *grad);
  for (size_t k = 1; k <= MAX_FIELDS; ++k) {
    double *f = fields(x, N, dim, k);
    char what[40];
    snprintf(what, sizeof what, "%s, k = %zu", at, k);
    begin_case(o, method, dim, order, what);
    IFPM_ASSERT_OK(ifpm_approx_apply_many(a, k, f, value, grad));
    append(o, value, rows * k * sizeof *value);
    append(o, grad, rows * k * dim * sizeof *grad);
    free(f);
  }
  if (order == 2) {
    double *f = fields(x, N, dim, 1), *hess = malloc(rows * hessian * sizeof *hess);
    char what[40];
    snprintf(what, sizeof what, "%s, Hessian", at);
    begin_case(o, method, dim, order, what);
    IFPM_ASSERT_OK(ifpm_approx_apply_hessian(a, f, hess));
    append(o, hess, rows * hessian * sizeof *hess);
    snprintf(what, sizeof what, "%s, Hessian trace", at);
    begin_case(o, method, dim, order, what);
    IFPM_ASSERT_OK(ifpm_approx_apply_laplacian(a, f, value));
    append(o, value, rows * sizeof *value);
    free(f), free(hess);
  }
  free(value), free(grad);
}

/* The outputs of every method, dim and order, at the particles and at targets. */
static Outputs compute_outputs(void) {
  static const char *const methods[] = {"sph", "fpm", "ifpm"};
  Outputs o = {0};
  for (size_t dim = 1; dim <= 3; ++dim) {
    double *x = test_random_points(N, dim, 1.0, 77 + dim);
    double *targets = test_random_points(TARGETS, dim, 1.0, 177 + dim);
    const double spacing = pow(1.0 / N, 1.0 / (double)dim);
    ifpm_particles *p = test_particles(dim, N, x, pow(spacing, (double)dim));
    ifpm_kernel *kernel = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, dim, 1.5 * spacing);
    for (int m = 0; m < 3; ++m)
      for (int order = 1; order <= 2; ++order) {
        if (order == 2 && m == 0) continue; /* sph refuses order 2 */
        ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_type_by_name(methods[m]), dim, kernel);
        assert_non_null(a);
        IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_THREADS, 1));
        IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_ORDER, order));
        if (order == 2)
          IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_LAPLACIAN, IFPM_LAPLACIAN_HESSIAN_TRACE));
        IFPM_ASSERT_OK(ifpm_approx_init(a, p));
        apply_all(&o, a, methods[m], dim, order, "particles", x, N);
        IFPM_ASSERT_OK(ifpm_approx_init_targets(a, p, targets, TARGETS));
        apply_all(&o, a, methods[m], dim, order, "targets", x, TARGETS);
        ifpm_approx_free(a);
      }
    ifpm_kernel_free(kernel);
    /* FPM's AVX2 build evaluates the other polynomial shapes four entries at a time too. */
    const ifpm_kernel_type *const other_shapes[] = {ifpm_kernel_wendland_c2, ifpm_kernel_quintic_spline};
    for (int k = 0; k < 2; ++k) {
      ifpm_kernel *other = ifpm_kernel_alloc(other_shapes[k], dim, 1.5 * spacing);
      ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_fpm, dim, other);
      assert_non_null(a);
      IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_THREADS, 1));
      IFPM_ASSERT_OK(ifpm_approx_init(a, p));
      apply_all(&o, a, ifpm_kernel_name(other), dim, 1, "particles", x, N);
      IFPM_ASSERT_OK(ifpm_approx_init_targets(a, p, targets, TARGETS));
      apply_all(&o, a, ifpm_kernel_name(other), dim, 1, "targets", x, TARGETS);
      ifpm_approx_free(a);
      ifpm_kernel_free(other);
    }
    ifpm_particles_free(p);
    /* Systems that fail: an eighth of the points on a line along x away from the rest (moments
       with a zero row and column in 2D and 3D), an eighth on a diagonal line further away
       (singular with no zero row), twenty more coincident with their predecessors. Four systems
       are inverted at once on AVX2 CPUs, failing ones among them; their condition numbers and
       flags are compared too. */
    for (size_t i = 0; i < N / 4; ++i)
      for (size_t d = 0; d < dim; ++d) {
        const double along = x[i * dim];
        x[i * dim + d] = i < N / 8 ? (d == 0 ? along : 3.0) : 6.0 + along;
      }
    for (size_t i = N / 4; i < N / 4 + 20; ++i)
      for (size_t d = 0; d < dim; ++d) x[i * dim + d] = x[(i - 1) * dim + d];
    p = test_particles(dim, N, x, pow(spacing, (double)dim));
    kernel = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, dim, 1.5 * spacing);
    ifpm_approx *a = ifpm_approx_alloc(ifpm_approx_fpm, dim, kernel);
    assert_non_null(a);
    IFPM_ASSERT_OK(ifpm_approx_set_param(a, IFPM_PARAM_THREADS, 1));
    IFPM_ASSERT_OK(ifpm_approx_init(a, p));
    apply_all(&o, a, "fpm", dim, 1, "degenerate particles", x, N);
    begin_case(&o, "fpm", dim, 1, "degenerate particles' cond and flags");
    double cond[N], flags_as_doubles[N];
    unsigned flags[N];
    IFPM_ASSERT_OK(ifpm_approx_diagnostics(a, cond, flags));
    for (size_t i = 0; i < N; ++i) flags_as_doubles[i] = flags[i];
    append(&o, cond, sizeof cond);
    append(&o, flags_as_doubles, sizeof flags_as_doubles);
    ifpm_approx_free(a);
    ifpm_kernel_free(kernel);
    ifpm_particles_free(p);
    free(x), free(targets);
  }
  return o;
}

static char self_path[4096];

/* What a copy of this program run with IFPM_SIMD=level writes with `mode` (--dump: the path,
   PATH_BYTES, then the outputs; --path: the path alone). */
static unsigned char *run_at_level(const char *level, const char *mode, size_t *size) {
  char command[sizeof self_path + 64];
  snprintf(command, sizeof command, "IFPM_SIMD=%s '%s' %s", level, self_path, mode);
  FILE *child = popen(command, "r");
  assert_non_null(child);
  size_t capacity = 1 << 20;
  unsigned char *bytes = malloc(capacity);
  *size = 0;
  for (size_t got; (got = fread(bytes + *size, 1, capacity - *size, child)) > 0;) {
    *size += got;
    if (*size == capacity) bytes = realloc(bytes, capacity *= 2);
    assert_non_null(bytes);
  }
  assert_int_equal(pclose(child), 0);
  return bytes;
}

/* The path a run reported (its first PATH_BYTES, NUL-padded) is the one IFPM_SIMD=level asks for. */
static void assert_reported_path(const unsigned char *bytes, size_t size, const char *level) {
  char reported[PATH_BYTES + 1] = "";
  assert_true(size >= PATH_BYTES);
  memcpy(reported, bytes, PATH_BYTES);
  if (strcmp(reported, expected_path(level)) != 0)
    fail_msg("IFPM_SIMD=%s took the path \"%s\", expected \"%s\" on this CPU", level, reported,
             expected_path(level));
}

/* The path, NUL-padded to PATH_BYTES, on stdout. */
static int write_path(void) {
  char path[PATH_BYTES] = "";
  snprintf(path, sizeof path, "%s", ifpm_simd_path());
  return fwrite(path, 1, sizeof path, stdout) == sizeof path;
}

/* This process's outputs (the default level) are the same bytes as those at `level`. */
static void assert_default_equals(const char *level) {
  Outputs mine = compute_outputs();
  assert_string_equal(ifpm_simd_path(), expected_path(NULL)); /* the default: what the CPU has */
  size_t size = 0;
  unsigned char *dump = run_at_level(level, "--dump", &size);
  assert_reported_path(dump, size, level);
  const unsigned char *theirs = dump + PATH_BYTES;
  size -= PATH_BYTES;
  assert_int_equal(size, mine.size);
  for (size_t c = 0; c < mine.cases; ++c) {
    const size_t end = c + 1 < mine.cases ? mine.case_start[c + 1] : mine.size;
    for (size_t b = mine.case_start[c]; b < end; b += sizeof(double))
      if (memcmp(mine.bytes + b, theirs + b, sizeof(double)) != 0) {
        double default_value, level_value;
        memcpy(&default_value, mine.bytes + b, sizeof(double));
        memcpy(&level_value, theirs + b, sizeof(double));
        fail_msg("%s: output %zu is %.17g on the default pass, %.17g with IFPM_SIMD=%s", mine.case_name[c],
                 (b - mine.case_start[c]) / sizeof(double), default_value, level_value, level);
      }
  }
  /* The comparison covered what it should: 3 dims x 2 placements x (5 plans x 5 k + 2 plans of
     order 2 x Hessian and trace + 2 other kernels' FPM plans x 5 k) + 3 dims x 5 k of the
     degenerate set and its diagnostics. */
  assert_int_equal(mine.cases, 3 * 2 * (5 * 5 + 2 * 2 + 2 * 5) + 3 * (5 + 1));
  free(mine.bytes);
  free(dump);
}

/* The path each IFPM_SIMD takes, on any CPU (no case above runs on one without AVX2): baseline
   for "baseline"; AVX2 for "avx2" where the CPU has it; for a value that names no level, as for
   none, the highest the CPU has. */
static void test_path_follows_the_environment(void **state) {
  (void)state;
  static const char *const levels[] = {"baseline", "avx2", "avx512vl"};
  for (size_t l = 0; l < sizeof levels / sizeof levels[0]; ++l) {
    size_t size = 0;
    unsigned char *reported = run_at_level(levels[l], "--path", &size);
    assert_int_equal(size, PATH_BYTES);
    /* "avx512vl" is no value IFPM_SIMD knows: it caps nothing, as if unset. */
    assert_reported_path(reported, size, strcmp(levels[l], "avx512vl") == 0 ? NULL : levels[l]);
    free(reported);
  }
  assert_string_equal(ifpm_simd_path(), expected_path(NULL));
  /* Decided once per process: a later IFPM_SIMD changes nothing. */
  assert_int_equal(setenv("IFPM_SIMD", "baseline", 1), 0);
  assert_string_equal(ifpm_simd_path(), expected_path(NULL));
  assert_int_equal(unsetenv("IFPM_SIMD"), 0);
}

/* The default pass (AVX2 or AVX-512) against the baseline one. */
static void test_default_equals_baseline_bit_for_bit(void **state) {
  (void)state;
#if defined(__x86_64__) && defined(__GNUC__)
  __builtin_cpu_init();
  if (!__builtin_cpu_supports("avx2")) skip(); /* both runs would take the baseline pass */
#else
  skip(); /* the AVX2 and AVX-512 passes are built for x86-64 only */
#endif
  assert_default_equals("baseline");
}

/* The AVX-512 pass against the AVX2 one (which the test above compares with the baseline). */
static void test_avx512_equals_avx2_bit_for_bit(void **state) {
  (void)state;
#if defined(__x86_64__) && defined(__GNUC__)
  __builtin_cpu_init();
  if (!__builtin_cpu_supports("avx512f") || !__builtin_cpu_supports("avx512vl"))
    skip(); /* both runs would take the AVX2 (or the baseline) pass */
#else
  skip();
#endif
  assert_default_equals("avx2");
}

int main(int argc, char **argv) {
  if (argc == 2 && strcmp(argv[1], "--path") == 0) return write_path() ? 0 : 1;
  if (argc == 2 && strcmp(argv[1], "--dump") == 0) { /* a copy at the level IFPM_SIMD says */
    Outputs o = compute_outputs();
    const int written = write_path() && fwrite(o.bytes, 1, o.size, stdout) == o.size;
    free(o.bytes);
    return written ? 0 : 1;
  }
  /* This process takes the default pass, whatever the caller's environment says. */
  unsetenv("IFPM_SIMD");
  const ssize_t length = readlink("/proc/self/exe", self_path, sizeof self_path - 1);
  if (length > 0)
    self_path[length] = '\0';
  else
    snprintf(self_path, sizeof self_path, "%s", argv[0]);
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_default_equals_baseline_bit_for_bit),
      cmocka_unit_test(test_avx512_equals_avx2_bit_for_bit),
      cmocka_unit_test(test_path_follows_the_environment),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
