/* Scenes over MPI (ifpm_mpi_scene_distribute) against the same scene on one process: the
 * example scenes, shortened, and variants that take the other code paths (SPH's Brookshaw and
 * IFPM's positive Laplacians, div_grad, the gradient's plan shared with the Laplacian, no
 * boundary). Every rank runs the serial scene itself and the distributed one, and checks the
 * step count, dt, the errors and the whole field to 1e-12 relative, and the bytes received per
 * step against what the blocks give; then that only rank 0 writes files, and that failures
 * (a file rank 0 cannot write, a NULL scene on one rank) come back alike on every rank. A flow
 * (Taylor–Green) runs whole on every rank and gives the serial velocities and densities.
 * argv[1]: the directory of the example scenes; argv[2]: a scratch directory. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <ifpm/ifpm.h>
#include <ifpm/ifpm_mpi.h>
#include <sys/stat.h>

#include "mpi_cases.h"

enum { MAX_SETS = 8 };
/* What the step's gathers carry per rhs: the pair-form Laplacian's rows (one value per free
 * particle), the gradient's (dim per particle), or not checked. */
enum bytes_kind { BYTES_LAPLACIAN, BYTES_GRADIENT, BYTES_UNCHECKED };

typedef struct {
  const char *name, *file;
  const char *keys[MAX_SETS], *values[MAX_SETS];
  enum bytes_kind bytes;
} Case;

typedef struct {
  size_t n, dim, steps, band, rhs, setup_bytes, step_bytes;
  double dt, l2, linf, boundary_linf;
  double *u;
} Result;

static const char *scenes_dir, *scratch_dir;

static ifpm_scene *load(const Case *c, const char *csv) {
  char path[1024];
  snprintf(path, sizeof path, "%s/%s", scenes_dir, c->file);
  ifpm_scene *s = ifpm_scene_load_file(path);
  CHECK(s != NULL, "%s: %s", path, ifpm_last_error());
  if (!s) return NULL;
  const char *keys[MAX_SETS + 2] = {"output.vtk", "output.csv"}, *values[MAX_SETS + 2] = {"", csv ? csv : ""};
  size_t count = 2;
  for (size_t k = 0; k < MAX_SETS && c->keys[k]; ++k, ++count)
    keys[count] = c->keys[k], values[count] = c->values[k];
  const int status = ifpm_scene_set_many(s, count, keys, values);
  CHECK(status == IFPM_SUCCESS, "%s: %s", c->name, ifpm_last_error());
  return s;
}

static int run(const Case *c, int distribute, Result *r) {
  memset(r, 0, sizeof *r);
  ifpm_scene *s = load(c, NULL);
  if (!s) return 0;
  int status = distribute ? ifpm_mpi_scene_distribute(s, MPI_COMM_WORLD) : IFPM_SUCCESS;
  CHECK(status == IFPM_SUCCESS, "%s: distribute: %s", c->name, ifpm_mpi_last_error());
  if (status == IFPM_SUCCESS) status = ifpm_scene_run(s, NULL, NULL);
  CHECK(status == IFPM_SUCCESS, "%s: run: %s", c->name, ifpm_last_error());
  if (status == IFPM_SUCCESS) {
    r->n = ifpm_scene_size(s), r->dim = ifpm_scene_dim(s), r->steps = ifpm_scene_steps_taken(s);
    r->dt = ifpm_scene_dt(s);
    ifpm_scene_errors(s, &r->l2, &r->linf, &r->boundary_linf);
    r->u = malloc(r->n * sizeof *r->u);
    unsigned *regions = malloc(r->n * sizeof *regions);
    ifpm_scene_get_field(s, r->u);
    ifpm_scene_get_regions(s, regions);
    for (size_t i = 0; i < r->n; ++i) r->band += regions[i] == IFPM_SCENE_REGION_BOUNDARY;
    free(regions);
    if (!ifpm_scene_has_effect(s, IFPM_SCENE_BOUNDARY)) r->band = 0;
    ifpm_scene_counts counts;
    ifpm_scene_operation_counts(s, &counts);
    r->rhs = counts.rhs_evaluations;
    ifpm_scene_exchanged_bytes(s, &r->setup_bytes, &r->step_bytes);
  }
  ifpm_scene_free(s);
  return status == IFPM_SUCCESS;
}

