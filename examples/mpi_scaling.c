/* Weak scaling of libifpm_mpi: P ranks with n particles each against one rank with n.
 *
 *   mpirun -np 1 ./mpi_scaling [n_per_rank] [repeats] [spatial|random] [baseline_file] [repair]
 *   mpirun -np 2 ./mpi_scaling [n_per_rank] [repeats] [spatial|random] [baseline_file] [repair]
 *
 * The union is a uniform random 2D cloud of P*n points in [0, P] x [0, 1] (density n per unit
 * area, mean spacing dx = 1/sqrt(n) whatever P), FPM with the cubic spline, h = 1.2 dx.
 * Each rank draws its own n points (SplitMix64 seeded by the rank):
 *   spatial  rank r draws them in the strip [r, r + 1] x [0, 1], so the ranks' sets already
 *            lie where the bisection puts them and few particles move to another owner;
 *   random   rank r draws them anywhere in [0, P] x [0, 1], so about (P - 1)/P of them move
 *            to another owner in init, and their f and results cross ranks in every apply.
 * Init and apply are timed separately: MPI_Barrier, then the call, then the slowest rank's
 * wall and CPU time (MPI_MAX); the median of `repeats` runs (apply: 4x as many). apply_many of
 * k = 2 fields is timed as apply is. With one rank the serial libifpm on the same points is
 * timed too (CPU): the cost of the distributed layer itself. On a machine shared with other
 * work, wall time measures the load as much as the code; CPU time does not.
 *
 * repair: IFPM_PARAM_SUPPORT_REPAIR, 1 (the default) or 0. With 1, random clouds always have
 * some widened supports, and the distributed init then exchanges a 5.96x wider halo and builds
 * a second time (doc/distributed.md); 0 shows the cost without that.
 *
 * baseline_file ("-" for none): a run with one rank writes its medians there; a run with more ranks and the
 * same n and split reads them and prints t(P ranks, P n) / t(1 rank, n). Run each rank with one
 * thread (OMP_NUM_THREADS=1) so that P ranks use P cores as one rank uses one.
 *
 * Printed: ghosts per rank against owned, halo items sent, and the bytes each rank sends per
 * apply (ifpm_mpi_approx_apply_bytes, counted from the exchange sizes). */
#define _POSIX_C_SOURCE 200809L /* clock_gettime, getrusage */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>

#include <ifpm/ifpm.h>
#include <ifpm/ifpm_mpi.h>

#include "bench_timing.h"

enum { FIELDS = 2 };

static int rank, size;

/* This process's CPU time: what a rank computes, without the time another process of this
 * machine holds its core (a loaded machine inflates wall time, not this; MPI's busy waiting
 * in a collective counts as CPU time, as it would hold a core of its own). */
