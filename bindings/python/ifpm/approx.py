"""Approximators: value and gradient of a field sampled on particles, by SPH, FPM or IFPM
(ifpm_approx.h)."""
import ctypes
import operator

import numpy as np

from ._handle import Handle, as_doubles, as_index, as_vector
from ._library import APPROX_TYPE_OBJECTS, lib
from .constants import (EBADLEN, EINVAL, ESTATE, LAPLACIAN_NAMES, PARAM_COND_MAX, PARAM_LAPLACIAN,
                        PARAM_NAMES, PARAM_ORDER, PARAM_STENCIL_COND, PARAM_STRICT, PARAM_SUPPORT_FACTOR,
                        PARAM_STENCIL_SEARCH, PARAM_SUPPORT_NEIGHBOURS, PARAM_SUPPORT_REPAIR, PARAM_THREADS)
from .errors import Error, check, error_from_null
from .kernel import Kernel
from .particles import Particles

#: Names accepted by Approximator(), as ifpm_approx_type_by_name() knows them.
APPROX_TYPES = tuple(APPROX_TYPE_OBJECTS)

_PARAM_KEYS = {name: key for key, name in PARAM_NAMES.items()}
_LAPLACIAN_VALUES = {name: value for value, name in LAPLACIAN_NAMES.items()}


