"""Particle sets: positions, volumes and optional smoothing lengths of n particles in 1, 2 or 3
dimensions (ifpm_particles.h)."""
import numpy as np

from ._handle import Handle, as_doubles, as_vector
from ._library import lib
from .constants import EBADLEN, EINVAL
from .errors import Error, check, error_from_null
from .kernel import Kernel


def _as_positions(x, where, expected_shape=None):
    """x as a C-contiguous (n, dim) float64 array; a 1-D x is n particles on a line."""
    positions = as_doubles(x, where, "x")
    if positions.ndim == 1:
        positions = positions.reshape(-1, 1)
    elif positions.ndim != 2:
        raise Error(EINVAL, f"{where}: x has shape {positions.shape}, must be (n, dim) or (n,) in 1D")
    if expected_shape is not None and positions.shape != expected_shape:
        raise Error(EBADLEN, f"{where}: x has shape {positions.shape}, the set is {expected_shape}")
    return positions


class Particles(Handle):
    """n particles in dim = 1, 2 or 3 dimensions, with a volume each (1 until set) and, if
    given, a smoothing length each.

    ``Particles(x)`` copies x, an (n, dim) array (or (n,) in 1D); optional ``volumes``, (n,),
    and ``periodic``: per axis None or a (lo, hi) pair (see the ``periodic`` property).
    The set never keeps the caller's arrays; ``positions``, ``volumes`` and
    ``smoothing_lengths`` return copies.
    """

    _free = lib.ifpm_particles_free

    def __init__(self, x, volumes=None, periodic=None):
        positions = _as_positions(x, "Particles")
        n, dim = positions.shape
        handle = lib.ifpm_particles_alloc(dim, n)
        if not handle:
            raise error_from_null()
        self._own(handle)
        try:
            check(lib.ifpm_particles_set_positions(handle, positions))
            if volumes is not None:
                self.volumes = volumes
            if periodic is not None:
                self.periodic = periodic
        except Error:
            self.close()
            raise

    @property
    def dim(self):
        return lib.ifpm_particles_dim(self.handle)

    @property
    def n(self):
        return lib.ifpm_particles_size(self.handle)

    def __len__(self):
        return self.n

    @property
    def positions(self):
        """Copy of the positions, shape (n, dim). Assign an array of that shape to move them
        (then call Approximator.init again)."""
        n, dim = self.n, self.dim
        stored = np.ctypeslib.as_array(lib.ifpm_particles_positions(self.handle), shape=(n * dim,))
        return stored.reshape(n, dim).copy()

    @positions.setter
    def positions(self, x):
        positions = _as_positions(x, "Particles.positions", expected_shape=(self.n, self.dim))
        check(lib.ifpm_particles_set_positions(self.handle, positions))

    @property
    def volumes(self):
        """Copy of the volumes, shape (n,). Assign n finite values > 0 to set them."""
        stored = np.ctypeslib.as_array(lib.ifpm_particles_volumes(self.handle), shape=(self.n,))
        return stored.copy()

    @volumes.setter
    def volumes(self, v):
        volumes = as_vector(v, self.n, "Particles.volumes", "v")
        check(lib.ifpm_particles_set_volumes(self.handle, volumes))

    @property
    def smoothing_lengths(self):
        """Read-only copy of the per-particle smoothing lengths, shape (n,), or None while the set
        has none (SPH and FPM then use the kernel's h). Assign n finite values > 0 to give each
        particle its own (Error(EDOM) naming the first bad one), or None to remove them."""
        stored = lib.ifpm_particles_smoothing_lengths(self.handle)
        if not stored:
            return None
        lengths = np.ctypeslib.as_array(stored, shape=(self.n,)).copy()
        lengths.flags.writeable = False
        return lengths

    @smoothing_lengths.setter
    def smoothing_lengths(self, h):
        if h is None:
            check(lib.ifpm_particles_set_smoothing_lengths(self.handle, None))
            return
        lengths = as_vector(h, self.n, "Particles.smoothing_lengths", "h")
        check(lib.ifpm_particles_set_smoothing_lengths(self.handle, lengths))

    @property
    def periodic(self):
        """The periodic box: a list of dim entries, None for an axis that is not periodic and
        (lo, hi) for one that is. Assign such a list (None or [None] * dim removes periodicity):
        positions are then taken modulo hi - lo on those axes, now and when set later, and every
        approximation sees minimum-image distances (Error(EINVAL) naming the axis for lo >= hi
        or a bound that is not finite; init refuses a support of half a period or more)."""
        dim = self.dim
        lo, hi = np.zeros(dim), np.zeros(dim)
        axes = lib.ifpm_particles_periodic(self.handle, lo, hi)
        return [(float(lo[d]), float(hi[d])) if axes >> d & 1 else None for d in range(dim)]

    @periodic.setter
    def periodic(self, box):
        where = "Particles.periodic"
        dim = self.dim
        if box is None:
            box = [None] * dim
        box = list(box)
        if len(box) != dim:
            raise Error(EBADLEN, f"{where}: {len(box)} entries, the set has dim {dim}")
        axes, lo, hi = 0, np.zeros(dim), np.zeros(dim)
        for d, bounds in enumerate(box):
            if bounds is None:
                continue
            try:
                lo[d], hi[d] = (float(b) for b in bounds)
            except (TypeError, ValueError):
                raise Error(EINVAL, f"{where}: axis {d}: {bounds!r} is not None or a (lo, hi) pair") from None
            axes |= 1 << d
        check(lib.ifpm_particles_set_periodic(self.handle, axes, lo, hi))

    def volumes_from_density(self, kernel):
        """Volumes from the kernel's number density: V_i = 1 / sum_j W(x_i - x_j; h_i), with h_i
        the particle's smoothing length if the set has them, else the kernel's h (for points that
        come without volumes: mesh nodes, scattered data). kernel: an ifpm.Kernel of the set's dim."""
        where = "Particles.volumes_from_density"
        if not isinstance(kernel, Kernel):
            raise Error(EINVAL, f"{where}: kernel is {type(kernel).__name__}, must be ifpm.Kernel")
        check(lib.ifpm_particles_volumes_from_density(self.handle, kernel.handle))

    def concentration_gradient(self, kernel, spacing):
        """The concentration gradient of particle shifting, (n, dim) float64: grad C_i =
        sum_j V_j (1 + R (W_ij / W(spacing))^4) grad W(x_i - x_j; h_i), R = 0.2 (Lind et al.'s
        anti-clumping term), from the set's volumes; a shift -D grad C moves the particles
        towards uniform spacing. kernel: an ifpm.Kernel of the set's dim (its shape, and its h
        without smoothing lengths); spacing: the particles' mean spacing, finite and > 0."""
        where = "Particles.concentration_gradient"
        if not isinstance(kernel, Kernel):
            raise Error(EINVAL, f"{where}: kernel is {type(kernel).__name__}, must be ifpm.Kernel")
        spacing = _as_scalar(spacing, where, "spacing")
        n, dim = self.n, self.dim
        grad = np.empty(n * dim)
        check(lib.ifpm_particles_concentration_gradient(self.handle, kernel.handle, spacing, grad))
        return grad.reshape(n, dim)

    def set_uniform_volume(self, v):
        """Give every particle the volume v (finite, > 0)."""
        volume = _as_scalar(v, "Particles.set_uniform_volume", "v")
        check(lib.ifpm_particles_volumes_uniform(self.handle, volume))

    def voronoi1d(self, lo, hi):
        """1D only: volumes = Voronoi cell lengths clipped to [lo, hi] (the paper's Tables 1-2)."""
        where = "Particles.voronoi1d"
        check(lib.ifpm_particles_volumes_voronoi1d(self.handle, _as_scalar(lo, where, "lo"),
                                                   _as_scalar(hi, where, "hi")))

    def __repr__(self):
        if self.closed:
            return "<ifpm.Particles closed>"
        return f"<ifpm.Particles n={self.n} dim={self.dim}>"


def _as_scalar(value, where, name):
    number = as_doubles(value, where, name)
    if number.ndim != 0:
        raise Error(EINVAL, f"{where}: {name} has shape {number.shape}, must be a number")
    return float(number)