static double cpu_now(void) {
  struct timespec t;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* Minor page faults of this process so far: fresh memory touched, 12 us a page on the benchmark
 * machine. */
static double minor_faults(void) {
  struct rusage u;
  getrusage(RUSAGE_SELF, &u);
  return (double)u.ru_minflt;
}

typedef struct {
  double wall, cpu; /* medians over the repeats of the slowest rank's time */
  double faults;    /* median over the repeats of the most minor page faults of a rank */
} Timing;

/* The slowest rank's wall and CPU time of each call of `call`, after a barrier; medians. */
#define TIME_COLLECTIVE(result, repeats, call)                                       \
  do {                                                                               \
    double walls_[BENCH_MAX_REPEATS], cpus_[BENCH_MAX_REPEATS];                      \
    double faults_[BENCH_MAX_REPEATS];                                               \
    for (int r_ = 0; r_ < (repeats); ++r_) {                                         \
      MPI_Barrier(MPI_COMM_WORLD);                                                   \
      const double start_ = bench_now(), cpu_start_ = cpu_now();                     \
      const double faults_start_ = minor_faults();                                   \
      if ((call) != IFPM_SUCCESS) {                                                  \
        if (rank == 0) fprintf(stderr, "mpi_scaling: %s\n", ifpm_mpi_last_error());  \
        MPI_Abort(MPI_COMM_WORLD, 1);                                                \
      }                                                                              \
      double elapsed_[3] = {bench_now() - start_, cpu_now() - cpu_start_,            \
                            minor_faults() - faults_start_};                         \
      MPI_Allreduce(MPI_IN_PLACE, elapsed_, 3, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD); \
      walls_[r_] = elapsed_[0], cpus_[r_] = elapsed_[1], faults_[r_] = elapsed_[2];  \
    }                                                                                \
    (result).wall = bench_median(walls_, (size_t)(repeats));                         \
    (result).cpu = bench_median(cpus_, (size_t)(repeats));                           \
    (result).faults = bench_median(faults_, (size_t)(repeats));                      \
  } while (0)

/* min, max and sum over the ranks of a per-rank count */
static void spread(double mine, double *lo, double *hi, double *sum) {
  MPI_Allreduce(&mine, lo, 1, MPI_DOUBLE, MPI_MIN, MPI_COMM_WORLD);
  MPI_Allreduce(&mine, hi, 1, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
  MPI_Allreduce(&mine, sum, 1, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
}

static double serial_time(const ifpm_approx_type *T, const ifpm_kernel *kernel, int repair, size_t n,
                          const double *x, const double *f, int repeats, double *apply_time) {
  double times[BENCH_MAX_REPEATS];
  ifpm_approx *a = ifpm_approx_alloc(T, 2, kernel);
  ifpm_approx_set_param(a, IFPM_PARAM_SUPPORT_REPAIR, repair);
  ifpm_particles *p = ifpm_particles_alloc(2, n);
  double *value = malloc(n * sizeof *value), *grad = malloc(2 * n * sizeof *grad);
  ifpm_particles_set_positions(p, x);
  for (int r = 0; r < repeats; ++r) {
    const double start = cpu_now();
    if (ifpm_approx_init(a, p) != IFPM_SUCCESS) fprintf(stderr, "mpi_scaling: %s\n", ifpm_last_error());
    times[r] = cpu_now() - start;
  }
  const double init = bench_median(times, (size_t)repeats);
  for (int r = 0; r < 4 * repeats; ++r) {
    const double start = cpu_now();
    ifpm_approx_apply(a, f, value, grad);
    times[r] = cpu_now() - start;
  }
  *apply_time = bench_median(times, (size_t)(4 * repeats));
  free(value), free(grad);
  ifpm_particles_free(p);
  ifpm_approx_free(a);
  return init;
}

int main(int argc, char **argv) {
  MPI_Init(&argc, &argv);
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  const size_t n = argc > 1 ? (size_t)strtoull(argv[1], NULL, 10) : 1000000;
  int repeats = argc > 2 ? atoi(argv[2]) : 5;
  const char *split = argc > 3 ? argv[3] : "spatial";
  const char *baseline = argc > 4 && strcmp(argv[4], "-") != 0 ? argv[4] : NULL;
  const int repair = argc > 5 ? atoi(argv[5]) : 1;
  const int spatial = strcmp(split, "spatial") == 0;
  if (n < 16 || repeats < 1 || (!spatial && strcmp(split, "random") != 0) || (repair != 0 && repair != 1)) {
    if (rank == 0)
      fprintf(stderr,
              "usage: mpi_scaling [n_per_rank >= 16] [repeats] [spatial|random] [baseline_file|-] [repair "
              "0|1]\n");
    MPI_Finalize();
    return 2;
  }
  if (4 * repeats > BENCH_MAX_REPEATS) repeats = BENCH_MAX_REPEATS / 4;

  /* This rank's n points of the union's uniform cloud in [0, P] x [0, 1]. */
  uint64_t state = 0x5EEDull + 0x9E3779B97F4A7C15ull * (uint64_t)rank;
  double *x = malloc(2 * n * sizeof *x), *f = malloc(FIELDS * n * sizeof *f);
  double *value = malloc(FIELDS * n * sizeof *value), *grad = malloc(2 * FIELDS * n * sizeof *grad);
  for (size_t i = 0; i < n; ++i) {
    x[2 * i] = spatial ? rank + bench_uniform(&state) : size * bench_uniform(&state);
    x[2 * i + 1] = bench_uniform(&state);
    f[FIELDS * i] = x[2 * i] + 2 * x[2 * i + 1]; /* linear: FPM's gradient is exact */
    f[FIELDS * i + 1] = sin(x[2 * i]) * x[2 * i + 1];
  }
  double *f_first = malloc(n * sizeof *f_first);
  for (size_t i = 0; i < n; ++i) f_first[i] = f[FIELDS * i];

  const double dx = 1 / sqrt((double)n), h = 1.2 * dx;
  ifpm_kernel *kernel = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 2, h);
  ifpm_mpi_approx *a = ifpm_mpi_approx_alloc(MPI_COMM_WORLD, ifpm_approx_fpm, 2, kernel);
  ifpm_mpi_approx_set_param(a, IFPM_PARAM_SUPPORT_REPAIR, repair);

  Timing t_init, t_apply, t_many;
  TIME_COLLECTIVE(t_init, repeats, ifpm_mpi_approx_init(a, n, x, NULL));
  TIME_COLLECTIVE(t_apply, 4 * repeats, ifpm_mpi_approx_apply(a, f_first, value, grad));
  TIME_COLLECTIVE(t_many, 4 * repeats, ifpm_mpi_approx_apply_many(a, FIELDS, f, value, grad));

  /* The linear field's gradient (field 0 of the last apply_many): exact up to rounding. */
  double error = 0;
  for (size_t i = 0; i < n; ++i)
    error = fmax(error, fmax(fabs(grad[2 * FIELDS * i] - 1), fabs(grad[2 * FIELDS * i + 1] - 2)));
  MPI_Allreduce(MPI_IN_PLACE, &error, 1, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
  unsigned *flags = malloc(n * sizeof *flags);
  ifpm_mpi_approx_diagnostics(a, NULL, flags);
  double widened = 0;
  for (size_t i = 0; i < n; ++i) widened += (flags[i] & IFPM_FLAG_SUPPORT_WIDENED) != 0;
  MPI_Allreduce(MPI_IN_PLACE, &widened, 1, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);

  double owned_lo, owned_hi, owned_sum, ghost_lo, ghost_hi, ghost_sum, halo_lo, halo_hi, halo_sum;
  double bytes_lo, bytes_hi, bytes_sum, many_lo, many_hi, many_sum;
  spread((double)ifpm_mpi_approx_owned(a), &owned_lo, &owned_hi, &owned_sum);
  spread((double)ifpm_mpi_approx_ghosts(a), &ghost_lo, &ghost_hi, &ghost_sum);
  spread((double)ifpm_mpi_approx_halo_size(a), &halo_lo, &halo_hi, &halo_sum);
  spread((double)ifpm_mpi_approx_apply_bytes(a, 1), &bytes_lo, &bytes_hi, &bytes_sum);
  spread((double)ifpm_mpi_approx_apply_bytes(a, FIELDS), &many_lo, &many_hi, &many_sum);

  double serial_init = 0, serial_apply = 0;
  if (size == 1)
    serial_init = serial_time(ifpm_approx_fpm, kernel, repair, n, x, f_first, repeats, &serial_apply);

  if (rank == 0) {
    const char *threads = getenv("OMP_NUM_THREADS");
    printf(
        "mpi_scaling: FPM 2D, cubic spline, h = 1.2 dx, %d rank(s) x %zu particles (%s split), support "
        "repair %d, OMP_NUM_THREADS=%s, medians of %d (apply %d)\n",
        size, n, split, repair, threads ? threads : "(unset)", repeats, 4 * repeats);
    printf("                  wall (s)    CPU (s)\n");
    printf("  init            %8.4f   %8.4f (%.0f minor page faults)\n", t_init.wall, t_init.cpu, t_init.faults);
    printf("  apply           %8.4f   %8.4f\n", t_apply.wall, t_apply.cpu);
    printf("  apply_many k=%d  %8.4f   %8.4f (%.2fx one apply's CPU)\n", FIELDS, t_many.wall, t_many.cpu,
           t_many.cpu / t_apply.cpu);
    if (size == 1)
      printf(
          "  serial libifpm  init %.4f s, apply %.4f s CPU (the distributed layer: init %.2fx, apply "
          "%.2fx)\n",
          serial_init, serial_apply, t_init.cpu / serial_init, t_apply.cpu / serial_apply);
    printf("  owned per rank  %.0f .. %.0f\n", owned_lo, owned_hi);
    printf("  ghosts per rank %.0f .. %.0f (%.3f%% .. %.3f%% of owned)\n", ghost_lo, ghost_hi,
           100 * ghost_lo / owned_hi, 100 * ghost_hi / owned_lo);
    printf("  halo items sent %.0f .. %.0f per rank\n", halo_lo, halo_hi);
    printf("  bytes sent per apply        %.0f .. %.0f per rank, %.0f in all\n", bytes_lo, bytes_hi,
           bytes_sum);
    printf("  bytes sent per apply_many   %.0f .. %.0f per rank, %.0f in all\n", many_lo, many_hi, many_sum);
    printf("  supports widened %.0f; max |grad f - (1, 2)| = %.1e for f = x + 2y\n", widened, error);
    if (baseline && size == 1) {
      FILE *out = fopen(baseline, "w");
      if (out) {
        fprintf(out, "%zu %s/%d %.9g %.9g %.9g %.9g %.9g %.9g\n", n, split, repair, t_init.wall, t_apply.wall,
                t_many.wall, t_init.cpu, t_apply.cpu, t_many.cpu);
        fclose(out);
      }
    } else if (baseline) {
      FILE *in = fopen(baseline, "r");
      size_t base_n = 0;
      char base_split[16] = "", split_key[16];
      snprintf(split_key, sizeof split_key, "%s/%d", split, repair);
      Timing b_init, b_apply, b_many;
      if (in &&
          fscanf(in, "%zu %15s %lf %lf %lf %lf %lf %lf", &base_n, base_split, &b_init.wall, &b_apply.wall,
                 &b_many.wall, &b_init.cpu, &b_apply.cpu, &b_many.cpu) == 8 &&
          base_n == n && strcmp(base_split, split_key) == 0) {
        printf(
            "  weak scaling t(%d ranks, %d n) / t(1 rank, n), wall: init %.2f, apply %.2f, apply_many %.2f\n",
            size, size, t_init.wall / b_init.wall, t_apply.wall / b_apply.wall, t_many.wall / b_many.wall);
        printf(
            "  weak scaling t(%d ranks, %d n) / t(1 rank, n), CPU:  init %.2f, apply %.2f, apply_many %.2f\n",
            size, size, t_init.cpu / b_init.cpu, t_apply.cpu / b_apply.cpu, t_many.cpu / b_many.cpu);
      } else
        printf("  no one-rank baseline for n = %zu, %s split, repair %d in %s\n", n, split, repair, baseline);
      if (in) fclose(in);
    }
  }
  ifpm_mpi_approx_free(a);
  ifpm_kernel_free(kernel);
  free(x), free(f), free(f_first), free(value), free(grad), free(flags);
  MPI_Finalize();
  return 0;
}
