/* ifpm-scene: run a scene file (see doc/scenes.md).
 *
 *   ifpm-scene FILE [--set key=value]... [--quiet]
 *   ifpm-scene FILE --compare [--set key=value]...
 *
 * Runs the scene to t_end, writing the files its [output] section names, with a progress bar
 * on stderr when stderr is a terminal and a summary on stdout at the end. --compare runs it
 * once per method (sph, fpm, ifpm) without writing files and prints their errors side by side.
 * Ctrl-C (SIGINT) stops a run after the current step, with that step's output written and
 * the summary printed.
 * Built with MPI (libifpm_mpi), `mpirun -np P ifpm-scene FILE` runs the scene's derivatives
 * distributed over the P ranks (ifpm_mpi_scene_distribute(), doc/distributed.md): rank 0
 * alone writes the files, the progress bar, the summary (with the bytes exchanged per step)
 * and the messages; every rank exits with the same status.
 * Exit status: 0 success, 1 the scene failed, 2 bad command line, 130 interrupted. */
#define _POSIX_C_SOURCE 200809L

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <ifpm/ifpm_errno.h>
#include <ifpm/ifpm_scene.h>
#include <ifpm/ifpm_version.h>
#include <signal.h>
#ifdef IFPM_SCENE_MPI
#include <ifpm/ifpm_mpi.h>
#endif

/* This process's rank and the processes that run the scene (0 and 1 without MPI). */
static int world_rank = 0, world_size = 1;

#ifdef IFPM_SCENE_MPI
/* Whether an MPI launcher started this process (OpenMPI's mpirun, PMIx, or MPICH's Hydra set
   these). Started on its own, the command stays serial and does not initialise MPI: a
   singleton MPI_Init costs about 0.3 s and leaves OpenMPI's runtime memory to the exit. */
static int launched_by_mpi(void) {
  return getenv("OMPI_COMM_WORLD_SIZE") != NULL || getenv("PMIX_RANK") != NULL || getenv("PMI_RANK") != NULL;
}
#endif

enum { MAX_SETS = 64, KEY_SIZE = 128 };

struct options {
  const char *file;
  size_t set_count;
  char set_keys[MAX_SETS][KEY_SIZE];
  const char *set_values[MAX_SETS];
  int compare;
  int quiet;
};

static void usage(FILE *out) {
  fprintf(out,
          "usage: ifpm-scene FILE [--set section.key=value]... [--quiet]\n"
          "       ifpm-scene FILE --compare [--set section.key=value]...\n"
          "\n"
          "Runs a scene file (doc/scenes.md): only the effects in its [effects] section are simulated.\n"
          "  --set key=value  override a key before the run, e.g. --set scene.method=sph\n"
          "                   (an empty value removes an optional key, e.g. --set effects.reaction=)\n"
          "  --compare        run once per method (sph, fpm, ifpm), write no files, print the errors\n"
          "                   against [output] exact side by side\n"
          "  --quiet          no progress bar and no summary\n"
          "  --help           this text;  --version  the library version\n");
}

/* Returns 0, or 2 after printing why the command line is wrong. */
static int parse_arguments(int argc, char **argv, struct options *options) {
  memset(options, 0, sizeof *options);
  for (int a = 1; a < argc; ++a) {
    const char *arg = argv[a];
    if (strcmp(arg, "--help") == 0 || strcmp(arg, "-h") == 0) {
      usage(stdout);
      exit(0);
    } else if (strcmp(arg, "--version") == 0) {
      printf("ifpm-scene (libifpm %s)\n", ifpm_version());
      exit(0);
    } else if (strcmp(arg, "--compare") == 0) {
      options->compare = 1;
    } else if (strcmp(arg, "--quiet") == 0) {
      options->quiet = 1;
    } else if (strcmp(arg, "--set") == 0 || strncmp(arg, "--set=", 6) == 0) {
      const char *pair = arg[5] == '=' ? arg + 6 : (a + 1 < argc ? argv[++a] : NULL);
      const char *equals = pair ? strchr(pair, '=') : NULL;
      if (!equals || equals == pair) {
        fprintf(stderr, "ifpm-scene: --set needs section.key=value, e.g. --set effects.diffusion=0.5\n");
        return 2;
      }
      if (options->set_count == MAX_SETS || (size_t)(equals - pair) >= KEY_SIZE) {
        fprintf(stderr, "ifpm-scene: too many --set options or too long a key\n");
        return 2;
      }
      memcpy(options->set_keys[options->set_count], pair, (size_t)(equals - pair));
      options->set_keys[options->set_count][equals - pair] = '\0';
      options->set_values[options->set_count] = equals + 1;
      ++options->set_count;
    } else if (arg[0] == '-' && arg[1] != '\0') {
      fprintf(stderr, "ifpm-scene: unknown option '%s'\n", arg);
      usage(stderr);
      return 2;
    } else if (options->file) {
      fprintf(stderr, "ifpm-scene: more than one scene file ('%s', '%s')\n", options->file, arg);
      return 2;
    } else {
      options->file = arg;
    }
  }
  if (!options->file) {
    usage(stderr);
    return 2;
  }
  return 0;
}

