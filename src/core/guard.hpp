// Every extern "C" entry point runs its body through guarded(): no C++ exception leaves the
// library; bad_alloc becomes IFPM_ENOMEM and anything else an internal IFPM_EINVAL.
#ifndef IFPM_CORE_GUARD_HPP
#define IFPM_CORE_GUARD_HPP

#include <new>

#include "core/error.hpp"

namespace ifpm {

template <class Body>
int guarded(const char *function, Body &&body) noexcept {
  try {
    return body();
  } catch (const std::bad_alloc &) {
    return IFPM_RAISE(IFPM_ENOMEM, "%s: out of memory", function);
  } catch (...) {
    return IFPM_RAISE(IFPM_EINVAL, "%s: internal error", function);
  }
}

// The same for functions returning a pointer: NULL on any failure.
template <class T, class Body>
T *guarded_alloc(const char *function, Body &&body) noexcept {
  try {
    return body();
  } catch (const std::bad_alloc &) {
    IFPM_RAISE(IFPM_ENOMEM, "%s: out of memory", function);
    return nullptr;
  } catch (...) {
    IFPM_RAISE(IFPM_EINVAL, "%s: internal error", function);
    return nullptr;
  }
}

}  // namespace ifpm

#endif
