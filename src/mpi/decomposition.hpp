// Spatial balance of a particle set spread over the ranks of a communicator.
#ifndef IFPM_MPI_DECOMPOSITION_HPP
#define IFPM_MPI_DECOMPOSITION_HPP

#include <cstddef>
#include <cstdint>
#include <vector>

#include <mpi.h>

namespace ifpm_mpi {

// Collective. The rank that owns each of this rank's n points (x: n*dim, point-major; gid: the
// points' indices in the union), by recursive coordinate bisection: every rank group is cut at
// the median of its points along the longest axis of their bounding box, into halves sized in
// proportion to the number of ranks on each side. The median is exact in the total order
// (coordinate, gid), so coincident points and points on a grid line are split too.
std::vector<int> bisection_owners(MPI_Comm comm, std::size_t dim, std::size_t n, const double *x,
                                  const std::uint64_t *gid);

}  // namespace ifpm_mpi

#endif
