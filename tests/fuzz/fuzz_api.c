/* libFuzzer harness: builds particle sets, kernels, parameters and fields from the input bytes
   (NaN, Inf, huge, tiny, duplicated points included) and drives the whole C API. It aborts
   when the library breaks a promise: a non-finite output after a successful call, an output
   (value, grad, cond, flags, w, the kernel's gradient) written by a failed call, or a diagnostic
   out of range. Parameters include THREADS 0..4. ASan/UBSan catch the rest. */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <ifpm/ifpm.h>

typedef struct {
  const uint8_t *data;
  size_t size;
} input;

static uint8_t take_byte(input *in) {
  if (in->size == 0) return 0;
  const uint8_t b = in->data[0];
  ++in->data;
  --in->size;
  return b;
}

/* A double from 8 raw bytes when the mode byte is odd (anything, NaN and Inf included), else a
   tame value in [0, scale) from one byte. */
static double take_double(input *in, double scale) {
  if (take_byte(in) & 1) {
    double value = 0;
    uint8_t raw[8] = {0};
    for (int b = 0; b < 8; ++b) raw[b] = take_byte(in);
    memcpy(&value, raw, sizeof value);
    return value;
  }
  return scale * take_byte(in) / 256.0;
}

#define SENTINEL 7.25

/* value moved by `ulps` units in the last place. */
static double ulps_from(double value, int ulps) {
  for (; ulps > 0; --ulps) value = nextafter(value, INFINITY);
  for (; ulps < 0; ++ulps) value = nextafter(value, -INFINITY);
  return value;
}

/* FPM's and IFPM's promise on every row of full order (no ILL_CONDITIONED, REDUCED_ORDER or
   ISOLATED): a resolved gradient (doc/stability.md, "Resolved rows"). G, the largest over d of
   sum_j |dgrad_d / df_j|, is measured from the responses to unit fields; the row's radius is
   at least the distance to the nearest particle at a distance above 0 (a row of full order has
   one in its stencil), which makes G r <= COND_MAX and eps G (|x|_inf + r) <= 1 / sqrt(COND_MAX)
   necessary conditions of the library's own. */
static void check_resolved_rows(const ifpm_approx *a, size_t n, size_t dim, const double *x, const unsigned *flags) {
  double cond_max = 0;
  if (ifpm_approx_get_param(a, IFPM_PARAM_COND_MAX, &cond_max) != IFPM_SUCCESS) abort();
  double *unit = calloc(n, sizeof *unit), *grad = malloc(n * dim * sizeof *grad), *sums = calloc(n * dim, sizeof *sums);
  for (size_t j = 0; j < n; ++j) {
    unit[j] = 1;
    const int status = ifpm_approx_apply(a, unit, NULL, grad);
    if (status == IFPM_EDOM) { /* weights near DBL_MAX (spacings near the smallest doubles): */
      free(unit), free(grad), free(sums); /* even a unit field could overflow, and is refused */
      return;
    }
    if (status != IFPM_SUCCESS) abort();
    for (size_t e = 0; e < n * dim; ++e) sums[e] += fabs(grad[e]);
    unit[j] = 0;
  }
  const unsigned degenerate = IFPM_FLAG_ILL_CONDITIONED | IFPM_FLAG_REDUCED_ORDER | IFPM_FLAG_ISOLATED;
  for (size_t i = 0; i < n; ++i) {
    if (flags[i] & degenerate) continue;
    double gain = 0, magnitude = 0, nearest = INFINITY;
    for (size_t d = 0; d < dim; ++d) {
      gain = fmax(gain, sums[i * dim + d]);
      magnitude = fmax(magnitude, fabs(x[i * dim + d]));
    }
    for (size_t j = 0; j < n; ++j) {
      double r2 = 0;
      for (size_t d = 0; d < dim; ++d) r2 += (x[j * dim + d] - x[i * dim + d]) * (x[j * dim + d] - x[i * dim + d]);
      if (r2 > 0) nearest = fmin(nearest, sqrt(r2));
    }
    if (!isfinite(nearest)) continue; /* overflowed distances: nothing to compare with */
    const double slack = 1 + 1e-9;    /* the rounding of the sums, here and in the library */
    if (!(gain * nearest <= cond_max * slack)) abort();
    if (!(0x1p-52 * gain * (magnitude + nearest) <= slack / sqrt(cond_max))) abort();
  }
  free(unit); free(grad); free(sums);
}