/* Loads the file and applies the --set overrides, plus extra ones (NULL-terminated pairs). */
static ifpm_scene *load_scene(const struct options *options, const char *const *extra) {
  ifpm_scene *scene = ifpm_scene_load_file(options->file);
  if (!scene) {
    if (world_rank == 0) fprintf(stderr, "ifpm-scene: %s\n", ifpm_last_error());
    return NULL;
  }
  const char *keys[MAX_SETS + 8], *values[MAX_SETS + 8];
  size_t count = 0;
  for (size_t k = 0; k < options->set_count; ++k, ++count) {
    keys[count] = options->set_keys[k];
    values[count] = options->set_values[k];
  }
  for (size_t k = 0; extra && extra[2 * k]; ++k, ++count) {
    keys[count] = extra[2 * k];
    values[count] = extra[2 * k + 1];
  }
  if (ifpm_scene_set_many(scene, count, keys, values) != IFPM_SUCCESS) {
    if (world_rank == 0) fprintf(stderr, "ifpm-scene: %s\n", ifpm_last_error());
    ifpm_scene_free(scene);
    return NULL;
  }
#ifdef IFPM_SCENE_MPI
  /* Every rank loaded the same file with the same overrides: the same scene, or the same error. */
  if (world_size > 1 && ifpm_mpi_scene_distribute(scene, MPI_COMM_WORLD) != IFPM_SUCCESS) {
    if (world_rank == 0) fprintf(stderr, "ifpm-scene: %s\n", ifpm_mpi_last_error());
    ifpm_scene_free(scene);
    return NULL;
  }
#endif
  return scene;
}

/* Set by SIGINT; the progress callback, outside the signal handler, asks the run to stop. */
static volatile sig_atomic_t interrupted = 0;

static void on_interrupt(int signal_number) {
  (void)signal_number;
  interrupted = 1;
}

struct progress_bar {
  ifpm_scene *scene;
  int show, last_percent;
};

static void draw_progress(size_t step, size_t total_steps, double t, void *user) {
  struct progress_bar *bar = user;
  if (interrupted) {
    ifpm_scene_stop(bar->scene);
    if (bar->show) fputc('\n', stderr);
    return;
  }
  if (!bar->show) return;
  const int percent = (int)(100.0 * (double)step / (double)total_steps);
  if (percent == bar->last_percent) return; /* redraw only when the bar moves */
  bar->last_percent = percent;
  enum { WIDTH = 40 };
  char cells[WIDTH + 1];
  for (int c = 0; c < WIDTH; ++c) cells[c] = c < percent * WIDTH / 100 ? '#' : '.';
  cells[WIDTH] = '\0';
  fprintf(stderr, "\r[%s] %3d%%  step %zu/%zu  t = %-10.4g", cells, percent, step, total_steps, t);
  if (step == total_steps) fputc('\n', stderr);
  fflush(stderr);
}

static size_t count_region(const ifpm_scene *scene, unsigned region) {
  const size_t n = ifpm_scene_size(scene);
  unsigned *regions = malloc(n * sizeof *regions);
  size_t count = 0;
  if (regions && ifpm_scene_get_regions(scene, regions) == IFPM_SUCCESS)
    for (size_t i = 0; i < n; ++i) count += regions[i] == region;
  free(regions);
  return count;
}

static const char *value_or(const ifpm_scene *scene, const char *key, const char *fallback) {
  const char *value = ifpm_scene_get(scene, key);
  return value ? value : fallback;
}

static int is_flow(const ifpm_scene *scene) {
  return ifpm_scene_get(scene, "flow.density") != NULL;
}

