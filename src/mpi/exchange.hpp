// The MPI collectives and messages of libifpm_mpi's approximators: who sends how many items to
// whom (Exchange), the point-to-point transfer of items along one, and the agreement of all
// ranks on a flag. Internal to libifpm_mpi.
#ifndef IFPM_MPI_EXCHANGE_HPP
#define IFPM_MPI_EXCHANGE_HPP

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <vector>

#include <mpi.h>

namespace ifpm_mpi {

// Who sends how many items to whom, in items; transfer() scales it to `width` values per item.
// senders and receivers: the other ranks this one receives from and sends to (nonzero counts).
struct Exchange {
  std::vector<int> send_counts, send_displs, recv_counts, recv_displs;
  std::vector<int> senders, receivers;
  std::size_t received = 0;
};

// Collective: the exchange of send_counts[r] items to each rank r (one MPI_Alltoall).
Exchange make_exchange(MPI_Comm comm, std::vector<int> send_counts);

template <class T>
MPI_Datatype mpi_type();
template <>
inline MPI_Datatype mpi_type<double>() {
  return MPI_DOUBLE;
}
template <>
inline MPI_Datatype mpi_type<std::uint64_t>() {
  return MPI_UINT64_T;
}

// Sends `width` values per item along e (backwards: the reverse direction, receivers send).
// Point to point with the ranks that share items only, a rank's own items copied: a halo
// touches a few neighbouring ranks, and MPI_Alltoallv (used before) costs O(P) per call
// whatever the counts (doc/distributed.md, the cost model).
template <class T>
void transfer(MPI_Comm comm, const Exchange &e, const T *send, T *recv, int width, bool backwards = false) {
  const std::vector<int> &send_counts = backwards ? e.recv_counts : e.send_counts;
  const std::vector<int> &send_displs = backwards ? e.recv_displs : e.send_displs;
  const std::vector<int> &recv_counts = backwards ? e.send_counts : e.recv_counts;
  const std::vector<int> &recv_displs = backwards ? e.send_displs : e.recv_displs;
  const std::vector<int> &from = backwards ? e.receivers : e.senders;
  const std::vector<int> &to = backwards ? e.senders : e.receivers;
  constexpr int tag = 0x1f9a;  // the approximator's communicator is its own (MPI_Comm_dup)
  std::vector<MPI_Request> requests;
  requests.reserve(from.size() + to.size());
  for (int r : from)
    MPI_Irecv(recv + static_cast<std::size_t>(recv_displs[r]) * width, recv_counts[r] * width, mpi_type<T>(),
              r, tag, comm, &requests.emplace_back());
  for (int r : to)
    MPI_Isend(send + static_cast<std::size_t>(send_displs[r]) * width, send_counts[r] * width, mpi_type<T>(),
              r, tag, comm, &requests.emplace_back());
  int rank = 0;
  MPI_Comm_rank(comm, &rank);
  std::copy(send + static_cast<std::size_t>(send_displs[rank]) * width,
            send + static_cast<std::size_t>(send_displs[rank] + send_counts[rank]) * width,
            recv + static_cast<std::size_t>(recv_displs[rank]) * width);
  MPI_Waitall(static_cast<int>(requests.size()), requests.data(), MPI_STATUSES_IGNORE);
}

// The largest count of items this rank sends or receives to or from one rank in an exchange.
int largest_count(const Exchange &e);

// Collective: whether mine holds on every rank (one MPI_Allreduce).
bool all_ranks(MPI_Comm comm, bool mine);

}  // namespace ifpm_mpi

#endif
