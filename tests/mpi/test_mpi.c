/* libifpm_mpi against libifpm on the union of all ranks' particles, for SPH, FPM and IFPM in
 * 1D, 2D and 3D, over the splits that stress the decomposition: random, all on one rank, a
 * rank with none, interleaved indices, a grid (ties, particles on the bisection planes) and
 * coincident particles on different ranks. Every rank computes the serial reference on the
 * whole union and checks its own part; rank 0 prints cmocka's case lines for the verdict of
 * all ranks (run under mpirun -np P by meson, P = 1..4). */
#include <ifpm/ifpm.h>
#include <ifpm/ifpm_mpi.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mpi_cases.h"

/* Deterministic: every rank draws the same numbers. */
static unsigned long long lcg_state;
static double uniform(void) {
  lcg_state = lcg_state * 6364136223846793005ull + 1442695040888963407ull;
  return (double)(lcg_state >> 11) / 9007199254740992.0;
}


/* A union of n particles in dim dimensions and its split: rank r holds particles
 * [first[r], first[r] + count[r]) of the union. */
typedef struct {
  size_t dim, n;
  double *x;
  size_t first[64], count[64];
} Layout;

static double field(const double *x, size_t dim) {
  double f = sin(1.3 * x[0]) + 0.5 * x[0] * x[0];
  if (dim > 1) f += cos(0.7 * x[1]) * x[0];
  if (dim > 2) f += x[2] * x[2] * x[1];
  return f;
}

static void split_evenly(Layout *l) {
  size_t at = 0;
  for (int r = 0; r < size; ++r) {
    l->first[r] = at;
    l->count[r] = l->n / size + ((size_t)r < l->n % size);
    at += l->count[r];
  }
}

static void split_randomly(Layout *l) {
  /* size-1 random cut points, sorted */
  size_t cut[65];
  cut[0] = 0;
  cut[size] = l->n;
  for (int r = 1; r < size; ++r) cut[r] = (size_t)(uniform() * (double)l->n);
  for (int r = 1; r < size; ++r)
    for (int s = r + 1; s < size; ++s)
      if (cut[s] < cut[r]) { size_t t = cut[r]; cut[r] = cut[s]; cut[s] = t; }
  for (int r = 0; r < size; ++r) l->first[r] = cut[r], l->count[r] = cut[r + 1] - cut[r];
}

static Layout random_points(size_t dim, size_t n) {
  Layout l = {dim, n, malloc(n * dim * sizeof(double)), {0}, {0}};
  for (size_t i = 0; i < n * dim; ++i) l.x[i] = uniform();
  return l;
}

/* side^dim grid points of spacing 1/side; interleaved: union index i is the grid point
 * (i % size) * (n / size) + i / size, so that each rank's particles are spread evenly. */
static Layout grid(size_t dim, size_t side, int interleaved) {
  size_t n = 1;
  for (size_t d = 0; d < dim; ++d) n *= side;
  Layout l = {dim, n, malloc(n * dim * sizeof(double)), {0}, {0}};
  for (size_t i = 0; i < n; ++i) {
    size_t g = i, rest;
    if (interleaved) {
      /* rank r gets the grid points r, r + size, r + 2 size, ... */
      size_t r = 0, at = 0;
      split_evenly(&l);
      while (i >= at + l.count[r]) at += l.count[r++];
      g = r + (i - at) * (size_t)size;
    }
    rest = g;
    for (size_t d = 0; d < dim; ++d) {
      l.x[i * dim + d] = (double)(rest % side) / (double)side;
      rest /= side;
    }
  }
  split_evenly(&l);
  return l;
}

/* Every particle twice, the copy on another rank (the second half of the union). */
static Layout coincident(size_t dim, size_t n_half) {
  Layout l = random_points(dim, 2 * n_half);
  memcpy(l.x + n_half * dim, l.x, n_half * dim * sizeof(double));
  split_evenly(&l);
  return l;
}

static double max_abs(const double *v, size_t n) {
  double m = 0;
  for (size_t i = 0; i < n; ++i) m = fmax(m, fabs(v[i]));
  return m;
}

/* Particles of the last compare() whose support the serial FPM widened, and whose stencil the
   serial IFPM repaired. */
static size_t serial_widened, serial_repaired;
/* IFPM_PARAM_ORDER and IFPM_PARAM_SUPPORT_NEIGHBOURS of compare()'s serial and distributed
   approximators. */
static int compare_order = 1;
static int compare_support_neighbours = 0;