/* A flow's state and its errors against [exact], what there is of them. */
static void print_flow_errors(ifpm_scene *scene) {
  const int velocity = ifpm_scene_get(scene, "exact.u") != NULL, pressure = ifpm_scene_get(scene, "exact.p") != NULL;
  if (!velocity && !pressure) return;
  double l1 = 0, linf = 0, l1_p = 0;
  if (ifpm_scene_flow_errors(scene, velocity ? &l1 : NULL, velocity ? &linf : NULL, pressure ? &l1_p : NULL) !=
      IFPM_SUCCESS) {
    printf("\nerrors: %s\n", ifpm_last_error());
    return;
  }
  printf("\nerrors against [exact] at t = %.6g (PySPH's definitions):\n ", ifpm_scene_time(scene));
  if (velocity) printf(" l1_velocity = %.4e   linf_velocity = %.4e", l1, linf);
  if (pressure) printf("   l1_pressure = %.4e", l1_p);
  printf("\n");
}

static void print_summary(ifpm_scene *scene, const char *file) {
  printf("scene      %s\n", file);
  printf("method     %s (kernel %s, h = %s x spacing", ifpm_scene_get(scene, "scene.method"),
         ifpm_scene_get(scene, "scene.kernel"), ifpm_scene_get(scene, "scene.h_factor"));
  if (strcmp(value_or(scene, "scene.support_neighbours", "0"), "0") != 0)
    printf("; supports %s x the distance to the %s-th neighbour", ifpm_scene_get(scene, "scene.support_factor"),
           ifpm_scene_get(scene, "scene.support_neighbours"));
  if (strcmp(value_or(scene, "particles.volumes", "auto"), "density") == 0) printf("; volumes from the density");
  printf(")\n");
  printf("particles  %zu (%s layout, dim %zu), %zu in the boundary band\n", ifpm_scene_size(scene),
         ifpm_scene_get(scene, "particles.layout"), ifpm_scene_dim(scene),
         count_region(scene, IFPM_SCENE_REGION_BOUNDARY));
  printf("time       t = %.6g, dt = %.4g (%s), %zu steps, %s\n", ifpm_scene_time(scene), ifpm_scene_dt(scene),
         ifpm_scene_get(scene, "time.dt"), ifpm_scene_steps_taken(scene),
         ifpm_scene_get(scene, "time.integrator"));
  printf("effects   ");
  for (int e = 0; e < IFPM_SCENE_EFFECT_COUNT; ++e)
    if (e != IFPM_SCENE_BOUNDARY && ifpm_scene_has_effect(scene, e)) {
      char key[64];
      snprintf(key, sizeof key, "effects.%s", ifpm_scene_effect_name(e));
      printf(" %s = %s;", ifpm_scene_effect_name(e), value_or(scene, key, "?"));
    }
  printf("\n");
  if (is_flow(scene) && *ifpm_scene_laplacian(scene)) printf("laplacian  %s\n", ifpm_scene_laplacian(scene));
  if (ifpm_scene_has_effect(scene, IFPM_SCENE_DIFFUSION)) {
    const char *laplacian = ifpm_scene_laplacian(scene);
    printf("laplacian  %s", laplacian);
    if (strcmp(laplacian, "positive") == 0)
      printf(" stencils, %zu particles without one exact for quadratics",
             ifpm_scene_laplacian_inconsistent(scene));
    printf("\n");
  }
  if (ifpm_scene_has_effect(scene, IFPM_SCENE_BOUNDARY)) {
    const char *dirichlet = ifpm_scene_get(scene, "boundary.dirichlet");
    printf("boundary   %s = %s\n", dirichlet ? "dirichlet" : "neumann",
           dirichlet ? dirichlet : ifpm_scene_get(scene, "boundary.neumann"));
  }

  printf("\n%-17s %14s %15s %10s\n", "effect", "gradient_apps", "laplacian_apps", "seconds");
  size_t total_gradient = 0, total_laplacian = 0;
  double total_seconds = 0;
  for (int e = 0; e < IFPM_SCENE_EFFECT_COUNT; ++e) {
    if (!ifpm_scene_has_effect(scene, e)) continue;
    size_t gradient = 0, laplacian = 0;
    double seconds = 0;
    ifpm_scene_effect_stats(scene, e, &gradient, &laplacian, &seconds);
    printf("%-17s %14zu %15zu %10.4f\n", ifpm_scene_effect_name(e), gradient, laplacian, seconds);
    total_gradient += gradient, total_laplacian += laplacian, total_seconds += seconds;
  }
  const size_t steps = ifpm_scene_steps_taken(scene);
  printf("%-17s %14zu %15zu %10.4f\n", "total", total_gradient, total_laplacian, total_seconds);
  printf("stepping   %.4f s (%.3g ms per step), setup %.4f s\n", ifpm_scene_step_seconds(scene),
         steps ? 1e3 * ifpm_scene_step_seconds(scene) / (double)steps : 0.0, ifpm_scene_setup_seconds(scene));

  if (world_size > 1) {
    size_t setup_bytes = 0, step_bytes = 0;
    ifpm_scene_exchanged_bytes(scene, &setup_bytes, &step_bytes);
    printf("processes  %d (MPI): rank 0 received %zu bytes per step (%zu in the set-up)\n", world_size,
           steps ? step_bytes / steps : 0, setup_bytes);
  }

  if (is_flow(scene)) print_flow_errors(scene);
  if (ifpm_scene_has_exact(scene)) {
    double l2, linf, boundary_linf;
    if (ifpm_scene_errors(scene, &l2, &linf, &boundary_linf) == IFPM_SUCCESS)
      printf(
          "\nerrors against exact at t = %.6g, relative to max |exact|:\n"
          "  l2 = %.4e   linf = %.4e   linf next to the boundary = %.4e\n",
          ifpm_scene_time(scene), l2, linf, boundary_linf);
    else
      printf("\nerrors: %s\n", ifpm_last_error());
  }
  const char *vtk = ifpm_scene_get(scene, "output.vtk"), *csv = ifpm_scene_get(scene, "output.csv");
  if (vtk || csv) {
    printf("\noutput    ");
    if (vtk) printf(" %s.pvd (+ %s_NNNNNN.vtp)", vtk, vtk);
    if (csv) printf(" %s", csv);
    printf("\n");
  }
}

