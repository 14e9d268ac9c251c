// The collectives behind Exchange and all_ranks() (exchange.hpp): the counts every rank sends
// and receives, and the agreement of all ranks on a flag.
#include "exchange.hpp"

#include <utility>

namespace ifpm_mpi {

Exchange make_exchange(MPI_Comm comm, std::vector<int> send_counts) {
  Exchange e;
  const std::size_t size = send_counts.size();
  e.send_counts = std::move(send_counts);
  e.recv_counts.assign(size, 0);
  MPI_Alltoall(e.send_counts.data(), 1, MPI_INT, e.recv_counts.data(), 1, MPI_INT, comm);
  e.send_displs.assign(size, 0);
  e.recv_displs.assign(size, 0);
  for (std::size_t r = 1; r < size; ++r) {
    e.send_displs[r] = e.send_displs[r - 1] + e.send_counts[r - 1];
    e.recv_displs[r] = e.recv_displs[r - 1] + e.recv_counts[r - 1];
  }
  e.received = size ? static_cast<std::size_t>(e.recv_displs[size - 1] + e.recv_counts[size - 1]) : 0;
  int rank = 0;
  MPI_Comm_rank(comm, &rank);
  for (std::size_t r = 0; r < size; ++r) {
    if (static_cast<int>(r) == rank) continue;
    if (e.recv_counts[r] > 0) e.senders.push_back(static_cast<int>(r));
    if (e.send_counts[r] > 0) e.receivers.push_back(static_cast<int>(r));
  }
  return e;
}

// The largest count of items this rank sends or receives to or from one rank in an exchange.
int largest_count(const Exchange &e) {
  int most = 0;
  for (std::size_t r = 0; r < e.send_counts.size(); ++r)
    most = std::max({most, e.send_counts[r], e.recv_counts[r]});
  return most;
}

bool all_ranks(MPI_Comm comm, bool mine) {
  int value = mine ? 1 : 0;
  MPI_Allreduce(MPI_IN_PLACE, &value, 1, MPI_INT, MPI_LAND, comm);
  return value != 0;
}

}  // namespace ifpm_mpi