/* Distributed against serial on the union; returns nothing, records failures. */
static void compare(const char *method, const Layout *l, double h) {
  const size_t dim = l->dim, n = l->n, mine = l->count[rank], first = l->first[rank];
  const ifpm_approx_type *T = ifpm_approx_type_by_name(method);
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, dim, h);
  double *f = malloc(n * sizeof(double)), *value = malloc(n * sizeof(double)), *grad = malloc(n * dim * sizeof(double));
  double *cond = malloc(n * sizeof(double));
  unsigned *flags = malloc(n * sizeof(unsigned));
  for (size_t i = 0; i < n; ++i) f[i] = field(&l->x[i * dim], dim);

  ifpm_approx *serial = ifpm_approx_alloc(T, dim, k);
  CHECK(ifpm_approx_set_param(serial, IFPM_PARAM_ORDER, compare_order) == IFPM_SUCCESS, "serial order");
  if (T != ifpm_approx_ifpm)
    CHECK(ifpm_approx_set_param(serial, IFPM_PARAM_SUPPORT_NEIGHBOURS, compare_support_neighbours) == IFPM_SUCCESS,
          "serial support neighbours");
  ifpm_particles *p = ifpm_particles_alloc(dim, n);
  ifpm_particles_set_positions(p, l->x);
  CHECK(ifpm_approx_init(serial, p) == IFPM_SUCCESS, "serial init: %s", ifpm_last_error());
  CHECK(ifpm_approx_apply(serial, f, value, grad) == IFPM_SUCCESS, "serial apply");
  CHECK(ifpm_approx_diagnostics(serial, cond, flags) == IFPM_SUCCESS, "serial diagnostics");
  const double value_scale = max_abs(value, n), grad_scale = max_abs(grad, n * dim);
  serial_widened = serial_repaired = 0;
  for (size_t i = 0; i < n; ++i) serial_widened += (flags[i] & IFPM_FLAG_SUPPORT_WIDENED) != 0;
  for (size_t i = 0; i < n; ++i) serial_repaired += (flags[i] & IFPM_FLAG_STENCIL_REPAIRED) != 0;

  ifpm_mpi_approx *a = ifpm_mpi_approx_alloc(MPI_COMM_WORLD, T, dim, k);
  CHECK(a != NULL, "alloc: %s", ifpm_mpi_last_error());
  CHECK(ifpm_mpi_approx_set_param(a, IFPM_PARAM_ORDER, compare_order) == IFPM_SUCCESS, "order");
  if (T != ifpm_approx_ifpm)
    CHECK(ifpm_mpi_approx_set_param(a, IFPM_PARAM_SUPPORT_NEIGHBOURS, compare_support_neighbours) == IFPM_SUCCESS,
          "support neighbours: %s", ifpm_mpi_last_error());
  double *v = malloc((mine + 1) * sizeof(double)), *g = malloc((mine + 1) * dim * sizeof(double));
  double *c = malloc((mine + 1) * sizeof(double));
  unsigned *fl = malloc((mine + 1) * sizeof(unsigned));
  int code = ifpm_mpi_approx_init(a, mine, mine ? &l->x[first * dim] : NULL, NULL);
  CHECK(code == IFPM_SUCCESS, "init: %s", ifpm_mpi_last_error());
  if (code == IFPM_SUCCESS) {
    CHECK(ifpm_mpi_approx_apply(a, &f[first], v, g) == IFPM_SUCCESS, "apply: %s", ifpm_mpi_last_error());
    CHECK(ifpm_mpi_approx_diagnostics(a, c, fl) == IFPM_SUCCESS, "diagnostics");
    for (size_t i = 0; i < mine; ++i) {
      const size_t u = first + i;
      CHECK(fabs(v[i] - value[u]) <= 1e-13 * value_scale, "%s %zuD: value of union particle %zu: %.17g, serial %.17g",
            method, dim, u, v[i], value[u]);
      for (size_t d = 0; d < dim; ++d)
        CHECK(fabs(g[i * dim + d] - grad[u * dim + d]) <= 1e-13 * grad_scale,
              "%s %zuD: grad[%zu] of union particle %zu: %.17g, serial %.17g", method, dim, d, u, g[i * dim + d],
              grad[u * dim + d]);
      CHECK(fl[i] == flags[u], "flags of union particle %zu: 0x%x, serial 0x%x", u, fl[i], flags[u]);
      CHECK(c[i] == cond[u] || fabs(c[i] - cond[u]) <= 1e-13 * cond[u], "cond of union particle %zu: %g, serial %g",
            u, c[i], cond[u]);
    }
    /* Every particle is owned by exactly one rank. */
    unsigned long long owned = ifpm_mpi_approx_owned(a);
    MPI_Allreduce(MPI_IN_PLACE, &owned, 1, MPI_UNSIGNED_LONG_LONG, MPI_SUM, MPI_COMM_WORLD);
    CHECK(owned == n, "%llu particles owned, %zu in the union", owned, n);
    CHECK(ifpm_mpi_approx_local_size(a) == mine, "local size");
  }
  ifpm_mpi_approx_free(a);
  ifpm_approx_free(serial);
  ifpm_particles_free(p);
  ifpm_kernel_free(k);
  free(f), free(value), free(grad), free(cond), free(flags), free(v), free(g), free(c), free(fl);
}

static const char *methods[] = {"sph", "fpm", "ifpm"};
static const size_t grid_sides[] = {0, 200, 20, 8};
static const size_t random_sizes[] = {0, 150, 300, 400};

/* h of about 1.3 mean spacings: the cubic spline's support 2h holds a few neighbours. */
static double spacing(size_t dim, size_t n) { return pow(1.0 / (double)n, 1.0 / (double)dim); }

