// Error reporting shared by the whole library: a thread-local message, an optional
// process-wide handler, and the status code returned to the caller.
#ifndef IFPM_CORE_ERROR_HPP
#define IFPM_CORE_ERROR_HPP

#include <ifpm/ifpm_errno.h>

namespace ifpm {

// Records the message (printf-style) for ifpm_last_error(), calls the user's handler if one is
// installed, and returns code so that callers can write `return raise(...)`.
int raise(int code, const char *file, int line, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));

// Clears nothing: the last message stays until the next error, as errno does.

}  // namespace ifpm

#define IFPM_RAISE(code, ...) ::ifpm::raise((code), __FILE__, __LINE__, __VA_ARGS__)

#endif
