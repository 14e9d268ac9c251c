/* What the benchmark examples share: a monotonic clock, the median of repeated runs and a
 * portable uniform generator (the same points on every platform). Header-only and static, so
 * that each example stays one file to build by hand with this header beside it. */
#ifndef IFPM_EXAMPLES_BENCH_TIMING_H
#define IFPM_EXAMPLES_BENCH_TIMING_H

#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* The most repeats a median is taken over. */
enum { BENCH_MAX_REPEATS = 101 };

static inline double bench_now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static inline int bench_compare_doubles(const void *a, const void *b) {
  const double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

/* count <= BENCH_MAX_REPEATS values. */
static inline double bench_median(const double *values, size_t count) {
  double sorted[BENCH_MAX_REPEATS];
  memcpy(sorted, values, count * sizeof *values);
  qsort(sorted, count, sizeof *sorted, bench_compare_doubles);
  return count % 2 ? sorted[count / 2] : 0.5 * (sorted[count / 2 - 1] + sorted[count / 2]);
}

/* SplitMix64 in [0, 1). */
static inline double bench_uniform(uint64_t *state) {
  uint64_t z = (*state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return (double)((z ^ (z >> 31)) >> 11) * 0x1.0p-53;
}

#endif