static void run_layouts(void) {
  char name[128];
  for (size_t dim = 1; dim <= 3; ++dim) {
    for (int mi = 0; mi < 3; ++mi) {
      const char *method = methods[mi];
      const size_t nr = random_sizes[dim];
      const double hr = 1.3 * spacing(dim, nr);
      Layout l;

      lcg_state = 17 + dim;
      l = random_points(dim, nr);
      split_randomly(&l);
      snprintf(name, sizeof name, "%s_%zud_random_split", method, dim);
      begin_case(name), compare(method, &l, hr), end_case(name);

      for (int r = 0; r < size; ++r) l.first[r] = 0, l.count[r] = 0;
      l.count[size - 1] = l.n;
      snprintf(name, sizeof name, "%s_%zud_all_on_last_rank", method, dim);
      begin_case(name), compare(method, &l, hr), end_case(name);

      split_evenly(&l);
      if (size > 1) {  /* rank 1 passes none: its share goes to rank 0 */
        l.count[0] += l.count[1];
        l.first[1] = l.first[0] + l.count[0];
        l.count[1] = 0;
      }
      snprintf(name, sizeof name, "%s_%zud_a_rank_with_none", method, dim);
      begin_case(name), compare(method, &l, hr), end_case(name);
      free(l.x);

      const size_t side = grid_sides[dim];
      const double hg = 1.3 / (double)side;
      l = grid(dim, side, 0);
      snprintf(name, sizeof name, "%s_%zud_grid", method, dim);
      begin_case(name), compare(method, &l, hg), end_case(name);
      free(l.x);

      l = grid(dim, side, 1);
      snprintf(name, sizeof name, "%s_%zud_grid_interleaved", method, dim);
      begin_case(name), compare(method, &l, hg), end_case(name);
      free(l.x);

      if (strcmp(method, "fpm") == 0) {
        /* h = 0.7 spacings: many supports too sparse, widened by FPM's repair up to 5.96x, some
           across rank boundaries: the halo must hold the widest support tried */
        lcg_state = 41 + dim;
        l = random_points(dim, nr);
        split_randomly(&l);
        snprintf(name, sizeof name, "%s_%zud_widened_supports", method, dim);
        begin_case(name), compare(method, &l, 0.7 * spacing(dim, nr));
        CHECK(serial_widened >= 10, "%zu particles widened, the case needs some", serial_widened);
        end_case(name);
        free(l.x);
      }

      if (strcmp(method, "fpm") == 0 && dim == 1) {
        /* One particle alone at 0 between a sparse cluster on its left ([-100, -10], spacing 1)
           and a dense one on its right (from 3, spacing 0.25), h = 0.5 (support 1): its
           support is retried until it reaches the right cluster, 3 to 4.8 away, far past half
           the widest retry (5.96); with 2 ranks the bisection puts it with the left cluster,
           so the wide halo around it must bring the right cluster's first particles. */
        l.dim = 1, l.n = 91 + 1 + 92;
        l.x = malloc(l.n * sizeof(double));
        for (size_t i = 0; i < 91; ++i) l.x[i] = -100.0 + (double)i;
        l.x[91] = 0;
        for (size_t j = 0; j < 92; ++j) l.x[92 + j] = 3.0 + 0.25 * (double)j;
        split_evenly(&l);
        snprintf(name, sizeof name, "%s_%zud_widest_retry_across_ranks", method, dim);
        begin_case(name), compare(method, &l, 0.5);
        CHECK(serial_widened >= 1, "%zu particles widened, the case needs the one at 0", serial_widened);
        end_case(name);
        free(l.x);
      }

      if (strcmp(method, "sph") != 0) {
        /* order 2: IFPM reads (dim+1)(dim+2)/2 nearest, FPM a second-order system, both through
           the halo */
        lcg_state = 61 + dim;
        l = random_points(dim, nr);
        split_randomly(&l);
        snprintf(name, sizeof name, "%s_%zud_order_2", method, dim);
        compare_order = 2;
        begin_case(name), compare(method, &l, 1.6 * spacing(dim, nr)), end_case(name);
        compare_order = 1;
        free(l.x);
      }

      if (strcmp(method, "ifpm") == 0 && dim == 1) {
        /* Order 2's nearest stencil passes or fails by its Hessian gain in units of the distance
           to the 4m-th (12th) nearest particle (src/approx/ifpm_reach.hpp): two rows of 8
           particles, spacing 1, 40 apart. Alone, each row's stencils pass; together, every
           particle's 12th nearest lies across the gap, its gain fails, and the least-squares
           repair reaches across. Split in two (or more), a halo that held only the m = 3 nearest
           would give each rank its own row and the unrepaired stencils. */
        l.dim = 1, l.n = 16;
        l.x = malloc(l.n * sizeof(double));
        for (size_t i = 0; i < 8; ++i) l.x[i] = (double)i, l.x[8 + i] = 47.0 + (double)i;
        split_evenly(&l);
        snprintf(name, sizeof name, "%s_%zud_order_2_reads_the_4m_nearest", method, dim);
        compare_order = 2;
        begin_case(name), compare(method, &l, 1.0);
        CHECK(serial_repaired == l.n, "%zu of %zu particles repaired, the case needs all", serial_repaired, l.n);
        end_case(name);
        compare_order = 1;
        free(l.x);
      }

      if (strcmp(method, "ifpm") != 0) {
        /* automatic supports: each particle's from its k-th nearest, on a cloud graded along x
           (4x denser at x = 0), so that the supports differ by rank; the halo must first hold
           the k nearest, then the largest support */
        lcg_state = 81 + dim;
        l = random_points(dim, nr);
        for (size_t i = 0; i < l.n; ++i) l.x[i * dim] *= l.x[i * dim];
        split_randomly(&l);
        snprintf(name, sizeof name, "%s_%zud_automatic_supports", method, dim);
        compare_support_neighbours = dim == 1 ? 4 : dim == 2 ? 10 : 24;
        begin_case(name), compare(method, &l, spacing(dim, nr)), end_case(name);
        compare_support_neighbours = 0;
        free(l.x);
      }

      lcg_state = 99 + dim;
      l = coincident(dim, nr / 2);
      snprintf(name, sizeof name, "%s_%zud_coincident_across_ranks", method, dim);
      begin_case(name), compare(method, &l, 1.3 * spacing(dim, nr / 2)), end_case(name);
      free(l.x);
    }
  }
}

