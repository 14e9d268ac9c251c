"""libifpm for Python: value and gradient of a field on scattered particles by SPH, FPM, IFPM.

    import numpy as np, ifpm
    p = ifpm.Particles(x)                     # x: (n, dim), or (n,) in 1D
    p.voronoi1d(0, 10)                        # or p.volumes = v, p.set_uniform_volume(v)
    k = ifpm.Kernel("cubic_spline", 1, 1.0)
    a = ifpm.Approximator("ifpm", p, kernel=k)
    value, grad = a.apply(np.sin(x))          # (n,), (n, dim)
    cond, flags = a.diagnostics()             # (n,) float64, (n,) uint32
    s = ifpm.Scene.from_file("heat2d.ini")    # a scene file (doc/scenes.md)
    s.set("scene.method", "sph")              # override keys before it starts
    s.run()                                   # to t_end; s.step() for one step
    u, (l2, linf, _) = s.field(), s.errors()  # (n,) float64, errors against output.exact

Every failure raises ifpm.Error, with .code (ifpm.EDOM, ...) and .message (which names the
argument). The shared library is found as described in ifpm._library; ``ifpm.lib`` is the
loaded ctypes library with every prototype declared, for what the classes do not cover, and
each object's ``.handle`` is its raw C handle.
"""
from . import constants as _constants
from ._library import HAS_SCENE, lib, library_path
from .approx import APPROX_TYPES, Approximator
from .constants import CONSTANT_NAMES, flag_names
from .errors import Error, check, last_error, strerror
from .kernel import KERNEL_TYPES, Kernel
from .particles import Particles
from .scene import SCENE_EFFECTS, Scene


def version():
    """Version of the libifpm actually loaded, "MAJOR.MINOR.PATCH" (ifpm_version)."""
    return lib.ifpm_version().decode()


def simd_path():
    """The build of the hot loops this process runs: "baseline", "avx2" or "avx512vl"
    (ifpm_simd_path; decided once per process from the CPU, capped by IFPM_SIMD). All give the
    same bits."""
    return lib.ifpm_simd_path().decode()


__version__ = version()

globals().update({name: getattr(_constants, name) for name in CONSTANT_NAMES})
globals().update({"IFPM_" + name: getattr(_constants, name) for name in CONSTANT_NAMES})

__all__ = ["Particles", "Kernel", "Approximator", "Scene", "Error", "version", "strerror",
           "last_error", "check", "flag_names", "lib", "library_path", "HAS_SCENE", "KERNEL_TYPES",
           "APPROX_TYPES", "SCENE_EFFECTS", "simd_path",
           *CONSTANT_NAMES, *("IFPM_" + name for name in CONSTANT_NAMES)]
