#include "distribution.hpp"

#include <algorithm>

#include <ifpm/ifpm_errno.h>

#include "scene_error.hpp"

namespace ifpm::scene {

void Distribution::allgather(const double *block, std::size_t rows, std::size_t width, double *all,
                             std::size_t &bytes) const {
  if (size() == 1) {
    std::copy_n(block, rows * width, all);
    return;
  }
  std::vector<std::size_t> counts(size());
  for (std::size_t r = 0; r < size(); ++r) {
    const auto [first, last] = this->block(rows, r);
    counts[r] = (last - first) * width;
  }
  const int status = operations_.allgather(operations_.user, block, counts.data(), all);
  if (status != IFPM_SUCCESS) throw SceneError("the scene's distribution: allgather failed", status);
  bytes += (rows * width - counts[rank()]) * sizeof(double);
}

void Distribution::agree(int status, const std::string &message) const {
  if (size() == 1) {
    if (status != IFPM_SUCCESS) throw SceneError(message, status);
    return;
  }
  char text[1024] = "";
  message.copy(text, sizeof text - 1);
  const int agreed = operations_.agree(operations_.user, status, text, sizeof text);
  if (agreed != IFPM_SUCCESS) throw SceneError(text, agreed);
}

bool Distribution::any(bool mine) const {
  if (size() == 1) return mine;
  char text[1] = "";
  return operations_.agree(operations_.user, mine ? IFPM_ESTATE : IFPM_SUCCESS, text, sizeof text) !=
         IFPM_SUCCESS;
}

}  // namespace ifpm::scene
