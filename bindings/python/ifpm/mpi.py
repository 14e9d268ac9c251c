"""Distributed approximators over MPI (libifpm_mpi, ifpm_mpi.h), on mpi4py communicators.

    from mpi4py import MPI
    import numpy as np, ifpm, ifpm.mpi
    k = ifpm.Kernel("cubic_spline", 2, 0.1)
    a = ifpm.mpi.Approximator(MPI.COMM_WORLD, "fpm", 2, k)
    a.init(x_local)                   # (n_local, dim): the particles this rank holds
    value, grad = a.apply(f_local)    # (n_local,), (n_local, dim), in this rank's order
    value, grad = a.apply(v_local)    # k fields (n_local, k): (n_local, k), (n_local, k, dim)
    cond, flags = a.diagnostics()     # (n_local,) float64, (n_local,) uint32
    a.close()                         # collective, like every call here

Results equal those of ifpm.Approximator on the union of all ranks' particles (rank 0's in its
order, then rank 1's, ...) to 1e-13 relative. Every method is collective over the communicator
and, failing, raises the same ifpm.Error on every rank, with the message naming the rank and
the local index (the shape checks done here are agreed over the communicator too). Call the
methods in the same order on every rank, with the same keyword parameters.

This module imports without mpi4py and without libifpm_mpi; constructing an Approximator needs
both (ImportError otherwise). libifpm_mpi is found as ifpm._library describes
(``$IFPM_MPI_LIBRARY`` first).
"""
import numpy as np

from ._handle import Handle, as_doubles, as_index, as_vector
from ._library import APPROX_TYPE_OBJECTS, load_mpi_library
from .approx import APPROX_TYPES, _LAPLACIAN_VALUES, _param_key
from .constants import EBADLEN, EINVAL, PARAM_LAPLACIAN, SUCCESS
from .errors import Error
from .kernel import Kernel


def _mpi4py():
    """mpi4py's MPI module, imported only when an Approximator is made."""
    try:
        from mpi4py import MPI
    except ImportError as error:
        raise ImportError(f"ifpm.mpi: Approximator needs mpi4py (Debian: python3-mpi4py): {error}") from error
    return MPI


