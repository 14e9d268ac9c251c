/* init_memory: what FPM's init pays for memory (doc/benchmarks.md, "Init memory").
 *
 *   init_memory [N [REPEATS [THREADS]]]     defaults: 1000000 5 1
 *
 * 2D particles uniform at random in the unit square (a fixed xorshift seed), cubic spline,
 * h = 1.2 dx, FPM, value and gradient. In one process, in this order:
 *   first     the first init of the process, at N, on THREADS threads;
 *   re-init   the same approximator initialised again, REPEATS times;
 *   moved     the same approximator initialised again after every particle moved 0.1 dx (a
 *             random direction, reflected at the box's sides), REPEATS steps in a row: what a
 *             Lagrangian code pays per time step;
 *   apply     the re-initialised plan applied REPEATS times (value and gradient);
 *   fresh     a new approximator each time (the previous one freed first), REPEATS times;
 *   scaling   fresh inits at N, then N/4 REPEATS times, then N again: t(N)/t(N/4) with the
 *             large case run first and last;
 *   threads   1 and 2 threads, interleaved, REPEATS times each: re-init (after two untimed
 *             inits of each approximator: its second init still builds in fresh memory, the
 *             spare arena of its first plan exists from its third), fresh, and apply.
 * Every init is timed (wall clock, and CPU time: user + system, the system part being where
 * page faults are paid; on a loaded machine CPU time is the steadier figure) and its
 * minor page faults counted (getrusage ru_minflt before and after); the peak RSS growth over
 * the first init (ru_maxrss) is set against the plan's bytes: entries x (8 stride + 4) + n x 24
 * (offsets, cond, flags and order). Times are medians; the page-fault counts and ratios are what
 * to compare across builds on a shared machine. */
#define _POSIX_C_SOURCE 200809L /* clock_gettime, getrusage */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include <ifpm/ifpm.h>

#include "bench_timing.h"
#include <sys/resource.h>

enum { MAX_REPEATS = 101 };

static struct rusage usage(void) {
  struct rusage u;
  getrusage(RUSAGE_SELF, &u);
  return u;
}

static void fail(const char *what) {
  fprintf(stderr, "init_memory: %s: %s\n", what, ifpm_last_error());
  exit(1);
}

/* n random points in the unit square, volumes 1/n. */
static ifpm_particles *random_particles(size_t n, uint64_t seed) {
  double *x = malloc(2 * n * sizeof *x);
  ifpm_particles *p = ifpm_particles_alloc(2, n);
  if (!x || !p) fail("particles");
  for (size_t i = 0; i < 2 * n; ++i) {
    seed ^= seed << 13, seed ^= seed >> 7, seed ^= seed << 17;
    x[i] = (double)(seed >> 11) * 0x1p-53;
  }
  if (ifpm_particles_set_positions(p, x) || ifpm_particles_volumes_uniform(p, 1.0 / (double)n))
    fail("particles");
  free(x);
  return p;
}

/* Moves every particle of p by `step` in a random direction, reflected into the unit square. */
static void move_particles(ifpm_particles *p, size_t n, double step, uint64_t *seed) {
  const double *x = ifpm_particles_positions(p);
  double *moved = malloc(2 * n * sizeof *moved);
  if (!moved) fail("moved particles");
  for (size_t i = 0; i < n; ++i) {
    *seed ^= *seed << 13, *seed ^= *seed >> 7, *seed ^= *seed << 17;
    const double angle = 6.283185307179586 * (double)(*seed >> 11) * 0x1p-53;
    const double shift[2] = {step * cos(angle), step * sin(angle)};
    for (int d = 0; d < 2; ++d) {
      double y = x[2 * i + d] + shift[d];
      if (y < 0) y = -y;
      if (y > 1) y = 2 - y;
      moved[2 * i + d] = y;
    }
  }
  if (ifpm_particles_set_positions(p, moved)) fail("moved particles");
  free(moved);
}

static ifpm_approx *fpm(size_t n, int threads) {
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 2, 1.2 / sqrt((double)n));
  ifpm_approx *a = k ? ifpm_approx_alloc(ifpm_approx_fpm, 2, k) : NULL;
  if (!a || ifpm_approx_set_param(a, IFPM_PARAM_THREADS, threads)) fail("approximator");
  ifpm_kernel_free(k);
  return a;
}

typedef struct {
  double seconds, cpu_seconds, system_seconds;  // wall clock; CPU time, and its part in the kernel
  long faults;
} Cost;

static double seconds_of(struct timeval t) {
  return (double)t.tv_sec + 1e-6 * (double)t.tv_usec;
}

