// The processes that run one scene together (ifpm_scene_set_distribution()): each plans and
// applies the derivatives' rows of its block of the particles, and the blocks are gathered so
// that every process holds the whole derivative. One process alone is the default: its block
// is every row and a gather is a copy. The collectives themselves come from the caller
// (libifpm_mpi fills them over MPI), so that libifpm needs no MPI.
#ifndef IFPM_SCENE_DISTRIBUTION_HPP
#define IFPM_SCENE_DISTRIBUTION_HPP

#include <cstddef>
#include <string>
#include <utility>
#include <vector>

#include <ifpm/ifpm_scene.h>

namespace ifpm::scene {

class Distribution {
 public:
  Distribution() = default;  // this process alone
  explicit Distribution(const ifpm_scene_distribution &operations) : operations_(operations) {}
  ~Distribution() {
    if (operations_.free_user) operations_.free_user(operations_.user);
  }
  Distribution(const Distribution &) = delete;
  Distribution &operator=(const Distribution &) = delete;

  std::size_t rank() const { return operations_.rank; }
  std::size_t size() const { return operations_.size; }

  // Rows [first, last) of `rows` that process `rank` computes: contiguous, balanced blocks.
  std::pair<std::size_t, std::size_t> block(std::size_t rows, std::size_t rank) const {
    return {rows * rank / size(), rows * (rank + 1) / size()};
  }

  // Every process passes its block of rows (width values each) of `rows`; all receives all
  // of them, rank 0's first. Adds the bytes received from the other processes to bytes.
  void allgather(const double *block, std::size_t rows, std::size_t width, double *all,
                 std::size_t &bytes) const;

  // Every process passes its status (message: why, when it is not IFPM_SUCCESS); throws on
  // every process the SceneError of the lowest rank that failed.
  void agree(int status, const std::string &message) const;

  // Whether any process asks for it: the stop requests of ifpm_scene_stop(), which must end
  // a run at the same step on every process.
  bool any(bool mine) const;

 private:
  ifpm_scene_distribution operations_{0, 1, nullptr, nullptr, nullptr, nullptr};
};

}  // namespace ifpm::scene

#endif