static int run_once(const struct options *options) {
  ifpm_scene *scene = load_scene(options, NULL);
  if (!scene) return 1;
  /* From here Ctrl-C is a request: during the set-up it stops the run after its first step. */
  struct sigaction action, previous;
  memset(&action, 0, sizeof action);
  action.sa_handler = on_interrupt;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, &previous);
  int status = ifpm_scene_start(scene);
  if (status == IFPM_SUCCESS) {
    struct progress_bar bar = {scene, world_rank == 0 && !options->quiet && isatty(fileno(stderr)), -1};
    status = ifpm_scene_run(scene, draw_progress, &bar);
    if (bar.show && status != IFPM_SUCCESS) fputc('\n', stderr);
  }
  sigaction(SIGINT, &previous, NULL);
  if (status != IFPM_SUCCESS) {
    if (world_rank == 0) fprintf(stderr, "ifpm-scene: %s\n", ifpm_last_error());
    ifpm_scene_free(scene);
    return 1;
  }
  if (interrupted && world_rank == 0)
    fprintf(stderr,
            "ifpm-scene: interrupted at t = %.6g (step %zu of %zu); the output of that step is written\n",
            ifpm_scene_time(scene), ifpm_scene_steps_taken(scene), ifpm_scene_total_steps(scene));
  if (!options->quiet && world_rank == 0) print_summary(scene, options->file);
  ifpm_scene_free(scene);
  return interrupted ? 130 : 0;
}

/* --compare for a flow: l1 and linf velocity, l1 pressure against [exact]. SPH has no order-2
   Hessian: where the scene asks for one, SPH takes its own Laplacian (auto: Brookshaw's). */
static int compare_flow_methods(const struct options *options, const char *laplacian) {
  static const char *const methods[] = {"sph", "fpm", "ifpm"};
  const int order_two = strcmp(laplacian, "hessian_trace") == 0 || strcmp(laplacian, "extrapolated") == 0;
  for (size_t m = 0; m < sizeof methods / sizeof methods[0]; ++m) {
    const int own = m == 0 && order_two;
    const char *const extra[] = {"scene.method", methods[m], "output.vtk", "", "output.csv", "",
                                 own ? "scene.laplacian" : NULL, "auto", NULL};
    ifpm_scene *scene = load_scene(options, extra);
    if (!scene) return 1;
    if (m == 0) {
      printf("%s: errors against [exact] at t = %s (PySPH's definitions)\n", options->file,
             value_or(scene, "time.t_end", "?"));
      printf("%-6s %13s %13s %13s %7s %9s  %s\n", "method", "l1_velocity", "linf_velocity", "l1_pressure",
             "steps", "seconds", "laplacian");
    }
    const int status = ifpm_scene_run(scene, NULL, NULL);
    const int pressure = ifpm_scene_get(scene, "exact.p") != NULL;
    double l1 = 0, linf = 0, l1_p = 0;
    if (status != IFPM_SUCCESS) {
      printf("%-6s failed: %s\n", methods[m], ifpm_last_error());
    } else if (ifpm_scene_flow_errors(scene, &l1, &linf, pressure ? &l1_p : NULL) == IFPM_SUCCESS) {
      char pressure_column[32] = "-";
      if (pressure) snprintf(pressure_column, sizeof pressure_column, "%.4e", l1_p);
      printf("%-6s %13.4e %13.4e %13s %7zu %9.3f  %s\n", methods[m], l1, linf, pressure_column,
             ifpm_scene_steps_taken(scene), ifpm_scene_step_seconds(scene), ifpm_scene_laplacian(scene));
    } else {
      printf("%-6s errors: %s\n", methods[m], ifpm_last_error());
    }
    ifpm_scene_free(scene);
  }
  return 0;
}

