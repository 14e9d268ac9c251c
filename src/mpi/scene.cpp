// Scenes over MPI: the collectives of ifpm_scene_distribution on a duplicate of the caller's
// communicator. The scene itself plans each process's rows (src/scene/operators.hpp); here
// are only the gathers of its blocks and the agreement on its failures (doc/distributed.md).
#include <climits>
#include <cstring>
#include <new>
#include <vector>

#include <ifpm/ifpm_errno.h>
#include <ifpm/ifpm_mpi.h>

#include "status.hpp"

namespace {

struct SceneComm {
  MPI_Comm comm = MPI_COMM_NULL;
  int rank = 0, size = 1;
  std::vector<int> counts, displacements;
};

int allgather(void *user, const double *block, const std::size_t *counts, double *all) {
  SceneComm &c = *static_cast<SceneComm *>(user);
  std::size_t offset = 0;
  int fits = 1;
  for (int r = 0; r < c.size; ++r) {
    // MPI counts and displacements are ints: a scene of 10^8 values gathered at once is beyond them.
    if (counts[r] > INT_MAX || offset > INT_MAX) fits = 0;
    c.counts[r] = static_cast<int>(counts[r]);
    c.displacements[r] = static_cast<int>(offset);
    offset += counts[r];
  }
  if (!fits) return IFPM_EINVAL;  // the same verdict on every process: the counts are the same
  const int status = MPI_Allgatherv(block, c.counts[c.rank], MPI_DOUBLE, all, c.counts.data(),
                                    c.displacements.data(), MPI_DOUBLE, c.comm);
  return status == MPI_SUCCESS ? IFPM_SUCCESS : IFPM_EINVAL;
}

int agree(void *user, int status, char *message, std::size_t capacity) {
  SceneComm &c = *static_cast<SceneComm *>(user);
  int mine = status != IFPM_SUCCESS ? c.rank : c.size, first = c.size;
  MPI_Allreduce(&mine, &first, 1, MPI_INT, MPI_MIN, c.comm);
  if (first == c.size) return IFPM_SUCCESS;
  int shared = status;
  MPI_Bcast(&shared, 1, MPI_INT, first, c.comm);
  if (capacity > 0) {
    // capacity is the same on every process (the scene's own buffer)
    MPI_Bcast(message, static_cast<int>(capacity < INT_MAX ? capacity : INT_MAX), MPI_CHAR, first, c.comm);
    message[capacity - 1] = '\0';
  }
  return shared;
}

void free_comm(void *user) {
  SceneComm *c = static_cast<SceneComm *>(user);
  if (c->comm != MPI_COMM_NULL) MPI_Comm_free(&c->comm);
  delete c;
}

}  // namespace

extern "C" {

IFPM_MPI_API int ifpm_mpi_scene_distribute(ifpm_scene *s, MPI_Comm comm) {
  static const char *fn = "ifpm_mpi_scene_distribute";
  if (comm == MPI_COMM_NULL) return ifpm_mpi::fail(IFPM_EINVAL, "%s: the communicator is MPI_COMM_NULL", fn);
  int rank = 0, size = 1;
  MPI_Comm_rank(comm, &rank);
  MPI_Comm_size(comm, &size);
  SceneComm *c = new (std::nothrow) SceneComm;
  int code = IFPM_SUCCESS;
  try {
    if (c) {
      c->rank = rank, c->size = size;
      c->counts.resize(static_cast<std::size_t>(size));
      c->displacements.resize(static_cast<std::size_t>(size));
    }
  } catch (const std::bad_alloc &) {
    delete c;
    c = nullptr;
  }
  if (!c) code = ifpm_mpi::fail(IFPM_ENOMEM, "%s: rank %d: out of memory", fn, rank);
  if (code == IFPM_SUCCESS && !s)
    code = ifpm_mpi::fail(IFPM_EINVAL, "%s: rank %d: the scene is NULL", fn, rank);
  if (code == IFPM_SUCCESS && ifpm_scene_started(s))
    code = ifpm_mpi::fail(IFPM_ESTATE, "%s: rank %d: the scene has already started", fn, rank);
  code = ifpm_mpi::agree(comm, code);
  if (code == IFPM_SUCCESS) MPI_Comm_dup(comm, &c->comm);  // the scene's messages never mix with the caller's
  if (code == IFPM_SUCCESS) {
    const ifpm_scene_distribution d = {
        static_cast<std::size_t>(c->rank), static_cast<std::size_t>(c->size), allgather, agree, c, free_comm};
    if (ifpm_scene_set_distribution(s, &d) != IFPM_SUCCESS)
      code = ifpm_mpi::fail(ifpm_last_errno(), "%s: rank %d: %s", fn, c->rank, ifpm_last_error());
    else
      c = nullptr;  // the scene owns it now
    code = ifpm_mpi::agree(comm, code);
  }
  if (c) free_comm(c);
  return code;
}

IFPM_MPI_API int ifpm_mpi_scene_distribute_fcomm(ifpm_scene *s, MPI_Fint comm) {
  MPI_Comm c = MPI_Comm_f2c(comm);
  if (c == MPI_COMM_NULL)
    return ifpm_mpi::fail(IFPM_EINVAL, "ifpm_mpi_scene_distribute_fcomm: the handle names no communicator");
  return ifpm_mpi_scene_distribute(s, c);
}

}  // extern "C"