/* Bad input on one rank is an error on every rank, with the same code and message. */
static void run_errors(void) {
  const size_t dim = 2, n = 64;
  const int last = size - 1;
  double x[2 * 64], f[64], v[64];
  lcg_state = 5;
  for (size_t i = 0; i < dim * n; ++i) x[i] = uniform();
  for (size_t i = 0; i < n; ++i) f[i] = x[2 * i];
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_wendland_c2, dim, 0.3);
  ifpm_mpi_approx *a = ifpm_mpi_approx_alloc(MPI_COMM_WORLD, ifpm_approx_fpm, dim, k);
  char expected[128];

  begin_case("errors_support_neighbours_beyond_the_union");
  CHECK(ifpm_mpi_approx_set_param(a, IFPM_PARAM_SUPPORT_NEIGHBOURS, (double)(n * size)) == IFPM_SUCCESS,
        "SUPPORT_NEIGHBOURS = %zu", n * size);
  CHECK(ifpm_mpi_approx_init(a, n, x, NULL) == IFPM_EINVAL, "init with k = all particles");
  snprintf(expected, sizeof expected, "SUPPORT_NEIGHBOURS = %zu needs more than %zu particles", n * size, n * size);
  CHECK(strstr(ifpm_mpi_last_error(), expected) != NULL, "message \"%s\"", ifpm_mpi_last_error());
  CHECK(ifpm_mpi_approx_set_param(a, IFPM_PARAM_SUPPORT_NEIGHBOURS, 0) == IFPM_SUCCESS, "SUPPORT_NEIGHBOURS = 0");
  end_case("errors_support_neighbours_beyond_the_union");

  begin_case("errors_apply_before_init");
  CHECK(ifpm_mpi_approx_apply(a, f, v, NULL) == IFPM_ESTATE, "apply before init");
  CHECK(ifpm_mpi_approx_diagnostics(a, NULL, NULL) == IFPM_ESTATE, "diagnostics before init");
  end_case("errors_apply_before_init");

  begin_case("errors_nan_position_on_last_rank");
  x[2 * 3 + 1] = rank == last ? NAN : x[2 * 3 + 1];
  int code = ifpm_mpi_approx_init(a, n, x, NULL);
  CHECK(code == IFPM_EDOM, "NaN on rank %d: code %d", last, code);
  snprintf(expected, sizeof expected, "rank %d: x[2*3+1] is NaN", last);
  CHECK(strstr(ifpm_mpi_last_error(), expected) != NULL, "message \"%s\", expected \"%s\"", ifpm_mpi_last_error(), expected);
  x[2 * 3 + 1] = 0.5;
  end_case("errors_nan_position_on_last_rank");

  begin_case("errors_no_particles_anywhere");
  CHECK(ifpm_mpi_approx_init(a, 0, NULL, NULL) == IFPM_EINVAL, "no particles: %s", ifpm_mpi_last_error());
  end_case("errors_no_particles_anywhere");

  begin_case("errors_bad_volume_and_null_x");
  double volumes[64];
  for (size_t i = 0; i < n; ++i) volumes[i] = 1;
  volumes[7] = rank == last ? -1 : 1;
  CHECK(ifpm_mpi_approx_init(a, n, x, volumes) == IFPM_EDOM, "negative volume");
  snprintf(expected, sizeof expected, "rank %d: volumes[7]", last);
  CHECK(strstr(ifpm_mpi_last_error(), expected) != NULL, "message \"%s\"", ifpm_mpi_last_error());
  CHECK(ifpm_mpi_approx_init(a, n, rank == 0 ? NULL : x, NULL) == IFPM_EINVAL, "NULL x on rank 0");
  CHECK(ifpm_mpi_approx_set_param(a, IFPM_PARAM_COND_MAX, rank == last ? 0.5 : 1e8) == IFPM_EINVAL,
        "COND_MAX 0.5 on one rank");
  end_case("errors_bad_volume_and_null_x");

  begin_case("errors_nan_field_keeps_outputs");
  CHECK(ifpm_mpi_approx_init(a, n, x, NULL) == IFPM_SUCCESS, "init: %s", ifpm_mpi_last_error());
  for (size_t i = 0; i < n; ++i) v[i] = -7;
  f[11] = rank == last ? INFINITY : f[11];
  CHECK(ifpm_mpi_approx_apply(a, f, v, NULL) == IFPM_EDOM, "Inf in f");
  snprintf(expected, sizeof expected, "rank %d: f[11] is Inf", last);
  CHECK(strstr(ifpm_mpi_last_error(), expected) != NULL, "message \"%s\"", ifpm_mpi_last_error());
  for (size_t i = 0; i < n; ++i) CHECK(v[i] == -7, "value[%zu] written on failure", i);
  f[11] = x[22];
  /* A failed init keeps the previous plan. */
  x[0] = rank == 0 ? INFINITY : x[0];
  CHECK(ifpm_mpi_approx_init(a, n, x, NULL) == IFPM_EDOM, "Inf position");
  x[0] = uniform();
  CHECK(ifpm_mpi_approx_apply(a, f, v, NULL) == IFPM_SUCCESS, "apply after a failed init");
  end_case("errors_nan_field_keeps_outputs");
  ifpm_mpi_approx_free(a);
  ifpm_kernel_free(k);

  /* Strict mode: IFPM on particles along a line in 2D cannot recover a gradient across it. */
  begin_case("errors_strict_names_lowest_degenerate_particle");
  double line[2 * 64];
  for (size_t i = 0; i < n; ++i) line[2 * i] = uniform(), line[2 * i + 1] = 0.25;
  /* Rank r holds the union's particles [r*n, (r+1)*n). */
  ifpm_particles *p = ifpm_particles_alloc(dim, n * size);
  double *all = malloc(n * size * dim * sizeof(double));
  for (int r = 0; r < size; ++r) memcpy(all + r * n * dim, line, n * dim * sizeof(double));
  for (size_t i = 0; i < n * size; ++i) all[2 * i] += 1e-3 * (double)(i / n);  /* ranks' copies apart */
  ifpm_particles_set_positions(p, all);
  ifpm_approx *serial = ifpm_approx_alloc(ifpm_approx_ifpm, dim, NULL);
  unsigned *flags = malloc(n * size * sizeof(unsigned));
  ifpm_approx_init(serial, p);
  ifpm_approx_diagnostics(serial, NULL, flags);
  size_t lowest = n * size;
  for (size_t i = 0; i < n * size && lowest == n * size; ++i)
    if (flags[i] & (IFPM_FLAG_ILL_CONDITIONED | IFPM_FLAG_REDUCED_ORDER | IFPM_FLAG_ISOLATED)) lowest = i;
  CHECK(lowest < n * size, "the line is degenerate");
  a = ifpm_mpi_approx_alloc(MPI_COMM_WORLD, ifpm_approx_ifpm, dim, NULL);
  CHECK(ifpm_mpi_approx_set_param(a, IFPM_PARAM_STRICT, 1) == IFPM_SUCCESS, "strict");
  CHECK(ifpm_mpi_approx_init(a, n, all + rank * n * dim, NULL) == IFPM_ESING, "strict init: %s", ifpm_mpi_last_error());
  snprintf(expected, sizeof expected, "particle %zu of rank %zu is degenerate", lowest % n, lowest / n);
  CHECK(strstr(ifpm_mpi_last_error(), expected) != NULL, "message \"%s\", expected \"%s\"", ifpm_mpi_last_error(), expected);
  ifpm_mpi_approx_free(a);
  ifpm_approx_free(serial);
  ifpm_particles_free(p);
  free(all), free(flags);
  end_case("errors_strict_names_lowest_degenerate_particle");
}