class Approximator(Handle):
    """A distributed method: ``Approximator(comm, "fpm", dim, kernel, cond_max=1e6, ...)``.

    comm is an mpi4py intracommunicator (duplicated by the library); method "sph", "fpm" or
    "ifpm"; dim 1, 2 or 3; kernel an ifpm.Kernel (required by "sph" and "fpm", None for "ifpm"),
    all the same on every rank. Keyword parameters are those of ifpm.Approximator.set_param(),
    by name ("cond_max", "strict", "order", "stencil_cond", "laplacian", ...); the library's
    defaults stand for the others ("support_neighbours" and "support_factor" give automatic
    supports, each particle's from its k-th nearest in the union).
    Construction plans nothing: init() does, with the particles each rank holds.
    """

    _free = None  # ifpm_mpi_approx_free, set when libifpm_mpi is loaded

    def __init__(self, comm, method, dim, kernel=None, **params):
        where = "ifpm.mpi.Approximator"
        MPI = _mpi4py()
        lib, _ = load_mpi_library()
        type(self)._free = lib.ifpm_mpi_approx_free
        self._lib = lib
        self._mpi = MPI
        if not isinstance(comm, MPI.Comm):
            raise Error(EINVAL, f"{where}: comm is {type(comm).__name__}, must be an mpi4py communicator")
        # A bad method or kernel becomes a NULL the collective alloc refuses on every rank.
        method_type = APPROX_TYPE_OBJECTS.get(method) if isinstance(method, str) else None
        kernel_handle = kernel.handle if isinstance(kernel, Kernel) else None
        if kernel is not None and kernel_handle is None:
            raise Error(EINVAL, f"{where}: kernel is {type(kernel).__name__}, must be ifpm.Kernel or None")
        try:
            dim = int(dim)
        except (TypeError, ValueError):
            raise Error(EINVAL, f"{where}: dim is {dim!r}, must be 1, 2 or 3") from None
        handle = lib.ifpm_mpi_approx_alloc_fcomm(comm.py2f(), method_type, max(dim, 0), kernel_handle)
        if not handle:
            code = lib.ifpm_mpi_last_errno()
            message = _last_error(lib)
            if method_type is None:
                message = f"{where}: unknown method {method!r} ({', '.join(APPROX_TYPES)}); {message}"
            raise Error(code if code != SUCCESS else EINVAL, message)
        self._own(handle)
        self.comm = comm
        self.method = method
        self.dim = dim
        # The C side copies the kernel; keeping it here only ties the objects together for readers.
        self.kernel = kernel
        try:
            for key, value in params.items():
                self.set_param(key, value)
        except Error:
            self.close()
            raise

    def set_param(self, key, value):
        """Set a parameter by key (ifpm.PARAM_*) or name, as ifpm.Approximator.set_param(); it
        takes effect at the next init(). Collective."""
        where = "ifpm.mpi.Approximator.set_param"
        code, reason = SUCCESS, None
        try:
            key = _param_key(key, where)
            if key == PARAM_LAPLACIAN and isinstance(value, str):
                if value not in _LAPLACIAN_VALUES:
                    raise Error(EINVAL, f"unknown Laplacian {value!r} ({', '.join(_LAPLACIAN_VALUES)})")
                value = _LAPLACIAN_VALUES[value]
            value = float(value)
        except (TypeError, ValueError):
            code, reason = EINVAL, f"value is {value!r}, must be a number"
        except Error as error:
            code, reason = error.code, error.message
        self._agree(code, where, reason)
        self._check(self._lib.ifpm_mpi_approx_set_param(self.handle, key, value))

    def init(self, x, volumes=None):
        """Plan for the particles this rank holds: x (n_local, dim) (or (n_local,) in 1D;
        n_local may be 0 on some ranks), volumes (n_local,) or None for 1. Collective. A failed
        init keeps the previous plan."""
        where = "ifpm.mpi.Approximator.init"
        code, reason = SUCCESS, None
        try:
            points = as_doubles(x, where, "x")
            if points.ndim == 1 and self.dim == 1:
                points = points.reshape(-1, 1)
            if points.ndim != 2 or points.shape[1] != self.dim:
                raise Error(EBADLEN, f"x has shape {points.shape}, must be (n_local, {self.dim})")
            points = np.ascontiguousarray(points)
            if volumes is not None:
                volumes = as_vector(volumes, points.shape[0], where, "volumes")
        except Error as error:
            code, reason = error.code, error.message
        self._agree(code, where, reason)
        self._check(self._lib.ifpm_mpi_approx_init(self.handle, points.shape[0], points, volumes))

    def apply(self, f):
        """value and gradient of the field f, given in the order and split of init. Collective.

        f (n_local,): one field; returns value (n_local,) and gradient (n_local, dim).
        f (n_local, k): k fields in one exchange (a velocity is (n_local, dim)); returns value
        (n_local, k) and gradient (n_local, k, dim), grad[i, c, d] = d f_c / d x_d, equal to k
        single applies. k must be the same on every rank (1 for a 1-D f). Nothing is written
        on failure."""
        where = "ifpm.mpi.Approximator.apply"
        n = self.local_size
        code, reason, field, k = SUCCESS, None, None, 1
        try:
            field = as_doubles(f, where, "f")
            if field.ndim == 2:
                if field.shape[0] != n:
                    raise Error(EBADLEN, f"f has {field.shape[0]} rows, expected {n}")
                k = field.shape[1]
                field = np.ascontiguousarray(field)
            else:
                field = as_vector(field, n, where, "f")
        except Error as error:
            code, reason, field = error.code, error.message, None
        self._agree(code, where, reason)
        value = np.empty((n, k))
        grad = np.empty((n, k, self.dim))
        # One entry point for both shapes: the library checks that every rank passed the same k.
        self._check(self._lib.ifpm_mpi_approx_apply_many(self.handle, k, field, value, grad))
        if field.ndim == 1:
            return value.reshape(n), grad.reshape(n, self.dim)
        return value, grad

    def apply_bytes(self, k=1):
        """Bytes this rank sends to other ranks in one apply of k fields, counted from the
        last init's exchanges (0 before init). Not collective."""
        return self._lib.ifpm_mpi_approx_apply_bytes(self.handle, as_index(k, "ifpm.mpi.Approximator.apply_bytes", "k"))

    def diagnostics(self):
        """Per particle this rank passed to init: condition number (n_local,) float64 of the
        local system first tried, and flags (n_local,) uint32 of FLAG_* bits. Collective."""
        n = self.local_size
        cond = np.empty(n)
        flags = np.empty(n, dtype=np.uintc)
        self._check(self._lib.ifpm_mpi_approx_diagnostics(self.handle, cond, flags))
        return cond, flags.astype(np.uint32, copy=False)

    @property
    def local_size(self):
        """Number of particles this rank passed to the last init (0 before it)."""
        return self._lib.ifpm_mpi_approx_local_size(self.handle)

    @property
    def owned(self):
        """Number of particles this rank owns after balancing (0 before init)."""
        return self._lib.ifpm_mpi_approx_owned(self.handle)

    @property
    def ghosts(self):
        """Number of ghost particles this rank received for its stencils (0 before init)."""
        return self._lib.ifpm_mpi_approx_ghosts(self.handle)

    @property
    def halo_size(self):
        """Number of particles this rank sends to other ranks as their ghosts in each apply,
        once per receiving rank (0 before init)."""
        return self._lib.ifpm_mpi_approx_halo_size(self.handle)

    def close(self):
        """Free the approximator now (collective); closing twice is harmless. After
        MPI_Finalize the library cannot free its communicator: the handle is dropped and its
        memory left to the process's exit."""
        if self._handle is not None and self._mpi.Is_finalized():
            self._handle = None
        super().close()

    def _agree(self, code, where, reason):
        """The checks made here, agreed over the communicator: Error on every rank if one failed.
        The library's message is "where: rank R: reason"."""
        if reason is not None and reason.startswith(where + ": "):
            reason = reason[len(where) + 2:]
        self._check(self._lib.ifpm_mpi_approx_agree(
            self.handle, code, where.encode(), None if reason is None else reason.encode()))

    def _check(self, status):
        if status != SUCCESS:
            raise Error(status, _last_error(self._lib))

    def __repr__(self):
        if self.closed:
            return "<ifpm.mpi.Approximator closed>"
        return (f"<ifpm.mpi.Approximator {self.method} dim={self.dim} local={self.local_size} "
                f"owned={self.owned} ghosts={self.ghosts}>")


def distribute(scene, comm):
    """Run an ifpm.Scene (not started) distributed over an mpi4py communicator
    (ifpm_mpi_scene_distribute): every rank loads the same scene and calls this, then start(),
    step() and run() are collective; each rank plans and applies its block of the derivatives'
    rows, the field stays replicated, results equal one process's to rounding, rank 0 alone
    writes [output]. Raises the same ifpm.Error on every rank if any refuses."""
    _mpi4py()
    mpi_lib, _ = load_mpi_library()
    status = mpi_lib.ifpm_mpi_scene_distribute_fcomm(scene.handle, comm.py2f())
    if status != SUCCESS:
        raise Error(status, _last_error(mpi_lib))


def _last_error(lib):
    return lib.ifpm_mpi_last_error().decode(errors="replace")