class Approximator(Handle):
    """A method planned for a particle set: ``Approximator("fpm", p, kernel=k)``.

    Construction allocates, sets the parameters and runs init (neighbour search, local systems,
    their factorisations); apply() is then cheap and may be called for as many fields as wanted.
    ``kernel`` is required by "sph" and "fpm" and optional for "ifpm". ``strict=True`` makes a
    degenerate particle an Error(ESING) instead of a flagged fallback; ``stencil_cond`` (IFPM)
    is the condition number above which a nearest stencil is replaced (None: the library's);
    ``laplacian`` chooses the operator of laplacian() (a LAPLACIAN_* value or its name,
    "positive", "brookshaw", ...; None: "auto"). ``order=2`` ("fpm", "ifpm"; "sph" refuses it)
    plans value, gradient and Hessian, exact for quadratics: apply() then gives the order-2
    value and gradient, hessian() the Hessian.

    Supports ("sph", "fpm"; "ifpm" ignores them): ``support_neighbours=k`` (k >= 1) gives each
    particle the support ``support_factor`` times the distance to its k-th nearest other particle
    (k <= n - 1, else Error(EINVAL) at init); 0 uses the particles' smoothing_lengths if they have
    them, else the kernel's h. ``support_repair`` (FPM) widens a support that holds too few
    neighbours by 1.25, 1.25^2, ... before any fallback (flag FLAG_SUPPORT_WIDENED).
    ``stencil_search`` (IFPM, 2D and 3D) takes a stencil that extrapolates less than the nearest
    dim+1 where those lie to one side; False gives the paper's nearest set, several times cheaper.
    """

    _free = lib.ifpm_approx_free

    def __init__(self, method, particles, kernel=None, cond_max=1e8, threads=0, strict=False,
                 stencil_cond=None, targets=None, owned=None, order=1, laplacian=None,
                 support_neighbours=0, support_factor=1.5, support_repair=True, stencil_search=True):
        where = "Approximator"
        if not isinstance(method, str):
            names = ", ".join(APPROX_TYPES)
            raise Error(EINVAL, f"{where}: method is {method!r}, must be one of {names}")
        _require(particles, Particles, where, "particles")
        if kernel is not None:
            _require(kernel, Kernel, where, "kernel")
            # Checked here: ifpm_approx_alloc reports it only as a NULL, without the code.
            if kernel.dim != particles.dim:
                raise Error(EBADLEN,
                            f"{where}: kernel has dim {kernel.dim}, particles have dim {particles.dim}")
        method_type = lib.ifpm_approx_type_by_name(method.encode())
        if not method_type:
            raise error_from_null()
        self.dim = particles.dim
        # The C side copies the kernel; keeping it here only ties the objects together for readers.
        self.kernel = kernel
        self.particles = None
        kernel_handle = kernel.handle if kernel is not None else None
        handle = lib.ifpm_approx_alloc(method_type, self.dim, kernel_handle)
        if not handle:
            raise error_from_null()
        self._own(handle)
        try:
            self.set_param(PARAM_COND_MAX, cond_max)
            self.set_param(PARAM_THREADS, threads)
            self.set_param(PARAM_STRICT, strict)
            self.set_param(PARAM_ORDER, order)
            self.set_param(PARAM_SUPPORT_NEIGHBOURS, support_neighbours)
            self.set_param(PARAM_SUPPORT_FACTOR, support_factor)
            self.set_param(PARAM_SUPPORT_REPAIR, support_repair)
            self.set_param(PARAM_STENCIL_SEARCH, stencil_search)
            if stencil_cond is not None:
                self.set_param(PARAM_STENCIL_COND, stencil_cond)
            if laplacian is not None:
                self.set_param(PARAM_LAPLACIAN, laplacian)
            self.init(particles, targets=targets, owned=owned)
        except Error:
            self.close()
            raise

    def init(self, particles, targets=None, owned=None):
        """Plan again for particles (after they moved, or after set_param). On failure the
        previous plan is kept.

        targets (m, dim) (or (m,) in 1D): evaluate there instead, from the particles as sources;
        owned=m: at the first m particles only (owned first, ghosts after), rows equal to a full
        init's. apply() then takes n source values and returns m rows."""
        where = "Approximator.init"
        _require(particles, Particles, where, "particles")
        if targets is not None and owned is not None:
            raise Error(EINVAL, f"{where}: give targets or owned, not both")
        if targets is not None:
            points = as_doubles(targets, where, "targets")
            if points.ndim == 1 and self.dim == 1:
                points = points.reshape(-1, 1)
            if points.ndim != 2 or points.shape[1] != self.dim:
                raise Error(EBADLEN, f"{where}: targets has shape {points.shape}, must be (m, {self.dim})")
            check(lib.ifpm_approx_init_targets(self.handle, particles.handle, np.ascontiguousarray(points),
                                               points.shape[0]))
        elif owned is not None:
            check(lib.ifpm_approx_init_targets(self.handle, particles.handle, None,
                                               as_index(owned, where, "owned")))
        else:
            check(lib.ifpm_approx_init(self.handle, particles.handle))
        self.particles = particles

    def clear(self):
        """Forget the plan but keep its memory for the next init(): apply() and the other
        queries raise until then, and the approximator holds one plan's worth of memory
        instead of up to two."""
        lib.ifpm_approx_clear(self.handle)
        self.particles = None

    def _require_plan(self, where):
        """Error(ESTATE) after clear() until init(), before f is checked against a size of 0."""
        if self.particles is None:
            raise Error(ESTATE, f"{where}: no plan since clear(); call init() first")

    def apply(self, f):
        """value and gradient of the field f at the particles.

        f (n,): one field; returns value (n,) and gradient (n, dim).
        f (n, k): k fields in one pass (a velocity is (n, dim)); returns value (n, k) and
        gradient (n, k, dim), grad[i, c, d] = d f_c / d x_d, equal to k single applies."""
        where = "Approximator.apply"
        self._require_plan(where)
        n, rows = self.sources, self.n
        field = as_doubles(f, where, "f")
        if field.ndim == 1:
            field = as_vector(field, n, where, "f")
            value = np.empty(rows)
            grad = np.empty((rows, self.dim))
            check(lib.ifpm_approx_apply(self.handle, field, value, grad))
            return value, grad
        if field.ndim != 2:
            raise Error(EINVAL, f"{where}: f has shape {field.shape}, must be ({n},) or ({n}, k)")
        if field.shape[0] != n:
            raise Error(EBADLEN, f"{where}: f has {field.shape[0]} rows, expected {n}")
        k = field.shape[1]
        field = np.ascontiguousarray(field)
        value = np.empty((rows, k))
        grad = np.empty((rows, k, self.dim))
        check(lib.ifpm_approx_apply_many(self.handle, k, field, value, grad))
        return value, grad

    def hessian(self, f):
        """The Hessian of the field f (n,) from a plan of order 2: (rows, dim(dim+1)/2), upper
        triangle row by row (1D xx; 2D xx xy yy; 3D xx xy xz yy yz zz). Error(EINVAL) at order 1."""
        where = "Approximator.hessian"
        self._require_plan(where)
        field = as_vector(as_doubles(f, where, "f"), self.sources, where, "f")
        hess = np.empty((self.n, self.dim * (self.dim + 1) // 2))
        check(lib.ifpm_approx_apply_hessian(self.handle, field, hess))
        return hess

    def laplacian(self, f):
        """The Laplacian (PARAM_LAPLACIAN) of the field f (n,) at the rows: (m,), m = self.n.

        The stencil is built by the first call on a plan (a small quadratic program per row for
        the positive stencil), not at init. Not defined for a plan at target points
        (Error(EINVAL)); owned=m plans give the first m rows of a full init's."""
        where = "Approximator.laplacian"
        self._require_plan(where)
        field = as_vector(as_doubles(f, where, "f"), self.sources, where, "f")
        lap = np.empty(self.n)
        check(lib.ifpm_approx_apply_laplacian(self.handle, field, lap))
        return lap

    def laplacian_diagnostics(self):
        """Per row of the Laplacian: its diagonal sum_j w_ij (m,) float64 (explicit Euler keeps
        the maximum principle for D dt max(diagonal) <= 1) and flags (m,) uint32,
        FLAG_LAPLACIAN_INCONSISTENT where no positive stencil exact for quadratics was found."""
        diagonal = np.empty(self.n)
        flags = np.empty(self.n, dtype=np.uintc)
        check(lib.ifpm_approx_laplacian_diagnostics(self.handle, diagonal, flags))
        return diagonal, flags.astype(np.uint32, copy=False)

    def diagnostics(self):
        """Per particle of the last init: condition number (n,) float64 of the local system
        first tried, and flags (n,) uint32 of FLAG_* bits."""
        cond = np.empty(self.n)
        flags = np.empty(self.n, dtype=np.uintc)
        check(lib.ifpm_approx_diagnostics(self.handle, cond, flags))
        return cond, flags.astype(np.uint32, copy=False)

    def set_param(self, key, value):
        """Set a parameter, by key (PARAM_COND_MAX, ...) or name ("cond_max", "threads",
        "strict", "order", "stencil_cond", "laplacian", "support_neighbours", "support_factor",
        "support_repair"). It takes effect at the next init().
        "laplacian" also takes its value by name: "auto", "hessian_trace", "positive", "brookshaw"."""
        where = "Approximator.set_param"
        key = _param_key(key, where)
        if key == PARAM_LAPLACIAN and isinstance(value, str):
            if value not in _LAPLACIAN_VALUES:
                raise Error(EINVAL, f"{where}: unknown Laplacian {value!r} ({', '.join(_LAPLACIAN_VALUES)})")
            value = _LAPLACIAN_VALUES[value]
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise Error(EINVAL, f"{where}: value is {value!r}, must be a number") from None
        check(lib.ifpm_approx_set_param(self.handle, key, number))

    def get_param(self, key):
        """Current value of a parameter (a float), by key or name as in set_param()."""
        value = ctypes.c_double()
        check(lib.ifpm_approx_get_param(self.handle, _param_key(key, "Approximator.get_param"),
                                        ctypes.byref(value)))
        return value.value

    @property
    def name(self):
        """The method: "sph", "fpm" or "ifpm"."""
        return lib.ifpm_approx_name(self.handle).decode()

    @property
    def n(self):
        """Number of rows of the last init: its targets (the particles, unless targets or owned
        were given)."""
        return lib.ifpm_approx_size(self.handle)

    @property
    def sources(self):
        """Number of values apply() takes: the particles of the last init (0 before it)."""
        return lib.ifpm_approx_sources(self.handle)

    @property
    def count_flagged(self):
        """Number of particles with any flag set in the last init."""
        return lib.ifpm_approx_count_flagged(self.handle)

    @property
    def stencil_entries(self):
        """Total number of (particle, neighbour) weights in the plan."""
        return lib.ifpm_approx_stencil_entries(self.handle)

    def __repr__(self):
        if self.closed:
            return "<ifpm.Approximator closed>"
        return f"<ifpm.Approximator {self.name} dim={self.dim} n={self.n} flagged={self.count_flagged}>"


def _require(value, cls, where, name):
    if not isinstance(value, cls):
        raise Error(EINVAL, f"{where}: {name} is {type(value).__name__}, must be ifpm.{cls.__name__}")


def _param_key(key, where):
    if isinstance(key, str):
        if key not in _PARAM_KEYS:
            raise Error(EINVAL, f"{where}: unknown parameter {key!r} ({', '.join(_PARAM_KEYS)})")
        return _PARAM_KEYS[key]
    try:
        return operator.index(key)
    except TypeError:
        raise Error(EINVAL, f"{where}: key is {key!r}, must be a PARAM_* constant or a name") from None