static Cost init(ifpm_approx *a, const ifpm_particles *p) {
  const struct rusage before = usage();
  const double start = bench_now();
  if (ifpm_approx_init(a, p)) fail("ifpm_approx_init");
  const double end = bench_now();
  const struct rusage after = usage();
  const double system = seconds_of(after.ru_stime) - seconds_of(before.ru_stime);
  Cost c = {end - start, seconds_of(after.ru_utime) - seconds_of(before.ru_utime) + system, system,
            after.ru_minflt - before.ru_minflt};
  return c;
}

/* A fresh approximator's init, freed right after. */
static Cost fresh_init(const ifpm_particles *p, size_t n, int threads) {
  ifpm_approx *a = fpm(n, threads);
  Cost c = init(a, p);
  ifpm_approx_free(a);
  return c;
}

typedef struct {
  double seconds[MAX_REPEATS], cpu_seconds[MAX_REPEATS], system_seconds[MAX_REPEATS], faults[MAX_REPEATS];
  size_t count;
} Series;

static void add(Series *s, Cost c) {
  s->seconds[s->count] = c.seconds;
  s->cpu_seconds[s->count] = c.cpu_seconds;
  s->system_seconds[s->count] = c.system_seconds;
  s->faults[s->count++] = (double)c.faults;
}

static void print_series(const char *name, const Series *s, Cost first) {
  const double t = bench_median(s->seconds, s->count), cpu = bench_median(s->cpu_seconds, s->count);
  printf("| %s | %.3f s | %.3f s | %.3f s | %.0f | %.2f | %.2f |\n", name, t, cpu,
         bench_median(s->system_seconds, s->count), bench_median(s->faults, s->count), first.seconds / t,
         first.cpu_seconds / cpu);
}

