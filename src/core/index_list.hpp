// The particle index every layer passes around (kernels' lanes, neighbour searches, plans), and
// the list the searches write. Here in core, not in neighbours/search.hpp, so that a layer that
// only reads stencils (kernels/shape_lanes.hpp) need not include the neighbour search.
#ifndef IFPM_CORE_INDEX_LIST_HPP
#define IFPM_CORE_INDEX_LIST_HPP

#include <cstdint>
#include <memory>
#include <new>
#include <utility>
#include <vector>

namespace ifpm {

using index_t = std::uint32_t;  // particle index inside a plan; init refuses n >= 2^32

// An allocator whose value-less construct() leaves the values uninitialised, for vectors whose
// entries are all written before they are read.
template <class T>
struct uninitialised_allocator : std::allocator<T> {
  template <class U>
  struct rebind {
    using other = uninitialised_allocator<U>;
  };
  uninitialised_allocator() = default;
  template <class U>
  uninitialised_allocator(const uninitialised_allocator<U> &) noexcept {}
  template <class U>
  void construct(U *p) noexcept {
    ::new (static_cast<void *>(p)) U;
  }
  template <class U, class... Args>
  void construct(U *p, Args &&...args) {
    ::new (static_cast<void *>(p)) U(std::forward<Args>(args)...);
  }
};

// The index lists the searches write: a query sizes one to its candidates and writes each, so
// growing it need not zero it (std::vector's zero-fill on resize is measurable in an FPM init:
// doc/benchmarks.md, "Figures behind the code's comments").
using IndexList = std::vector<index_t, uninitialised_allocator<index_t>>;

}  // namespace ifpm

#endif