static int close_to(double a, double b) {
  return fabs(a - b) <= 1e-12 * fmax(fabs(a), fabs(b));
}

/* Rows [rows r / P, rows (r+1) / P) are this rank's: it receives the others'. */
static size_t others_rows(size_t rows) {
  return rows - (rows * (size_t)(rank + 1) / (size_t)size - rows * (size_t)rank / (size_t)size);
}

static void test_same_as_one_process(const Case *c) {
  begin_case(c->name);
  Result serial, distributed;
  if (run(c, 0, &serial) && run(c, 1, &distributed)) {
    CHECK(serial.steps == distributed.steps, "steps %zu, distributed %zu", serial.steps, distributed.steps);
    CHECK(serial.dt == distributed.dt, "dt %.17g, distributed %.17g", serial.dt, distributed.dt);
    CHECK(close_to(serial.l2, distributed.l2), "l2 %.17g, distributed %.17g", serial.l2, distributed.l2);
    CHECK(close_to(serial.linf, distributed.linf), "linf %.17g, distributed %.17g", serial.linf,
          distributed.linf);
    CHECK(close_to(serial.boundary_linf, distributed.boundary_linf), "boundary linf %.17g, distributed %.17g",
          serial.boundary_linf, distributed.boundary_linf);
    double largest = 0, difference = 0;
    for (size_t i = 0; i < serial.n; ++i) {
      largest = fmax(largest, fabs(serial.u[i]));
      difference = fmax(difference, fabs(serial.u[i] - distributed.u[i]));
    }
    CHECK(difference <= 1e-12 * largest, "field differs by %.3g (max |u| %.3g)", difference, largest);
    CHECK(serial.step_bytes == 0, "one process received %zu bytes", serial.step_bytes);
    size_t expected = 0;
    if (c->bytes == BYTES_LAPLACIAN)
      expected = distributed.rhs * 8 * others_rows(distributed.n - distributed.band);
    if (c->bytes == BYTES_GRADIENT)
      expected = distributed.rhs * 8 * distributed.dim * others_rows(distributed.n);
    if (c->bytes != BYTES_UNCHECKED)
      CHECK(distributed.step_bytes == expected, "received %zu bytes in %zu rhs, expected %zu",
            distributed.step_bytes, distributed.rhs, expected);
    if (c->bytes == BYTES_LAPLACIAN) /* the diagonal and the flags of the others' rows */
      CHECK(distributed.setup_bytes == 16 * others_rows(distributed.n - distributed.band),
            "set-up received %zu bytes", distributed.setup_bytes);
    if (rank == 0)
      printf(
          "  %s: %zu steps, l2 %.6e (serial %.6e), field within %.2g, rank 0 received %zu bytes per step\n",
          c->name, distributed.steps, distributed.l2, serial.l2,
          largest > 0 ? difference / largest : difference,
          distributed.steps ? distributed.step_bytes / distributed.steps : 0);
  }
  free(serial.u);
  free(distributed.u);
  end_case(c->name);
}

static int file_exists(const char *path) {
  struct stat st;
  return stat(path, &st) == 0;
}

static void test_rank0_writes_alone(void) {
  begin_case("rank0_writes_alone");
  /* Each rank names its own file (the output takes no part in the computation): only rank 0's appears. */
  char csv[1024], other[1024];
  snprintf(csv, sizeof csv, "%s/np%d_rank%d.csv", scratch_dir, size, rank);
  remove(csv);
  MPI_Barrier(MPI_COMM_WORLD);
  const Case c = {"heat2d", "heat2d.ini", {"time.t_end"}, {"0.002"}, BYTES_UNCHECKED};
  ifpm_scene *s = load(&c, csv);
  int status = s ? ifpm_mpi_scene_distribute(s, MPI_COMM_WORLD) : IFPM_EINVAL;
  if (status == IFPM_SUCCESS) status = ifpm_scene_run(s, NULL, NULL);
  CHECK(status == IFPM_SUCCESS, "run: %s", ifpm_last_error());
  ifpm_scene_free(s);
  MPI_Barrier(MPI_COMM_WORLD);
  if (rank == 0)
    for (int r = 0; r < size; ++r) {
      snprintf(other, sizeof other, "%s/np%d_rank%d.csv", scratch_dir, size, r);
      CHECK(file_exists(other) == (r == 0), "%s %s", other,
            file_exists(other) ? "was written" : "is missing");
    }
  end_case("rank0_writes_alone");
}