/* Re-inits of one approximator (each builds in the libifpm memory the plan before it left):
   the bits of a fresh approximator's, and a failure after every rank has built its libifpm plan
   (strict mode on collinear particles) keeps the plan in use, bit for bit. */
static void run_reinit(void) {
  begin_case("reinit_builds_again_and_a_late_failure_keeps_the_plan");
  const size_t dim = 2, n = 80;
  double x1[2 * 80], x2[2 * 80], line[2 * 80], f[80];
  double v1[80], g1[160], v2[80], g2[160], v[80], g[160], fresh_v[80], fresh_g[160];
  lcg_state = 17u + (unsigned)rank;
  for (size_t i = 0; i < n; ++i) {
    x1[2 * i] = (double)rank + uniform(), x1[2 * i + 1] = uniform();
    f[i] = sin(2 * x1[2 * i]) + x1[2 * i + 1];
  }
  const double spacing = 1.0 / sqrt((double)n);
  for (size_t e = 0; e < dim * n; ++e) x2[e] = x1[e] + 0.1 * spacing * (uniform() - 0.5);
  /* Every rank's particles on one line: IFPM's repair finds no full-rank set anywhere. */
  for (size_t i = 0; i < n; ++i) line[2 * i] = (double)rank + uniform(), line[2 * i + 1] = 0.5;

  ifpm_mpi_approx *a = ifpm_mpi_approx_alloc(MPI_COMM_WORLD, ifpm_approx_ifpm, dim, NULL);
  CHECK(ifpm_mpi_approx_init(a, n, x1, NULL) == IFPM_SUCCESS, "init on x1: %s", ifpm_mpi_last_error());
  CHECK(ifpm_mpi_approx_apply(a, f, v1, g1) == IFPM_SUCCESS, "apply on x1");
  CHECK(ifpm_mpi_approx_init(a, n, x2, NULL) == IFPM_SUCCESS, "init on x2: %s", ifpm_mpi_last_error());
  CHECK(ifpm_mpi_approx_apply(a, f, v2, g2) == IFPM_SUCCESS, "apply on x2");
  ifpm_mpi_approx *fresh = ifpm_mpi_approx_alloc(MPI_COMM_WORLD, ifpm_approx_ifpm, dim, NULL);
  CHECK(ifpm_mpi_approx_init(fresh, n, x2, NULL) == IFPM_SUCCESS, "fresh init on x2");
  CHECK(ifpm_mpi_approx_apply(fresh, f, fresh_v, fresh_g) == IFPM_SUCCESS, "fresh apply on x2");
  CHECK(memcmp(v2, fresh_v, sizeof v2) == 0 && memcmp(g2, fresh_g, sizeof g2) == 0,
        "re-init on x2 differs from a fresh approximator's init");
  CHECK(memcmp(v1, v2, sizeof v1) != 0, "the move changed nothing (the case tests nothing)");

  CHECK(ifpm_mpi_approx_set_param(a, IFPM_PARAM_STRICT, 1) == IFPM_SUCCESS, "strict");
  CHECK(ifpm_mpi_approx_init(a, n, line, NULL) == IFPM_ESING, "strict init on a line: %s", ifpm_mpi_last_error());
  CHECK(ifpm_mpi_approx_apply(a, f, v, g) == IFPM_SUCCESS, "apply after the failed init");
  CHECK(memcmp(v, v2, sizeof v) == 0 && memcmp(g, g2, sizeof g) == 0, "the failed init changed the plan in use");
  CHECK(ifpm_mpi_approx_set_param(a, IFPM_PARAM_STRICT, 0) == IFPM_SUCCESS, "strict off");
  CHECK(ifpm_mpi_approx_init(a, n, x1, NULL) == IFPM_SUCCESS, "init on x1 again");
  CHECK(ifpm_mpi_approx_apply(a, f, v, g) == IFPM_SUCCESS, "apply on x1 again");
  CHECK(memcmp(v, v1, sizeof v) == 0 && memcmp(g, g1, sizeof g) == 0, "x1 again differs from the first init");
  ifpm_mpi_approx_free(fresh);
  ifpm_mpi_approx_free(a);
  end_case("reinit_builds_again_and_a_late_failure_keeps_the_plan");
}

/* apply_many of k fields against k separate MPI applies (bit for bit) and against the serial
 * apply_many on the union (1e-13), for each method in 2D on a random split. */
