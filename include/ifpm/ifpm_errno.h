/**
 * @file ifpm_errno.h
 * @brief Error codes, messages and the optional error handler.
 *
 * Every function that can fail returns an `int` status: ::IFPM_SUCCESS or one of the codes
 * below. On failure no output array is written. The message of the last error raised in the
 * calling thread is available from ifpm_last_error(). By default nothing is printed and
 * nothing aborts; a handler installed with ifpm_set_error_handler() is called in addition.
 */
#ifndef IFPM_ERRNO_H
#define IFPM_ERRNO_H

#include <ifpm/ifpm_export.h>

IFPM_BEGIN_DECLS

/** Status codes returned by every fallible libifpm function. */
enum {
  IFPM_SUCCESS = 0, /**< no error */
  IFPM_EINVAL = 1,  /**< invalid argument: NULL, size 0, dim not 1..3, h <= 0, bad name */
  IFPM_EDOM = 2,    /**< NaN or Inf in input data, negative or zero volume */
  IFPM_EBADLEN = 3, /**< sizes do not match (particles vs approximator vs kernel) */
  IFPM_ENOMEM = 4,  /**< memory could not be allocated */
  IFPM_ESING = 5,   /**< a local system is singular and no stable fallback was allowed */
  IFPM_ESTATE = 6,  /**< call out of order, e.g. apply before init */
};

/**
 * @brief Static English description of a status code.
 * @param ifpm_errno a status code; unknown codes give "unknown error".
 * @return a string owned by the library, never NULL.
 */
IFPM_API const char *ifpm_strerror(int ifpm_errno);

/**
 * @brief Message of the last error raised in the calling thread.
 *
 * It names the function, the argument and, for data errors, the first offending index, e.g.
 * "ifpm_particles_set_positions: x[2*7+1] is NaN". Empty string if no error has occurred.
 * @return a thread-local string owned by the library, valid until the next failing call.
 *         At most 1023 characters: a longer message (one quoting a long caller string) is
 *         cut and ends in "...".
 */
IFPM_API const char *ifpm_last_error(void);

/**
 * @brief Code of the last error raised in the calling thread (IFPM_SUCCESS if none yet).
 *
 * Useful after an allocator returned NULL, to tell IFPM_EINVAL from IFPM_ENOMEM.
 */
IFPM_API int ifpm_last_errno(void);

/**
 * @brief Signature of an error handler.
 * @param reason the message (as ifpm_last_error() returns it)
 * @param file source file of the library where the error was raised (for ifpm_error(), the
 *        caller's file, "" if it gave none)
 * @param line line in that file (for ifpm_error(), 0 if the caller did not know it)
 * @param ifpm_errno the status code that is being returned
 */
typedef void ifpm_error_handler_t(const char *reason, const char *file, int line, int ifpm_errno);

/**
 * @brief Install a handler called on every error (NULL: none, the default).
 *
 * The handler is process-wide. Returning from it is required: the library then returns the
 * status code as usual. The library never calls GSL's error handler and never changes it.
 * @param handler the new handler or NULL
 * @return the previous handler
 */
IFPM_API ifpm_error_handler_t *ifpm_set_error_handler(ifpm_error_handler_t *handler);

/**
 * @brief Record an error found outside the library as the calling thread's last error.
 *
 * For bindings and other layers over the library (the Fortran module's _f wrappers record their
 * size errors with it), as GSL's gsl_error() is: the message becomes ifpm_last_error() and the
 * code ifpm_last_errno() in the calling thread only, and the handler installed with
 * ifpm_set_error_handler(), if any, is called with them, as for the library's own errors.
 * @param reason the message; NULL records ifpm_strerror(ifpm_errno). Cut as ifpm_last_error() says.
 * @param file source file where the error was found, or NULL (the handler then gets "")
 * @param line line in that file, 0 if not known
 * @param ifpm_errno the status code being returned; IFPM_SUCCESS records nothing
 * @return ifpm_errno, so that a caller can write `return ifpm_error(...)`
 */
IFPM_API int ifpm_error(const char *reason, const char *file, int line, int ifpm_errno);

IFPM_END_DECLS

#endif /* IFPM_ERRNO_H */
