"""Scenes: a scalar field on particles evolved by the effects a scene file asks for, or a flow
whose particles move with the fluid (ifpm_scene.h, doc/scenes.md)."""
import ctypes
import operator
import os
from collections.abc import Mapping

import numpy as np

from ._handle import Handle
from ._library import HAS_SCENE, SceneCountsStruct, lib, scene_progress_t
from .constants import EINVAL, SCENE_EFFECT_COUNT
from .errors import Error, check, error_from_null

#: Effect names accepted by Scene.has_effect(), Scene.effect_stats() and
#: Scene.effect_evaluations(), in the order of the SCENE_* constants, as ifpm_scene_effect_name()
#: gives them (empty without a scene engine): a field scene's terms and boundary, then a flow's.
SCENE_EFFECTS = tuple(lib.ifpm_scene_effect_name(effect).decode()
                      for effect in range(SCENE_EFFECT_COUNT)) if HAS_SCENE else ()


class Scene(Handle):
    """A scene loaded and checked from an INI file: ``Scene.from_file("heat2d.ini")``.

    Override keys with set() or set_many() before it starts, then run() (or start() and
    step()), and read the field, the errors against output.exact and the statistics (of a flow,
    a scene with a [flow] section: its velocity, pressure and density instead of the field).
    Every array returned is a fresh copy. Scenes are not thread-safe: use one per thread.
    """

    _free = lib.ifpm_scene_free if HAS_SCENE else None

    def __init__(self):
        raise Error(EINVAL, "Scene: create one with Scene.from_file(path) or Scene.from_string(text)")

    @classmethod
    def _adopt(cls, handle):
        if not handle:
            raise error_from_null()
        scene = cls.__new__(cls)  # bypasses __init__, which only tells how to make one
        scene._own(handle)
        return scene

    @classmethod
    def from_file(cls, path):
        """Load and check the scene file at path (str or os.PathLike); nothing is run. A
        relative particles.file in it is relative to the file's directory."""
        where = "Scene.from_file"
        _require_scene_engine(where)
        try:
            file_name = os.fspath(path)
        except TypeError:
            raise Error(EINVAL, f"{where}: path is {path!r}, must be a str or os.PathLike") from None
        if not isinstance(file_name, str):
            raise Error(EINVAL, f"{where}: path is {path!r}, must be a str or os.PathLike")
        return cls._adopt(lib.ifpm_scene_load_file(_encode(file_name, where, "path", os.fsencode)))

    @classmethod
    def from_string(cls, text, name="scene.ini"):
        """Load and check a scene from INI text. ``name`` is the file name error messages give
        (None: "<string>"); a relative particles.file is relative to the current directory."""
        where = "Scene.from_string"
        _require_scene_engine(where)
        text_bytes = _encode(_require_str(text, where, "text"), where, "text")
        name_bytes = None if name is None else _encode(_require_str(name, where, "name"), where, "name")
        return cls._adopt(lib.ifpm_scene_load_string(text_bytes, name_bytes))

    # ---- keys ---------------------------------------------------------------------------

    def set(self, key, value):
        """Override one key ("section.key", e.g. "effects.diffusion") before the scene starts,
        with the value as a file would write it ("0.5"); None or "" removes an optional key.
        A refused value leaves the scene as it was."""
        key_bytes, value_bytes = _key_value(key, value, "Scene.set")
        check(lib.ifpm_scene_set(self.handle, key_bytes, value_bytes))

    def set_many(self, overrides):
        """Override several keys at once, {key: value} as for set(): all are applied, then the
        scene is checked once, so keys that only make sense together can change together."""
        where = "Scene.set_many"
        if not isinstance(overrides, Mapping):
            raise Error(EINVAL, f"{where}: overrides is {type(overrides).__name__}, must be a mapping")
        pairs = [_key_value(key, value, where) for key, value in overrides.items()]
        count = len(pairs)
        keys = (ctypes.c_char_p * count)(*(key for key, _ in pairs))
        values = (ctypes.c_char_p * count)(*(value for _, value in pairs))
        check(lib.ifpm_scene_set_many(self.handle, count, keys, values))

    def get(self, key):
        """The value of a key as the scene uses it, defaults included (e.g. "rk4" for
        "time.integrator"); None for an unknown key or an optional key not given."""
        where = "Scene.get"
        value = lib.ifpm_scene_get(self.handle, _encode(_require_str(key, where, "key"), where, "key"))
        return None if value is None else value.decode()

    # ---- running ------------------------------------------------------------------------

    def start(self):
        """Build the particles, the operators the effects need and the initial field (t = 0).
        step() and run() do it if needed; calling it again does nothing."""
        check(lib.ifpm_scene_start(self.handle))

    def step(self):
        """Advance one time step dt; writes no output. Error(EDOM) if the field diverged."""
        check(lib.ifpm_scene_step(self.handle))

    def run(self, progress=None):
        """Step to t_end, writing the files of [output]. ``progress(step, total_steps, t)`` is
        called after every step. An exception it raises (KeyboardInterrupt included) stops the
        run after that step (ifpm_scene_stop) and is raised here; a later run() goes on."""
        where = "Scene.run"
        handle = self.handle
        if progress is None:
            check(lib.ifpm_scene_run(handle, None, None))
            return
        if not callable(progress):
            raise Error(EINVAL, f"{where}: progress is {progress!r}, must be callable or None")
        raised = []

        # A Python exception must not unwind through C: keep it, stop the run, raise it after.
        def report(step, total_steps, t, _user):
            try:
                progress(step, total_steps, t)
            except BaseException as error:  # KeyboardInterrupt too
                raised.append(error)
                lib.ifpm_scene_stop(handle)

        callback = scene_progress_t(report)  # this local keeps it alive while C may call it
        status = lib.ifpm_scene_run(handle, callback, None)
        if raised:
            raise raised[0]
        check(status)

    def write_output(self):
        """Write the current state to the files of [output] (nothing if it names none)."""
        check(lib.ifpm_scene_write_output(self.handle))

    # ---- state --------------------------------------------------------------------------

    @property
    def started(self):
        return bool(lib.ifpm_scene_started(self.handle))

    @property
    def dim(self):
        return lib.ifpm_scene_dim(self.handle)

    @property
    def size(self):
        """Number of particles (0 until started)."""
        return lib.ifpm_scene_size(self.handle)

    @property
    def time(self):
        """The time reached."""
        return lib.ifpm_scene_time(self.handle)

    @property
    def dt(self):
        """The time step, shortened so that equal steps reach t_end (0 until started)."""
        return lib.ifpm_scene_dt(self.handle)

    @property
    def steps_taken(self):
        return lib.ifpm_scene_steps_taken(self.handle)

    @property
    def total_steps(self):
        """Steps from 0 to t_end (0 until started)."""
        return lib.ifpm_scene_total_steps(self.handle)

    @property
    def laplacian(self):
        """How diffusion's Laplacian is formed: "positive", "brookshaw" or "div_grad"; ""
        without diffusion."""
        return lib.ifpm_scene_laplacian(self.handle).decode()

    @property
    def laplacian_inconsistent(self):
        """Particles whose positive-stencil Laplacian is not exact for quadratics."""
        return lib.ifpm_scene_laplacian_inconsistent(self.handle)

    @property
    def step_seconds(self):
        """Wall-clock seconds spent stepping so far, output excluded."""
        return lib.ifpm_scene_step_seconds(self.handle)

    @property
    def setup_seconds(self):
        """Wall-clock seconds start() took (0 until started)."""
        return lib.ifpm_scene_setup_seconds(self.handle)

    def exchanged_bytes(self):
        """Bytes this process received from the others when distributed (ifpm.mpi.distribute):
        (during start(), during the steps and rhs() since); (0, 0) on one process."""
        setup, step = ctypes.c_size_t(0), ctypes.c_size_t(0)
        check(lib.ifpm_scene_exchanged_bytes(self.handle, ctypes.byref(setup), ctypes.byref(step)))
        return setup.value, step.value

    @property
    def has_exact(self):
        """True if the scene gives an exact solution (output.exact)."""
        return bool(lib.ifpm_scene_has_exact(self.handle))

    # ---- results (a started scene; Error(ESTATE) before) ----------------------------------

    def field(self):
        """The field u, (n,) float64 in particle order; Error(EINVAL) for a flow."""
        u = np.empty(self.size)
        check(lib.ifpm_scene_get_field(self.handle, u))
        return u

    def positions(self):
        """The particle positions, (n, dim) float64."""
        n, dim = self.size, self.dim
        x = np.empty(n * dim)
        check(lib.ifpm_scene_get_positions(self.handle, x))
        return x.reshape(n, dim)

    def velocity(self):
        """A flow's velocities, (n, dim) float64; Error(EINVAL) for a scene that is not a flow
        (no [flow] section)."""
        n, dim = self.size, self.dim
        v = np.empty(n * dim)
        check(lib.ifpm_scene_get_velocity(self.handle, v))
        return v.reshape(n, dim)

    def pressure(self):
        """A flow's pressures from its equation of state, (n,) float64 (0 without [effects]
        pressure); Error(EINVAL) for a scene that is not a flow."""
        p = np.empty(self.size)
        check(lib.ifpm_scene_get_pressure(self.handle, p))
        return p

    def density(self):
        """A flow's densities, (n,) float64; Error(EINVAL) for a scene that is not a flow."""
        rho = np.empty(self.size)
        check(lib.ifpm_scene_get_density(self.handle, rho))
        return rho

    def regions(self):
        """Each particle's region, (n,) uint32: SCENE_REGION_INTERIOR, SCENE_REGION_BOUNDARY
        (the band [boundary] sets) or SCENE_REGION_NEXT_TO_BOUNDARY."""
        region = np.empty(self.size, dtype=np.uintc)
        check(lib.ifpm_scene_get_regions(self.handle, region))
        return region.astype(np.uint32, copy=False)

    def exact(self):
        """output.exact at the particles at the current time, (n,) float64; Error(EINVAL)
        for a scene without it."""
        u_exact = np.empty(self.size)
        check(lib.ifpm_scene_get_exact(self.handle, u_exact))
        return u_exact

    def rhs(self):
        """du/dt of the current field at the current time, (n,) float64 (0 where [boundary]
        sets the value). Counts in effect_stats() like one stage of a step. Error(EINVAL) for a
        flow."""
        dudt = np.empty(self.size)
        check(lib.ifpm_scene_rhs(self.handle, dudt))
        return dudt

    def errors(self):
        """(l2, linf, next_to_boundary_linf) of the field against output.exact, relative to
        max |exact| (absolute where it is 0)."""
        l2, linf, next_to_boundary = ctypes.c_double(), ctypes.c_double(), ctypes.c_double()
        check(lib.ifpm_scene_errors(self.handle, ctypes.byref(l2), ctypes.byref(linf),
                                    ctypes.byref(next_to_boundary)))
        return l2.value, linf.value, next_to_boundary.value

    def flow_errors(self, pressure=True):
        """A flow's (l1_velocity, linf_velocity, l1_pressure) against its [exact] expressions,
        PySPH's definitions; l1_pressure is None with pressure=False (a flow without [exact] p).
        Error(EINVAL) for a scene that is not a flow or lacks the expressions."""
        l1, linf, l1_p = ctypes.c_double(), ctypes.c_double(), ctypes.c_double()
        check(lib.ifpm_scene_flow_errors(self.handle, ctypes.byref(l1), ctypes.byref(linf),
                                         ctypes.byref(l1_p) if pressure else None))
        return l1.value, linf.value, l1_p.value if pressure else None

    # ---- effects ------------------------------------------------------------------------

    def has_effect(self, effect):
        """True if the scene has effect, a SCENE_* constant or a name of SCENE_EFFECTS
        ("boundary": a [boundary] condition)."""
        return bool(lib.ifpm_scene_has_effect(self.handle, _effect(effect, "Scene.has_effect")))

    def effect_stats(self, effect):
        """(gradient_applications, laplacian_applications, seconds) spent on effect (as for
        has_effect()) since the scene started."""
        gradients, laplacians, seconds = ctypes.c_size_t(), ctypes.c_size_t(), ctypes.c_double()
        check(lib.ifpm_scene_effect_stats(self.handle, _effect(effect, "Scene.effect_stats"),
                                          ctypes.byref(gradients), ctypes.byref(laplacians),
                                          ctypes.byref(seconds)))
        return gradients.value, laplacians.value, seconds.value

    def effect_evaluations(self, effect):
        """How many times effect (as for has_effect()) was evaluated since the scene started:
        once per stage for a term, once per imposition for the boundary; 0 for an effect the
        scene does not have."""
        evaluations = ctypes.c_size_t()
        check(lib.ifpm_scene_effect_evaluations(self.handle, _effect(effect, "Scene.effect_evaluations"),
                                                ctypes.byref(evaluations)))
        return evaluations.value

    def operation_counts(self):
        """The work done since the scene started, counted exactly (all 0 before): a dict of
        approximator_builds, laplacian_stencil_builds, rhs_evaluations, gradient_applications,
        laplacian_applications, stencil_applications, source_evaluations and
        boundary_impositions, as ifpm_scene_counts in ifpm_scene.h defines them."""
        counts = SceneCountsStruct()
        check(lib.ifpm_scene_operation_counts(self.handle, ctypes.byref(counts)))
        return {name: getattr(counts, name) for name, _ in SceneCountsStruct._fields_}

    def __repr__(self):
        if self.closed:
            return "<ifpm.Scene closed>"
        return (f"<ifpm.Scene dim={self.dim} method={self.get('scene.method')} n={self.size} "
                f"t={self.time:g} steps={self.steps_taken}/{self.total_steps}>")