static void compare_apply_many(const char *method, const Layout *l, double h, size_t k) {
  const size_t dim = l->dim, n = l->n, mine = l->count[rank], first = l->first[rank];
  const ifpm_approx_type *T = ifpm_approx_type_by_name(method);
  ifpm_kernel *kernel = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, dim, h);
  double *f = malloc(n * k * sizeof(double)), *value = malloc(n * k * sizeof(double));
  double *grad = malloc(n * k * dim * sizeof(double));
  for (size_t i = 0; i < n; ++i)
    for (size_t c = 0; c < k; ++c) f[i * k + c] = field(&l->x[i * dim], dim) * (double)(c + 1) + (double)c * l->x[i * dim];

  ifpm_approx *serial = ifpm_approx_alloc(T, dim, kernel);
  ifpm_particles *p = ifpm_particles_alloc(dim, n);
  ifpm_particles_set_positions(p, l->x);
  CHECK(ifpm_approx_init(serial, p) == IFPM_SUCCESS, "serial init: %s", ifpm_last_error());
  CHECK(ifpm_approx_apply_many(serial, k, f, value, grad) == IFPM_SUCCESS, "serial apply_many");
  const double value_scale = max_abs(value, n * k), grad_scale = max_abs(grad, n * k * dim);

  ifpm_mpi_approx *a = ifpm_mpi_approx_alloc(MPI_COMM_WORLD, T, dim, kernel);
  CHECK(ifpm_mpi_approx_init(a, mine, mine ? &l->x[first * dim] : NULL, NULL) == IFPM_SUCCESS, "init: %s",
        ifpm_mpi_last_error());
  double *v = malloc((mine * k + 1) * sizeof(double)), *g = malloc((mine * k * dim + 1) * sizeof(double));
  double *f1 = malloc((mine + 1) * sizeof(double)), *v1 = malloc((mine + 1) * sizeof(double));
  double *g1 = malloc((mine * dim + 1) * sizeof(double));
  CHECK(ifpm_mpi_approx_apply_many(a, k, mine ? &f[first * k] : NULL, v, g) == IFPM_SUCCESS, "apply_many: %s",
        ifpm_mpi_last_error());
  for (size_t i = 0; i < mine; ++i) {
    const size_t u = first + i;
    for (size_t c = 0; c < k; ++c) {
      CHECK(fabs(v[i * k + c] - value[u * k + c]) <= 1e-13 * value_scale,
            "%s: field %zu, value of union particle %zu: %.17g, serial %.17g", method, c, u, v[i * k + c],
            value[u * k + c]);
      for (size_t d = 0; d < dim; ++d)
        CHECK(fabs(g[(i * k + c) * dim + d] - grad[(u * k + c) * dim + d]) <= 1e-13 * grad_scale,
              "%s: field %zu, grad[%zu] of union particle %zu: %.17g, serial %.17g", method, c, d, u,
              g[(i * k + c) * dim + d], grad[(u * k + c) * dim + d]);
    }
  }
  for (size_t c = 0; c < k; ++c) {
    for (size_t i = 0; i < mine; ++i) f1[i] = f[(first + i) * k + c];
    CHECK(ifpm_mpi_approx_apply(a, f1, v1, g1) == IFPM_SUCCESS, "apply of field %zu", c);
    for (size_t i = 0; i < mine; ++i) {
      CHECK(v1[i] == v[i * k + c], "%s: field %zu, particle %zu: apply %.17g, apply_many %.17g", method, c, i, v1[i],
            v[i * k + c]);
      for (size_t d = 0; d < dim; ++d)
        CHECK(g1[i * dim + d] == g[(i * k + c) * dim + d], "%s: field %zu, particle %zu: grad[%zu] differs", method,
              c, i, d);
    }
  }
  /* value or grad alone gives the same numbers */
  double *v_only = malloc((mine * k + 1) * sizeof(double));
  CHECK(ifpm_mpi_approx_apply_many(a, k, mine ? &f[first * k] : NULL, v_only, NULL) == IFPM_SUCCESS,
        "apply_many, value only");
  for (size_t i = 0; i < mine * k; ++i) CHECK(v_only[i] == v[i], "value-only apply_many differs at %zu", i);
  ifpm_mpi_approx_free(a);
  ifpm_approx_free(serial);
  ifpm_particles_free(p);
  ifpm_kernel_free(kernel);
  free(f), free(value), free(grad), free(v), free(g), free(f1), free(v1), free(g1), free(v_only);
}

/* The traffic queries: every ghost received is a halo item sent by its owner, and with all the
 * particles passed on the last rank apply's bytes follow from the owned and halo counts. */
static void check_traffic(void) {
  const size_t dim = 2, n = 400;
  lcg_state = 123;
  Layout l = random_points(dim, n);
  for (int r = 0; r < size; ++r) l.first[r] = 0, l.count[r] = 0;
  l.count[size - 1] = n;
  ifpm_kernel *kernel = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, dim, 1.2 * spacing(dim, n));
  ifpm_mpi_approx *a = ifpm_mpi_approx_alloc(MPI_COMM_WORLD, ifpm_approx_fpm, dim, kernel);
  CHECK(ifpm_mpi_approx_halo_size(a) == 0 && ifpm_mpi_approx_apply_bytes(a, 1) == 0, "before init");
  CHECK(ifpm_mpi_approx_halo_size(NULL) == 0 && ifpm_mpi_approx_apply_bytes(NULL, 1) == 0, "NULL");
  const size_t mine = l.count[rank];
  CHECK(ifpm_mpi_approx_init(a, mine, mine ? l.x : NULL, NULL) == IFPM_SUCCESS, "init: %s", ifpm_mpi_last_error());
  unsigned long long counts[2] = {ifpm_mpi_approx_halo_size(a), ifpm_mpi_approx_ghosts(a)};
  MPI_Allreduce(MPI_IN_PLACE, counts, 2, MPI_UNSIGNED_LONG_LONG, MPI_SUM, MPI_COMM_WORLD);
  CHECK(counts[0] == counts[1], "%llu halo items sent, %llu ghosts received", counts[0], counts[1]);
  CHECK(size == 1 || counts[1] > 0, "ranks that share a border have ghosts");
  const size_t owned = ifpm_mpi_approx_owned(a), halo = ifpm_mpi_approx_halo_size(a);
  /* The last rank sends f for the particles others own; the others send back dim + 1 values. */
  const size_t expected = rank == size - 1 ? 8 * (n - owned + halo) : 8 * (halo + (dim + 1) * owned);
  CHECK(ifpm_mpi_approx_apply_bytes(a, 1) == expected, "apply bytes %zu, expected %zu", ifpm_mpi_approx_apply_bytes(a, 1),
        expected);
  CHECK(ifpm_mpi_approx_apply_bytes(a, 3) == 3 * expected, "apply_many bytes of 3 fields");
  CHECK(size > 1 || (halo == 0 && expected == 0), "one rank exchanges nothing");
  ifpm_mpi_approx_free(a);
  ifpm_kernel_free(kernel);
  free(l.x);
}