/* Every rank's message equals rank 0's. */
static int same_message_everywhere(const char *message) {
  char mine[1024] = "", first[1024] = "";
  snprintf(mine, sizeof mine, "%s", message);
  memcpy(first, mine, sizeof first);
  MPI_Bcast(first, sizeof first, MPI_CHAR, 0, MPI_COMM_WORLD);
  int same = strcmp(first, mine) == 0;
  MPI_Allreduce(MPI_IN_PLACE, &same, 1, MPI_INT, MPI_LAND, MPI_COMM_WORLD);
  return same;
}

static void test_failures_agree(void) {
  begin_case("failures_agree");
  /* rank 0 alone writes, and cannot: every rank fails with its message, none waits for it */
  const Case c = {"heat2d", "heat2d.ini", {"time.t_end"}, {"0.002"}, BYTES_UNCHECKED};
  ifpm_scene *s = load(&c, "/proc/ifpm-no-such-directory/heat.csv");
  int status = s ? ifpm_mpi_scene_distribute(s, MPI_COMM_WORLD) : IFPM_EINVAL;
  CHECK(status == IFPM_SUCCESS, "distribute: %s", ifpm_mpi_last_error());
  status = ifpm_scene_run(s, NULL, NULL);
  CHECK(status == IFPM_EINVAL, "run gave %d (%s), expected IFPM_EINVAL", status, ifpm_last_error());
  CHECK(strstr(ifpm_last_error(), "/proc/ifpm-no-such-directory") != NULL, "message: %s", ifpm_last_error());
  CHECK(same_message_everywhere(ifpm_last_error()), "rank %d's message differs: %s", rank, ifpm_last_error());
  CHECK(ifpm_scene_steps_taken(s) == 0, "%zu steps taken after the first output failed",
        ifpm_scene_steps_taken(s));
  ifpm_scene_free(s);

  /* a NULL scene on the last rank: every rank refuses, naming it */
  s = load(&c, NULL);
  status = ifpm_mpi_scene_distribute(rank == size - 1 ? NULL : s, MPI_COMM_WORLD);
  CHECK(status == IFPM_EINVAL, "distribute with a NULL scene gave %d", status);
  char expected[64];
  snprintf(expected, sizeof expected, "rank %d: the scene is NULL", size - 1);
  CHECK(strstr(ifpm_mpi_last_error(), expected) != NULL, "message: %s", ifpm_mpi_last_error());
  CHECK(same_message_everywhere(ifpm_mpi_last_error()), "rank %d's message differs", rank);
  /* after the start: refused everywhere */
  CHECK(ifpm_scene_start(s) == IFPM_SUCCESS, "start: %s", ifpm_last_error());
  status = ifpm_mpi_scene_distribute(s, MPI_COMM_WORLD);
  CHECK(status == IFPM_ESTATE, "distribute after the start gave %d", status);
  ifpm_scene_free(s);
  end_case("failures_agree");
}