def _require_scene_engine(where):
    if not HAS_SCENE:
        raise Error(EINVAL, f"{where}: this libifpm has no scene engine")


def _require_str(value, where, name):
    if not isinstance(value, str):
        raise Error(EINVAL, f"{where}: {name} is {value!r}, must be a str")
    return value


def _encode(text, where, name, encode=str.encode):
    """text as bytes for a const char *; a NUL inside would silently cut it short in C."""
    if "\0" in text:
        raise Error(EINVAL, f"{where}: {name} contains a NUL character")
    return encode(text)


def _key_value(key, value, where):
    """A key and its value as bytes; None becomes "", which removes an optional key."""
    key_bytes = _encode(_require_str(key, where, "key"), where, "key")
    if value is None:
        value = ""
    if not isinstance(value, str):
        raise Error(EINVAL, f"{where}: value of {key!r} is {value!r}, must be a str as a file writes it")
    return key_bytes, _encode(value, where, f"value of {key!r}")


def _effect(effect, where):
    """An effect's number from a SCENE_* constant or a name of SCENE_EFFECTS."""
    if isinstance(effect, str):
        if effect not in SCENE_EFFECTS:
            raise Error(EINVAL, f"{where}: unknown effect {effect!r} ({', '.join(SCENE_EFFECTS)})")
        return SCENE_EFFECTS.index(effect)
    try:
        number = operator.index(effect)
    except TypeError:
        raise Error(EINVAL,
                    f"{where}: effect is {effect!r}, must be a SCENE_* constant or a name") from None
    # Checked here: a C int cannot hold every Python int, and has_effect() gives 0 for any unknown one.
    if not 0 <= number < SCENE_EFFECT_COUNT:
        raise Error(EINVAL, f"{where}: unknown effect {number} (0 to {SCENE_EFFECT_COUNT - 1})")
    return number