static void run_apply_many(void) {
  char name[128];
  const size_t dim = 2, n = 300;
  for (int mi = 0; mi < 3; ++mi) {
    lcg_state = 211;
    Layout l = random_points(dim, n);
    split_randomly(&l);
    snprintf(name, sizeof name, "apply_many_%s_2d_random_split", methods[mi]);
    begin_case(name), compare_apply_many(methods[mi], &l, 1.3 * spacing(dim, n), 3), end_case(name);
    free(l.x);
  }
  begin_case("apply_many_k_1_and_grid_3d");
  Layout l = grid(3, 8, 1);
  compare_apply_many("ifpm", &l, 1.3 / 8, 1);
  compare_apply_many("fpm", &l, 1.3 / 8, 5);
  free(l.x);
  end_case("apply_many_k_1_and_grid_3d");

  begin_case("apply_many_errors");
  const size_t k = 3, m = 40;
  double x[2 * 40], f[3 * 40], v[3 * 40], g[3 * 40 * 2];
  char expected[160];
  lcg_state = 31 + (unsigned long long)rank;
  for (size_t i = 0; i < dim * m; ++i) x[i] = uniform();
  for (size_t i = 0; i < k * m; ++i) f[i] = (double)i;
  ifpm_kernel *kernel = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, dim, 0.3);
  ifpm_mpi_approx *a = ifpm_mpi_approx_alloc(MPI_COMM_WORLD, ifpm_approx_fpm, dim, kernel);
  CHECK(ifpm_mpi_approx_apply_many(a, k, f, v, g) == IFPM_ESTATE, "apply_many before init");
  CHECK(ifpm_mpi_approx_apply_many(NULL, k, f, v, g) == IFPM_EINVAL, "NULL a");
  CHECK(ifpm_mpi_approx_init(a, m, x, NULL) == IFPM_SUCCESS, "init: %s", ifpm_mpi_last_error());
  for (size_t i = 0; i < k * m; ++i) v[i] = -7;
  for (size_t i = 0; i < k * m * dim; ++i) g[i] = -7;
  CHECK(ifpm_mpi_approx_apply_many(a, 0, f, v, g) == IFPM_EINVAL, "k = 0");
  CHECK(strstr(ifpm_mpi_last_error(), "k is 0") != NULL, "message \"%s\"", ifpm_mpi_last_error());
  CHECK(ifpm_mpi_approx_apply_many(a, (size_t)-1, f, v, g) == IFPM_EINVAL, "k = SIZE_MAX");
  CHECK(strstr(ifpm_mpi_last_error(), "exceed an MPI message") != NULL, "message \"%s\"", ifpm_mpi_last_error());
  CHECK(ifpm_mpi_approx_apply_many(a, rank == size - 1 ? 2 : 3, f, v, g) == (size > 1 ? IFPM_EINVAL : IFPM_SUCCESS),
        "k = 2 on the last rank: %s", ifpm_mpi_last_error());
  for (size_t i = 0; i < k * m; ++i) v[i] = -7;
  for (size_t i = 0; i < k * m * dim; ++i) g[i] = -7;
  CHECK(ifpm_mpi_approx_apply_many(a, k, rank == 0 ? NULL : f, v, g) == IFPM_EINVAL, "NULL f on rank 0");
  /* NaN in field 2 of particle 5 on the last rank: every rank fails, nothing is written. */
  f[5 * k + 2] = rank == size - 1 ? NAN : f[5 * k + 2];
  CHECK(ifpm_mpi_approx_apply_many(a, k, f, v, g) == IFPM_EDOM, "NaN in one field");
  snprintf(expected, sizeof expected, "ifpm_mpi_approx_apply_many: rank %d: f[17] is NaN", size - 1);
  CHECK(strcmp(ifpm_mpi_last_error(), expected) == 0, "message \"%s\", expected \"%s\"", ifpm_mpi_last_error(),
        expected);
  for (size_t i = 0; i < k * m; ++i) CHECK(v[i] == -7, "value[%zu] written on failure", i);
  for (size_t i = 0; i < k * m * dim; ++i) CHECK(g[i] == -7, "grad[%zu] written on failure", i);
  f[5 * k + 2] = 17;
  CHECK(ifpm_mpi_approx_apply_many(a, k, f, v, g) == IFPM_SUCCESS, "apply_many after a failure: %s",
        ifpm_mpi_last_error());
  ifpm_mpi_approx_free(a);
  ifpm_kernel_free(kernel);
  end_case("apply_many_errors");

  begin_case("halo_size_and_apply_bytes");
  check_traffic();
  end_case("halo_size_and_apply_bytes");
}

/* The entry points of the bindings: a sub-communicator (even and odd ranks) by its Fortran
 * handle gives the answer of the same communicator passed as MPI_Comm; ifpm_mpi_approx_agree
 * spreads one rank's verdict; ifpm_mpi_last_errno keeps the code. */
