// The axis-aligned bounding box of n points of dim coordinates (point-major), which the
// plan's range check, the spatial order and the cell grid all start from.
#ifndef IFPM_NEIGHBOURS_BOUNDING_BOX_HPP
#define IFPM_NEIGHBOURS_BOUNDING_BOX_HPP

#include <algorithm>
#include <cstddef>

namespace ifpm {

struct BoundingBox {
  double lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
};

inline BoundingBox bounding_box(const double *points, std::size_t n, std::size_t dim) {
  BoundingBox box;
  for (std::size_t d = 0; d < dim; ++d) box.lo[d] = box.hi[d] = points[d];
  for (std::size_t i = 1; i < n; ++i)
    for (std::size_t d = 0; d < dim; ++d) {
      box.lo[d] = std::min(box.lo[d], points[i * dim + d]);
      box.hi[d] = std::max(box.hi[d], points[i * dim + d]);
    }
  return box;
}

}  // namespace ifpm

#endif