/* The flags an init may set (EXTRAPOLATED needs targets; LAPLACIAN_INCONSISTENT is the
   Laplacian's). */
static const unsigned init_flags = IFPM_FLAG_ILL_CONDITIONED | IFPM_FLAG_STENCIL_REPAIRED | IFPM_FLAG_REDUCED_ORDER |
                                   IFPM_FLAG_ISOLATED | IFPM_FLAG_SUPPORT_WIDENED;

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  input in = {data, size};
  const size_t dim = 1 + take_byte(&in) % 3;
  const size_t n = 1 + take_byte(&in) % 48;
  const char *methods[] = {"sph", "fpm", "ifpm", "bad"};
  const char *kernels[] = {"cubic_spline", "quintic_spline", "wendland_c2", "gaussian"};
  const char *method = methods[take_byte(&in) % 4];
  const char *kernel_name = kernels[take_byte(&in) % 4];
  const double h = take_double(&in, 0.5);

  double *x = malloc(n * dim * sizeof *x), *v = malloc(n * sizeof *v), *f = malloc(n * sizeof *f);
  double *value = malloc(n * sizeof *value), *grad = malloc(n * dim * sizeof *grad);
  double *cond = malloc(n * sizeof *cond);
  unsigned *flags = malloc(n * sizeof *flags);
  for (size_t i = 0; i < n; ++i) {
    const uint8_t how = take_byte(&in) % 5;
    for (size_t d = 0; d < dim; ++d) {
      if (how == 0 && i > 0)
        x[i * dim + d] = x[(i - 1) * dim + d]; /* coincident with the previous one */
      else if (how == 1)
        x[i * dim + d] = d == 0 ? take_double(&in, 1.0) : 0.0; /* on a line */
      else if (how == 2 && i > 0)
        /* beside the previous one along the first axis, a few ulps off it across: a line or a
           plane flat to rounding */
        x[i * dim + d] = d == 0 ? x[(i - 1) * dim] + take_double(&in, 0.25) : ulps_from(x[(i - 1) * dim + d], take_byte(&in) % 7 - 3);
      else
        x[i * dim + d] = take_double(&in, 1.0);
    }
    v[i] = take_double(&in, 0.1);
    f[i] = take_double(&in, 10.0);
  }

  ifpm_particles *p = ifpm_particles_alloc(dim, n);
  if (!p) abort(); /* dim and n are valid */
  ifpm_particles_set_positions(p, x);
  switch (take_byte(&in) % 3) {
    case 0: ifpm_particles_set_volumes(p, v); break;
    case 1: ifpm_particles_volumes_uniform(p, v[0]); break;
    default: ifpm_particles_volumes_voronoi1d(p, take_double(&in, 1.0) - 0.5, take_double(&in, 2.0)); break;
  }
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_type_by_name(kernel_name), dim, h);
  /* Supports that fit the cloud: per-particle lengths (some bad: refused, nothing kept) and
     volumes from the number density. */
  if (take_byte(&in) % 3 == 0) {
    double *lengths = malloc(n * sizeof *lengths);
    for (size_t i = 0; i < n; ++i) lengths[i] = take_double(&in, 1.0);
    const int status = ifpm_particles_set_smoothing_lengths(p, lengths);
    if ((status == IFPM_SUCCESS) != (ifpm_particles_smoothing_lengths(p) != NULL)) abort();
    free(lengths);
  }
  if (k && take_byte(&in) % 3 == 0) {
    const double first = ifpm_particles_volumes(p)[0];
    if (ifpm_particles_volumes_from_density(p, k) == IFPM_SUCCESS) {
      for (size_t i = 0; i < n; ++i)
        if (!(isfinite(ifpm_particles_volumes(p)[i]) && ifpm_particles_volumes(p)[i] > 0)) abort();
    } else if (ifpm_particles_volumes(p)[0] != first) {
      abort(); /* a failed call wrote volumes */
    }
  }
  double r[3] = {x[0], n > 1 ? x[1] : 0, 0}, w = SENTINEL, kgrad[3] = {SENTINEL, SENTINEL, SENTINEL};
  if (k) {
    if (ifpm_kernel_eval(k, r, &w, kgrad) == IFPM_SUCCESS) {
      if (!isfinite(w)) abort();
      for (size_t d = 0; d < dim; ++d)
        if (!isfinite(kgrad[d])) abort();
    } else if (w != SENTINEL || kgrad[0] != SENTINEL || kgrad[1] != SENTINEL || kgrad[2] != SENTINEL) {
      abort(); /* a failed eval wrote an output */
    }
  }

  const ifpm_approx_type *type = ifpm_approx_type_by_name(method);
  ifpm_approx *a = ifpm_approx_alloc(type, dim, take_byte(&in) & 1 ? k : NULL);
  if (a) {
    ifpm_approx_set_param(a, IFPM_PARAM_COND_MAX, take_double(&in, 1e9));
    ifpm_approx_set_param(a, IFPM_PARAM_STENCIL_COND, take_double(&in, 1e3));
    ifpm_approx_set_param(a, IFPM_PARAM_STRICT, take_byte(&in) % 3);
    /* 0 (OpenMP's default) to 4 threads: results must not depend on it. A build without
       OpenMP accepts the parameter and runs on one thread. */
    ifpm_approx_set_param(a, IFPM_PARAM_THREADS, take_byte(&in) % 5);
    ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_NEIGHBOURS, take_byte(&in) % 12); /* > n - 1: init refuses */
    ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_FACTOR, take_double(&in, 3.0));
    ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_REPAIR, take_byte(&in) % 3);
    ifpm_approx_set_param(a, IFPM_PARAM_STENCIL_SEARCH, take_byte(&in) % 3);
    const int init_status = ifpm_approx_init(a, p);
    for (size_t i = 0; i < n; ++i) value[i] = SENTINEL;
    for (size_t e = 0; e < n * dim; ++e) grad[e] = SENTINEL;
    for (size_t i = 0; i < n; ++i) cond[i] = SENTINEL;
    for (size_t i = 0; i < n; ++i) flags[i] = 0xA5A5A5A5u;
    const int status = ifpm_approx_apply(a, f, value, grad);
    if (status == IFPM_SUCCESS) {
      if (init_status != IFPM_SUCCESS && ifpm_approx_size(a) == 0) abort();
      for (size_t i = 0; i < n; ++i)
        if (!isfinite(value[i])) abort();
      for (size_t e = 0; e < n * dim; ++e)
        if (!isfinite(grad[e])) abort();
    } else {
      /* nothing written on failure: value and grad, compared with the sentinel's bytes */
      const double sentinel = SENTINEL;
      for (size_t i = 0; i < n; ++i)
        if (memcmp(&value[i], &sentinel, sizeof sentinel) != 0) abort();
      for (size_t e = 0; e < n * dim; ++e)
        if (memcmp(&grad[e], &sentinel, sizeof sentinel) != 0) abort();
      if (ifpm_last_error()[0] == '\0') abort();
    }
    if (ifpm_approx_diagnostics(a, cond, flags) == IFPM_SUCCESS) {
      for (size_t i = 0; i < n; ++i)
        if (isnan(cond[i]) || cond[i] < 0 || (flags[i] & ~init_flags) != 0) abort();
      if (ifpm_approx_count_flagged(a) > n) abort();
      if (init_status == IFPM_SUCCESS && status == IFPM_SUCCESS && strcmp(method, "sph") != 0)
        check_resolved_rows(a, n, dim, x, flags);
    } else {
      for (size_t i = 0; i < n; ++i)
        if (cond[i] != SENTINEL || flags[i] != 0xA5A5A5A5u) abort();
    }
    ifpm_approx_free(a);
  }
  ifpm_kernel_free(k);
  ifpm_particles_free(p);
  free(x); free(v); free(f); free(value); free(grad); free(cond); free(flags);
  return 0;
}