int main(int argc, char **argv) {
  const size_t n = argc > 1 ? strtoul(argv[1], NULL, 10) : 1000000;
  const size_t repeats = argc > 2 ? strtoul(argv[2], NULL, 10) : 5;
  const int threads = argc > 3 ? atoi(argv[3]) : 1;
  if (n < 16 || repeats < 1 || repeats > MAX_REPEATS || threads < 1) {
    fprintf(stderr, "usage: init_memory [N >= 16 [REPEATS 1..%d [THREADS >= 1]]]\n", MAX_REPEATS);
    return 2;
  }
  const size_t quarter = n / 4;
  ifpm_particles *p = random_particles(n, 0x9e3779b97f4a7c15u);
  ifpm_particles *q = random_particles(quarter, 0x2545f4914f6cdd1du);

  /* The first init of the process. */
  const long rss_before = usage().ru_maxrss;
  ifpm_approx *a = fpm(n, threads);
  const Cost first = init(a, p);
  const long rss_peak = usage().ru_maxrss;
  const double entries = (double)ifpm_approx_stencil_entries(a);
  const double plan_bytes = entries * (3 * 8 + 4) + (double)n * 24;
  printf("FPM 2D, n = %zu, h = 1.2 dx, %d thread(s), %zu repeats; %.0f stencil entries, plan %.1f MB\n\n", n,
         threads, repeats, entries, plan_bytes / 1e6);
  printf(
      "| init | time (median) | CPU time | of it system | minor page faults | first / this, time | "
      "first / this, CPU |\n|---|---|---|---|---|---|---|\n");
  printf("| first of the process | %.3f s | %.3f s | %.3f s | %ld | 1.00 | 1.00 |\n", first.seconds,
         first.cpu_seconds, first.system_seconds, first.faults);

  Series reinit = {0}, fresh = {0}, moved = {0};
  for (size_t r = 0; r < repeats; ++r) add(&reinit, init(a, p));
  /* A Lagrangian sequence on a copy of the particles: each step moves them 0.1 dx on. */
  ifpm_particles *lagrangian = random_particles(n, 0x9e3779b97f4a7c15u);
  uint64_t move_seed = 0x853c49e6748fea9bu;
  for (size_t r = 0; r < repeats; ++r) {
    move_particles(lagrangian, n, 0.1 / sqrt((double)n), &move_seed);
    add(&moved, init(a, lagrangian));
  }
  ifpm_particles_free(lagrangian);
  /* apply reads the plan: where it lives must not slow it down */
  double *f = malloc(n * sizeof *f), *value = malloc(n * sizeof *value), *grad = malloc(2 * n * sizeof *grad);
  if (!f || !value || !grad) fail("fields");
  const double *x = ifpm_particles_positions(p);
  for (size_t i = 0; i < n; ++i) f[i] = sin(3.0 * x[2 * i]) * cos(2.0 * x[2 * i + 1]);
  double apply_seconds[MAX_REPEATS];
  for (size_t r = 0; r < repeats; ++r) {
    const double start = bench_now();
    if (ifpm_approx_apply(a, f, value, grad)) fail("ifpm_approx_apply");
    apply_seconds[r] = bench_now() - start;
  }
  free(f), free(value), free(grad);
  ifpm_approx_free(a);
  for (size_t r = 0; r < repeats; ++r) add(&fresh, fresh_init(p, n, threads));
  print_series("re-init, same approximator", &reinit, first);
  print_series("fresh approximator", &fresh, first);
  print_series("re-init after a move of 0.1 dx", &moved, first);
  printf("\nre-init after a move / fresh approximator: %.2f (time), %.2f (CPU)\n",
         bench_median(moved.seconds, moved.count) / bench_median(fresh.seconds, fresh.count),
         bench_median(moved.cpu_seconds, moved.count) / bench_median(fresh.cpu_seconds, fresh.count));
  printf("\napply (value and gradient, the re-initialised plan): %.1f ms\n",
         1e3 * bench_median(apply_seconds, repeats));

  Series small = {0};
  const Cost large_first = fresh_init(p, n, threads);
  for (size_t r = 0; r < repeats; ++r) add(&small, fresh_init(q, quarter, threads));
  const Cost large_last = fresh_init(p, n, threads);
  const double t_small = bench_median(small.seconds, small.count),
               cpu_small = bench_median(small.cpu_seconds, small.count);
  printf(
      "\nscaling (fresh approximators): t(%zu) = %.3f s first, %.3f s last; t(%zu) = %.3f s (%.0f faults); "
      "t(4n)/t(n) = %.2f first, %.2f last; in CPU time %.2f first, %.2f last\n",
      n, large_first.seconds, large_last.seconds, quarter, t_small, bench_median(small.faults, small.count),
      large_first.seconds / t_small, large_last.seconds / t_small, large_first.cpu_seconds / cpu_small,
      large_last.cpu_seconds / cpu_small);

  const double faulted = 4096.0 * (double)first.faults;
  printf(
      "peak RSS growth over the first init: %.1f MB = %.2f x the plan; first init faulted %.1f MB = %.2f x "
      "the plan\n",
      (double)(rss_peak - rss_before) / 1024.0, 1024.0 * (double)(rss_peak - rss_before) / plan_bytes,
      faulted / 1e6, faulted / plan_bytes);

  Series one = {0}, two = {0}, one_fresh = {0}, two_fresh = {0};
  ifpm_approx *a1 = fpm(n, 1), *a2 = fpm(n, 2);
  for (int warm_up = 0; warm_up < 2; ++warm_up) init(a1, p), init(a2, p);
  for (size_t r = 0; r < repeats; ++r) {
    add(&one, init(a1, p));
    add(&two, init(a2, p));
  }
  double apply_one[MAX_REPEATS], apply_two[MAX_REPEATS];
  f = malloc(n * sizeof *f), value = malloc(n * sizeof *value), grad = malloc(2 * n * sizeof *grad);
  if (!f || !value || !grad) fail("fields");
  for (size_t i = 0; i < n; ++i) f[i] = sin(3.0 * x[2 * i]) * cos(2.0 * x[2 * i + 1]);
  for (size_t r = 0; r < repeats; ++r) {
    double start = bench_now();
    if (ifpm_approx_apply(a1, f, value, grad)) fail("ifpm_approx_apply");
    apply_one[r] = bench_now() - start;
    start = bench_now();
    if (ifpm_approx_apply(a2, f, value, grad)) fail("ifpm_approx_apply");
    apply_two[r] = bench_now() - start;
  }
  free(f), free(value), free(grad);
  ifpm_approx_free(a1);
  ifpm_approx_free(a2);
  for (size_t r = 0; r < repeats; ++r) {
    add(&one_fresh, fresh_init(p, n, 1));
    add(&two_fresh, fresh_init(p, n, 2));
  }
  const double t1 = bench_median(one.seconds, one.count), t2 = bench_median(two.seconds, two.count);
  const double f1 = bench_median(one_fresh.seconds, one_fresh.count),
               f2 = bench_median(two_fresh.seconds, two_fresh.count);
  printf(
      "threads: re-init 1 thread %.3f s (%.0f faults), 2 threads %.3f s (%.0f faults, %.3f s CPU): %.2fx; "
      "fresh 1 thread %.3f s (%.0f faults), 2 threads %.3f s (%.0f faults, %.3f s CPU): %.2fx\n",
      t1, bench_median(one.faults, one.count), t2, bench_median(two.faults, two.count),
      bench_median(two.cpu_seconds, two.count), t1 / t2, f1, bench_median(one_fresh.faults, one_fresh.count), f2,
      bench_median(two_fresh.faults, two_fresh.count), bench_median(two_fresh.cpu_seconds, two_fresh.count), f1 / f2);
  const double apply1 = bench_median(apply_one, repeats), apply2 = bench_median(apply_two, repeats);
  printf("threads: apply 1 thread %.1f ms, 2 threads %.1f ms: %.2fx\n", 1e3 * apply1, 1e3 * apply2,
         apply1 / apply2);
  ifpm_particles_free(q);
  ifpm_particles_free(p);
  return 0;
}