static void run_binding_entry_points(void) {
  const size_t dim = 2, n = 50;
  double x[2 * 50], f[50], value_c[50], grad_c[2 * 50], value_f[50], grad_f[2 * 50];
  char expected[160];
  begin_case("bindings_fortran_handle_agree_errno");
  MPI_Comm half;
  MPI_Comm_split(MPI_COMM_WORLD, rank % 2, rank, &half);
  int half_rank, half_size;
  MPI_Comm_rank(half, &half_rank);
  MPI_Comm_size(half, &half_size);
  lcg_state = 77 + (unsigned long long)rank; /* each rank its own particles */
  for (size_t i = 0; i < dim * n; ++i) x[i] = uniform();
  for (size_t i = 0; i < n; ++i) f[i] = field(&x[2 * i], dim);
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, dim, 0.2);
  ifpm_mpi_approx *by_c = ifpm_mpi_approx_alloc(half, ifpm_approx_fpm, dim, k);
  ifpm_mpi_approx *by_f = ifpm_mpi_approx_alloc_fcomm(MPI_Comm_c2f(half), ifpm_approx_fpm, dim, k);
  CHECK(by_c && by_f, "alloc: %s", ifpm_mpi_last_error());
  CHECK(ifpm_mpi_approx_dim(by_f) == dim && ifpm_mpi_approx_dim(NULL) == 0, "ifpm_mpi_approx_dim");
  CHECK(ifpm_mpi_approx_init(by_c, n, x, NULL) == IFPM_SUCCESS, "init: %s", ifpm_mpi_last_error());
  CHECK(ifpm_mpi_approx_init(by_f, n, x, NULL) == IFPM_SUCCESS, "init: %s", ifpm_mpi_last_error());
  CHECK(ifpm_mpi_approx_apply(by_c, f, value_c, grad_c) == IFPM_SUCCESS, "apply: %s", ifpm_mpi_last_error());
  CHECK(ifpm_mpi_approx_apply(by_f, f, value_f, grad_f) == IFPM_SUCCESS, "apply: %s", ifpm_mpi_last_error());
  for (size_t i = 0; i < n; ++i)
    CHECK(
        value_f[i] == value_c[i] && grad_f[2 * i] == grad_c[2 * i] && grad_f[2 * i + 1] == grad_c[2 * i + 1],
        "particle %zu: the Fortran handle's answer differs", i);
  unsigned long owned = ifpm_mpi_approx_owned(by_f), owned_in_half = 0;
  MPI_Allreduce(&owned, &owned_in_half, 1, MPI_UNSIGNED_LONG, MPI_SUM, half);
  CHECK(owned_in_half == n * (size_t)half_size, "the half owns %lu particles", owned_in_half);

  CHECK(ifpm_mpi_approx_agree(by_f, IFPM_SUCCESS, "caller_check", NULL) == IFPM_SUCCESS, "all passed");
  int code = ifpm_mpi_approx_agree(by_f, half_rank == half_size - 1 ? IFPM_EBADLEN : IFPM_SUCCESS,
                                   "caller_check", half_rank == half_size - 1 ? "n is 3, must be 4" : NULL);
  snprintf(expected, sizeof expected, "caller_check: rank %d: n is 3, must be 4", half_size - 1);
  CHECK(code == IFPM_EBADLEN && ifpm_mpi_last_errno() == IFPM_EBADLEN, "agree: code %d", code);
  CHECK(strcmp(ifpm_mpi_last_error(), expected) == 0, "message \"%s\", expected \"%s\"",
        ifpm_mpi_last_error(), expected);
  code = ifpm_mpi_approx_agree(by_f, half_rank == 0 ? IFPM_EDOM : IFPM_SUCCESS, NULL, NULL);
  snprintf(expected, sizeof expected, "ifpm_mpi_approx_agree: rank 0: %s", ifpm_strerror(IFPM_EDOM));
  CHECK(code == IFPM_EDOM && strcmp(ifpm_mpi_last_error(), expected) == 0,
        "agree without where and reason: %d \"%s\"", code, ifpm_mpi_last_error());
  CHECK(ifpm_mpi_approx_agree(NULL, IFPM_SUCCESS, "caller_check", NULL) == IFPM_EINVAL, "agree over NULL");

  CHECK(!ifpm_mpi_approx_alloc_fcomm(-5, ifpm_approx_ifpm, dim, NULL) &&
            ifpm_mpi_last_errno() == IFPM_EINVAL &&
            strstr(ifpm_mpi_last_error(), "comm -5 is not a Fortran communicator handle"),
        "handle -5: \"%s\"", ifpm_mpi_last_error());
  CHECK(!ifpm_mpi_approx_alloc_fcomm(MPI_Comm_c2f(MPI_COMM_NULL), ifpm_approx_ifpm, dim, NULL) &&
            strstr(ifpm_mpi_last_error(), "MPI_COMM_NULL"),
        "MPI_COMM_NULL's handle: \"%s\"", ifpm_mpi_last_error());
  CHECK(!ifpm_mpi_approx_alloc_fcomm(MPI_Comm_c2f(half), NULL, dim, NULL) &&
            ifpm_mpi_last_errno() == IFPM_EINVAL,
        "NULL type: code %d", ifpm_mpi_last_errno());
  ifpm_mpi_approx_free(by_c);
  ifpm_mpi_approx_free(by_f);
  ifpm_kernel_free(k);
  MPI_Comm_free(&half);
  end_case("bindings_fortran_handle_agree_errno");
}

int main(int argc, char **argv) {
  MPI_Init(&argc, &argv);
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  if (size > 64) {
    if (rank == 0) fprintf(stderr, "test_mpi: at most 64 ranks\n");
    MPI_Abort(MPI_COMM_WORLD, 2);
  }
  /* layouts, FPM's widened supports (and the widest retry across ranks), order 2 (and its reach across ranks),
     automatic supports, errors,
     re-init, apply_many and the traffic
     queries, the bindings' entry points */
  const int planned = 3 * 3 * 6 + 3 + 1 + 1 + 6 + 6 + 7 + 1 + 6 + 1;
  if (rank == 0) printf("[==========] Running %d test(s).\n", planned);
  run_layouts();
  run_errors();
  run_reinit();
  run_apply_many();
  run_binding_entry_points();
  if (rank == 0) printf("[==========] %d test(s) run.\n", cases_run);
  MPI_Finalize();
  return cases_failed > 0 || cases_run != planned;
}