static int compare_methods(const struct options *options) {
  static const char *const methods[] = {"sph", "fpm", "ifpm"};
  int printed_header = 0;
  {
    ifpm_scene *probe = load_scene(options, NULL);
    if (!probe) return 1;
    if (is_flow(probe)) {
      if (!ifpm_scene_get(probe, "exact.u")) {
        fprintf(stderr, "ifpm-scene: --compare needs an exact velocity ([exact] u, v, w) in %s\n", options->file);
        ifpm_scene_free(probe);
        return 1;
      }
      char laplacian[32];
      snprintf(laplacian, sizeof laplacian, "%s", value_or(probe, "scene.laplacian", "auto"));
      ifpm_scene_free(probe);
      return compare_flow_methods(options, laplacian);
    }
    ifpm_scene_free(probe);
  }
  for (size_t m = 0; m < sizeof methods / sizeof methods[0]; ++m) {
    const char *const extra[] = {"scene.method", methods[m], "output.vtk", "", "output.csv", "", NULL};
    ifpm_scene *scene = load_scene(options, extra);
    if (!scene) return 1;
    if (!ifpm_scene_has_exact(scene)) {
      fprintf(stderr, "ifpm-scene: --compare needs an exact solution ([output] exact) in %s\n",
              options->file);
      ifpm_scene_free(scene);
      return 1;
    }
    const int status = ifpm_scene_run(scene, NULL, NULL);
    if (!printed_header) {
      printf("%s: errors against exact at t = %s, relative to max |exact|\n", options->file,
             value_or(scene, "time.t_end", "?"));
      printf("%-6s %11s %11s %21s %10s %10s %9s  %s\n", "method", "l2", "linf", "linf_next_to_boundary",
             "gradients", "laplacians", "seconds", "laplacian");
      printed_header = 1;
    }
    if (status != IFPM_SUCCESS) {
      printf("%-6s diverged: %s\n", methods[m], ifpm_last_error());
    } else {
      double l2, linf, boundary_linf;
      size_t gradient = 0, laplacian = 0;
      for (int e = 0; e < IFPM_SCENE_EFFECT_COUNT; ++e) {
        size_t g = 0, l = 0;
        ifpm_scene_effect_stats(scene, e, &g, &l, NULL);
        gradient += g, laplacian += l;
      }
      ifpm_scene_errors(scene, &l2, &linf, &boundary_linf);
      printf("%-6s %11.4e %11.4e %21.4e %10zu %10zu %9.3f  %s%s\n", methods[m], l2, linf, boundary_linf,
             gradient, laplacian, ifpm_scene_step_seconds(scene),
             *ifpm_scene_laplacian(scene) ? ifpm_scene_laplacian(scene) : "-",
             linf > 1 ? "  unstable: error above 100%" : "");
    }
    ifpm_scene_free(scene);
  }
  return 0;
}

int main(int argc, char **argv) {
  struct options options;
  int status = parse_arguments(argc, argv, &options);
  if (status != 0) return status;
#ifdef IFPM_SCENE_MPI
  const int use_mpi = launched_by_mpi();
  if (use_mpi) {
    MPI_Init(&argc, &argv);
    MPI_Comm_rank(MPI_COMM_WORLD, &world_rank);
    MPI_Comm_size(MPI_COMM_WORLD, &world_size);
    /* --compare prints on rank 0 only: the other ranks' output goes nowhere. */
    if (world_rank != 0 && options.compare && !freopen("/dev/null", "w", stdout)) status = 1;
  }
#endif
  if (status == 0) status = options.compare ? compare_methods(&options) : run_once(&options);
#ifdef IFPM_SCENE_MPI
  /* A scene fails alike on every rank (the library agrees on it), so every rank gets here. */
  if (use_mpi) MPI_Finalize();
#endif
  return status;
}
