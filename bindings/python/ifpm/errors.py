"""The exception raised for every status code other than SUCCESS, and the C messages."""
from ._library import lib
from .constants import EINVAL, ERROR_NAMES, SUCCESS


def strerror(code):
    """Static English description of a status code (ifpm_strerror)."""
    return lib.ifpm_strerror(int(code)).decode()


def last_error():
    """Message of the last error raised by the library in this thread (ifpm_last_error)."""
    return lib.ifpm_last_error().decode(errors="replace")


class Error(Exception):
    """A libifpm status code other than SUCCESS.

    ``code`` is the status (``ifpm.EDOM``, ...); ``message`` names the function, the argument
    and, for data errors, the first offending index, as ifpm_last_error() does.
    """

    def __init__(self, code, message):
        super().__init__(code, message)
        self.code = code
        self.message = message

    @property
    def name(self):
        """The code's C name without the prefix, e.g. "EDOM"."""
        return ERROR_NAMES.get(self.code, str(self.code))

    def __str__(self):
        return f"{self.message} [IFPM_{self.name}: {strerror(self.code)}]"


def check(status):
    """Raise Error for a non-zero status returned by a C function, with ifpm_last_error().

    ctypes calls the library from the calling thread, so the thread-local message read here is
    the one of the call that failed.
    """
    if status != SUCCESS:
        raise Error(status, last_error())


def error_from_null():
    """The Error behind a NULL returned by an allocator or a lookup (code: ifpm_last_errno)."""
    code = lib.ifpm_last_errno()
    return Error(code if code != SUCCESS else EINVAL, last_error())
