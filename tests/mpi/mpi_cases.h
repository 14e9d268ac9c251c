/* The case lines of the MPI test programs: CHECK records a failure on this rank (the first 5
 * printed, with the rank), end_case agrees on the verdict over all ranks and rank 0 prints
 * cmocka's lines for it, which tests/case_lines.py counts. */
#ifndef IFPM_TEST_MPI_CASES_H
#define IFPM_TEST_MPI_CASES_H

#include <mpi.h>
#include <stdio.h>

static int rank, size;
static int cases_run, cases_failed, fails_here;

#define CHECK(cond, ...)                                               \
  do {                                                                 \
    if (!(cond)) {                                                     \
      if (fails_here++ < 5) {                                          \
        fprintf(stderr, "rank %d: %s:%d: ", rank, __FILE__, __LINE__); \
        fprintf(stderr, __VA_ARGS__);                                  \
        fputc('\n', stderr);                                           \
      }                                                                \
    }                                                                  \
  } while (0)

static void begin_case(const char *name) {
  fails_here = 0;
  if (rank == 0) printf("[ RUN      ] %s\n", name);
  fflush(stdout);
}

static void end_case(const char *name) {
  int failed = fails_here > 0;
  MPI_Allreduce(MPI_IN_PLACE, &failed, 1, MPI_INT, MPI_LOR, MPI_COMM_WORLD);
  ++cases_run;
  cases_failed += failed;
  if (rank == 0) printf(failed ? "[  FAILED  ] %s\n" : "[       OK ] %s\n", name);
  fflush(stdout);
}

#endif
