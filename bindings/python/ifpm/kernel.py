"""Smoothing kernels W(r, h) (ifpm_kernel.h)."""
import ctypes

import numpy as np

from ._handle import Handle, as_doubles, as_index
from ._library import KERNEL_TYPE_OBJECTS, lib
from .constants import EBADLEN, EINVAL
from .errors import Error, check, error_from_null

#: Names accepted by Kernel(), as ifpm_kernel_type_by_name() knows them.
KERNEL_TYPES = tuple(KERNEL_TYPE_OBJECTS)


class Kernel(Handle):
    """A kernel type with a dimension and a smoothing length: ``Kernel("cubic_spline", dim, h)``.

    Names are those of KERNEL_TYPES; dim is 1, 2 or 3; h is finite and > 0. An Approximator
    copies the kernel, so closing it afterwards is harmless.
    """

    _free = lib.ifpm_kernel_free

    def __init__(self, name, dim, h):
        where = "Kernel"
        if not isinstance(name, str):
            raise Error(EINVAL, f"{where}: name is {name!r}, must be one of {', '.join(KERNEL_TYPES)}")
        dim = as_index(dim, where, "dim")
        try:
            h = float(h)
        except (TypeError, ValueError):
            raise Error(EINVAL, f"{where}: h is {h!r}, must be a number") from None
        kernel_type = lib.ifpm_kernel_type_by_name(name.encode())
        if not kernel_type:
            raise error_from_null()
        handle = lib.ifpm_kernel_alloc(kernel_type, dim, h)
        if not handle:
            raise error_from_null()
        self._own(handle)

    @property
    def name(self):
        return lib.ifpm_kernel_name(self.handle).decode()

    @property
    def dim(self):
        return lib.ifpm_kernel_dim(self.handle)

    @property
    def h(self):
        return lib.ifpm_kernel_h(self.handle)

    @property
    def support(self):
        """Radius beyond which W = 0."""
        return lib.ifpm_kernel_support(self.handle)

    def eval(self, r):
        """W(r) and its gradient dW/dr.

        One point r of shape (dim,) (or a number in 1D) gives (float, array of shape (dim,));
        m points of shape (m, dim) give (array (m,), array (m, dim)).
        """
        where, dim = "Kernel.eval", self.dim
        points, single = self._points(r, where)
        w = np.empty(points.shape[0])
        grad = np.empty(points.shape)
        value = ctypes.c_double()
        for i, point in enumerate(points):
            check(lib.ifpm_kernel_eval(self.handle, point, ctypes.byref(value), grad[i]))
            w[i] = value.value
        return (float(w[0]), grad[0]) if single else (w, grad)

    def _points(self, r, where):
        """r as an (m, dim) float64 array, and whether it was a single point."""
        dim = self.dim
        points = as_doubles(r, where, "r")
        single = points.ndim <= 1
        if single:
            points = points.reshape(1, -1)
        if points.ndim != 2:
            raise Error(EINVAL, f"{where}: r has shape {points.shape}, must be ({dim},) or (m, {dim})")
        if points.shape[1] != dim:
            raise Error(EBADLEN, f"{where}: r has {points.shape[1]} coordinates, the kernel dim {dim}")
        return points, single

    def hessian(self, r):
        """The Hessian of W at r, upper triangle row by row (1D xx; 2D xx xy yy; 3D xx xy xz yy yz zz).

        One point r of shape (dim,) (or a number in 1D) gives an array of shape (dim(dim+1)/2,);
        m points of shape (m, dim) give (m, dim(dim+1)/2).
        """
        where, dim = "Kernel.hessian", self.dim
        points, single = self._points(r, where)
        hess = np.empty((points.shape[0], dim * (dim + 1) // 2))
        for i, point in enumerate(points):
            check(lib.ifpm_kernel_eval_hessian(self.handle, point, None, None, hess[i]))
        return hess[0] if single else hess

    def __repr__(self):
        if self.closed:
            return "<ifpm.Kernel closed>"
        return f"<ifpm.Kernel {self.name} dim={self.dim} h={self.h:g}>"
