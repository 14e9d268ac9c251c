// Status of ifpm_mpi_* calls: a thread-local message, and the agreement that makes every rank
// return the same code with the same message.
#ifndef IFPM_MPI_STATUS_HPP
#define IFPM_MPI_STATUS_HPP

#include <mpi.h>

namespace ifpm_mpi {

// Records the message (printf-style) for ifpm_mpi_last_error() and returns code.
int fail(int code, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

// Collective: the status of the lowest rank that failed, with its message, on every rank
// (IFPM_SUCCESS if none did). One MPI_Allreduce on success, one MPI_Bcast more on failure.
int agree(MPI_Comm comm, int code);

}  // namespace ifpm_mpi

#endif