/* A flow runs whole on every process: the distributed run is the serial one, bit for bit. */
static void test_flow_same_as_one_process(void) {
  begin_case("taylor_green_fpm");
  const Case c = {"taylor_green_fpm", "taylor_green.ini", {"particles.n", "time.t_end"}, {"12 12", "0.02"},
                  BYTES_UNCHECKED};
  double *v[2] = {NULL, NULL}, *rho[2] = {NULL, NULL};
  size_t n = 0, steps[2] = {0, 0};
  for (int distribute = 0; distribute < 2; ++distribute) {
    ifpm_scene *s = load(&c, NULL);
    if (!s) break;
    int status = distribute ? ifpm_mpi_scene_distribute(s, MPI_COMM_WORLD) : IFPM_SUCCESS;
    if (status == IFPM_SUCCESS) status = ifpm_scene_run(s, NULL, NULL);
    CHECK(status == IFPM_SUCCESS, "taylor_green: %s", ifpm_last_error());
    if (status == IFPM_SUCCESS) {
      n = ifpm_scene_size(s), steps[distribute] = ifpm_scene_steps_taken(s);
      v[distribute] = malloc(2 * n * sizeof(double)), rho[distribute] = malloc(n * sizeof(double));
      ifpm_scene_get_velocity(s, v[distribute]);
      ifpm_scene_get_density(s, rho[distribute]);
    }
    ifpm_scene_free(s);
  }
  if (v[0] && v[1]) {
    CHECK(steps[0] == steps[1] && steps[0] > 0, "steps %zu, distributed %zu", steps[0], steps[1]);
    CHECK(memcmp(v[0], v[1], 2 * n * sizeof(double)) == 0, "the velocities differ");
    CHECK(memcmp(rho[0], rho[1], n * sizeof(double)) == 0, "the densities differ");
  }
  for (int k = 0; k < 2; ++k) free(v[k]), free(rho[k]);
  end_case("taylor_green_fpm");
}

int main(int argc, char **argv) {
  MPI_Init(&argc, &argv);
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  if (argc != 3) {
    if (rank == 0) fprintf(stderr, "usage: test_mpi_scene SCENES_DIR SCRATCH_DIR\n");
    MPI_Finalize();
    return 2;
  }
  scenes_dir = argv[1], scratch_dir = argv[2];
  if (rank == 0) mkdir(scratch_dir, 0777);
  MPI_Barrier(MPI_COMM_WORLD);
  const Case cases[] = {
      {"heat2d_fpm", "heat2d.ini", {"time.t_end"}, {"0.0125"}, BYTES_LAPLACIAN},
      {"heat2d_sph_brookshaw",
       "heat2d.ini",
       {"time.t_end", "scene.method"},
       {"0.0125", "sph"},
       BYTES_LAPLACIAN},
      {"heat2d_ifpm", "heat2d.ini", {"time.t_end", "scene.method"}, {"0.0125", "ifpm"}, BYTES_LAPLACIAN},
      {"heat2d_fpm_div_grad",
       "heat2d.ini",
       {"time.t_end", "scene.laplacian"},
       {"0.005", "div_grad"},
       BYTES_UNCHECKED},
      {"heat2d_random_fpm", "heat2d_random.ini", {"time.t_end"}, {"0.0125"}, BYTES_LAPLACIAN},
      {"heat2d_random_ifpm",
       "heat2d_random.ini",
       {"time.t_end", "scene.method"},
       {"0.0125", "ifpm"},
       BYTES_LAPLACIAN},
      {"advection1d_fpm", "advection1d.ini", {"time.t_end"}, {"1"}, BYTES_GRADIENT},
      {"advection1d_ifpm", "advection1d.ini", {"time.t_end", "scene.method"}, {"1", "ifpm"}, BYTES_GRADIENT},
      {"reaction_diffusion2d_fpm", "reaction_diffusion2d.ini", {"time.t_end"}, {"0.125"}, BYTES_LAPLACIAN},
      /* no boundary: the gradient's plan serves the Laplacian too */
      {"advection_diffusion2d_ifpm_no_boundary",
       "heat2d.ini",
       {"time.t_end", "scene.method", "boundary.dirichlet", "effects.advection", "output.exact"},
       {"0.005", "ifpm", "", "0.5 0.25", ""},
       BYTES_UNCHECKED},
  };
  for (size_t k = 0; k < sizeof cases / sizeof cases[0]; ++k) test_same_as_one_process(&cases[k]);
  test_flow_same_as_one_process();
  test_rank0_writes_alone();
  test_failures_agree();
  if (rank == 0) printf("%d of %d cases failed on %d ranks\n", cases_failed, cases_run, size);
  MPI_Finalize();
  return cases_failed ? 1 : 0;
}
