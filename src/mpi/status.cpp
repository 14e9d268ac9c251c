#include "status.hpp"

#include <cstdarg>
#include <cstdio>
#include <cstring>

#include <ifpm/ifpm_errno.h>
#include <ifpm/ifpm_mpi.h>

namespace ifpm_mpi {
namespace {

constexpr int message_size = 1024;
thread_local char message[message_size] = "";
thread_local int last_code = IFPM_SUCCESS;

}  // namespace

int fail(int code, const char *fmt, ...) {
  va_list args;
  va_start(args, fmt);
  const int length = std::vsnprintf(message, message_size, fmt, args);
  va_end(args);
  if (length >= message_size) std::memcpy(message + message_size - 4, "...", 4);
  last_code = code;
  return code;
}

int agree(MPI_Comm comm, int code) {
  int rank = 0, size = 1;
  MPI_Comm_rank(comm, &rank);
  MPI_Comm_size(comm, &size);
  int mine = code != IFPM_SUCCESS ? rank : size, first = size;
  MPI_Allreduce(&mine, &first, 1, MPI_INT, MPI_MIN, comm);
  if (first == size) return IFPM_SUCCESS;
  int shared_code = code;
  MPI_Bcast(&shared_code, 1, MPI_INT, first, comm);
  MPI_Bcast(message, message_size, MPI_CHAR, first, comm);
  last_code = shared_code;
  return shared_code;
}

}  // namespace ifpm_mpi

extern "C" const char *ifpm_mpi_last_error(void) {
  return ifpm_mpi::message;
}

extern "C" int ifpm_mpi_last_errno(void) {
  return ifpm_mpi::last_code;
}
