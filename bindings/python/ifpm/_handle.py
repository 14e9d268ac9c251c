"""What the Python objects share: ownership of one C handle, and input array conversion."""
import operator

import numpy as np

from .constants import EBADLEN, EINVAL, ESTATE
from .errors import Error


class Handle:
    """Owns one C handle, freed by close(), on `with` exit or when the object is collected.

    Subclasses set ``_free`` to the C function that frees their handle. Binding it at class
    level keeps it reachable in __del__ even while the interpreter shuts down.
    """

    _free = None
    _handle = None  # also what __del__ sees if __init__ failed before owning a handle

    def _own(self, handle):
        self._handle = handle

    @property
    def handle(self):
        """The raw ctypes pointer, for calls into ``ifpm.lib``; Error(ESTATE) once closed."""
        if self._handle is None:
            raise Error(ESTATE, f"{type(self).__name__}: used after close()")
        return self._handle

    @property
    def closed(self):
        return self._handle is None

    def close(self):
        """Free the C handle now; closing twice is harmless."""
        handle, self._handle = self._handle, None
        if handle is not None:
            type(self)._free(handle)

    def __enter__(self):
        return self

    def __exit__(self, *exc_info):
        self.close()

    def __del__(self):
        self.close()


def as_doubles(values, where, name):
    """values as a C-contiguous float64 array, or Error(EINVAL) naming the argument.

    np.asarray keeps a scalar 0-dimensional (np.ascontiguousarray would make it 1-D), so the
    callers' shape checks see what was passed.
    """
    if np.iscomplexobj(values):
        raise Error(EINVAL, f"{where}: {name} is complex, must be real")
    try:
        return np.asarray(values, dtype=np.float64, order="C")
    except (TypeError, ValueError) as error:
        raise Error(EINVAL, f"{where}: {name} is not an array of numbers ({error})") from None


def as_vector(values, length, where, name):
    """values as a float64 array of shape (length,): Error(EINVAL) if not 1-D, EBADLEN if the
    length differs (the C API cannot see lengths, so they are checked here)."""
    array = as_doubles(values, where, name)
    if array.ndim != 1:
        raise Error(EINVAL, f"{where}: {name} has shape {array.shape}, must be 1-D ({length},)")
    if array.shape[0] != length:
        raise Error(EBADLEN, f"{where}: {name} has {array.shape[0]} values, expected {length}")
    return array


def as_index(value, where, name):
    """A non-negative integer for a size_t argument (ctypes would silently wrap a negative one)."""
    try:
        number = operator.index(value)
    except TypeError:
        raise Error(EINVAL, f"{where}: {name} is {value!r}, must be an integer") from None
    if number < 0:
        raise Error(EINVAL, f"{where}: {name} is {number}, must be >= 0")
    return number
