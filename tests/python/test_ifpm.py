"""Tests of the Python package ifpm against the paper's tables and the C library itself.

Run by meson (suite 'python'), which sets IFPM_LIBRARY, PYTHONPATH, IFPM_REFERENCE (the C
reference program) and IFPM_EXPECTED_VERSION. Besides unittest's summary, each case prints a
cmocka-style "[       OK ] name" line, which the project's test summary counts.
"""
import ctypes
import math
import os
import pathlib
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import unittest

import numpy as np

import ifpm

# The paper's Tables 1 and 2 (PAPER.md): 10 particles in [0, 10], Voronoi volumes, h = 1.
PAPER_X = np.array([0.3770, 2.3160, 3.9550, 4.8890, 6.2410, 6.7910, 7.9620, 8.8520, 9.1330, 9.8800])
TABLE1_SPH = [0.8977, 1.2028, 1.1022, 1.0648, 1.0745, 1.0971, 0.9539, 1.0076, 0.9476, 0.5817]
TABLE2_SPH = [0.3386, 2.8021, 4.5517, 5.0218, 6.8541, 7.3309, 7.6692, 8.8754, 8.5581, 5.5330]
SOURCE_ROOT = pathlib.Path(__file__).resolve().parents[2]
INCLUDE_DIR = SOURCE_ROOT / "include" / "ifpm"
PACKAGE_PARENT = pathlib.Path(ifpm.__file__).resolve().parents[1]  # the directory holding ifpm/

# FPM and IFPM reproduce constant and linear fields up to rounding: a few eps of the values (<= 10).
EXACT_TOL = 1e-13


def cubic_spline_1d(r, h):
    """Monaghan's cubic spline in 1D (PAPER.md) and its derivative, written out independently."""
    a, q = 2.0 / (3.0 * h), abs(r) / h
    if q < 1:
        w, dw_dq = a * (1 - 1.5 * q**2 + 0.75 * q**3), a * (-3 * q + 2.25 * q**2)
    elif q < 2:
        w, dw_dq = a * 0.25 * (2 - q) ** 3, -a * 0.75 * (2 - q) ** 2
    else:
        w, dw_dq = 0.0, 0.0
    return w, dw_dq / h * math.copysign(1.0, r)


def paper_particles():
    particles = ifpm.Particles(PAPER_X)
    particles.voronoi1d(0.0, 10.0)
    return particles


class PaperTables(unittest.TestCase):
    def setUp(self):
        self.particles = paper_particles()
        self.kernel = ifpm.Kernel("cubic_spline", 1, 1.0)

    def tearDown(self):
        self.particles.close()
        self.kernel.close()

    def approximate(self, method, f):
        with ifpm.Approximator(method, self.particles, kernel=self.kernel) as approx:
            return approx.apply(f)

    def test_voronoi_volumes(self):
        x = PAPER_X
        expected = np.concatenate([[(x[0] + x[1]) / 2], (x[2:] - x[:-2]) / 2, [10 - (x[-2] + x[-1]) / 2]])
        # The library takes differences of midpoints: rounding of a few eps * 10 (the domain).
        rounding = 4 * np.finfo(float).eps * 10
        np.testing.assert_allclose(self.particles.volumes, expected, rtol=0, atol=rounding)

    def test_table1_sph_column(self):
        value, _ = self.approximate("sph", np.ones(10))
        np.testing.assert_array_equal(np.round(value, 4), TABLE1_SPH)

    def test_table2_sph_column(self):
        value, _ = self.approximate("sph", PAPER_X)
        np.testing.assert_array_equal(np.round(value, 4), TABLE2_SPH)

    def test_fpm_and_ifpm_reproduce_constant_and_linear_fields(self):
        for method in ("fpm", "ifpm"):
            with self.subTest(method=method):
                value, grad = self.approximate(method, np.ones(10))
                np.testing.assert_allclose(value, 1.0, rtol=0, atol=EXACT_TOL)
                np.testing.assert_allclose(grad, 0.0, rtol=0, atol=EXACT_TOL)
                value, grad = self.approximate(method, PAPER_X)
                np.testing.assert_allclose(value, PAPER_X, rtol=0, atol=EXACT_TOL)
                np.testing.assert_allclose(grad, 1.0, rtol=0, atol=EXACT_TOL)

    def test_ifpm_needs_no_kernel(self):
        with ifpm.Approximator("ifpm", self.particles) as approx:
            value, grad = approx.apply(3 * PAPER_X - 2)
        np.testing.assert_allclose(value, 3 * PAPER_X - 2, rtol=0, atol=3 * EXACT_TOL)
        np.testing.assert_allclose(grad, 3.0, rtol=0, atol=3 * EXACT_TOL)


class AgainstCReference(unittest.TestCase):
    """A seeded random 2D set through Python and through the C program reference.c."""

    def test_random_2d_set_matches_c(self):
        reference = os.environ.get("IFPM_REFERENCE")
        if not reference:
            self.skipTest("IFPM_REFERENCE is not set (meson test sets it)")
        rng = np.random.default_rng(20240611)
        n, dim = 300, 2
        x = rng.random((n, dim))
        volumes = (0.5 + rng.random(n)) / n
        f = np.sin(3 * x[:, 0]) * np.cos(2 * x[:, 1]) + x[:, 0] * x[:, 1]
        h = 1.2 / math.sqrt(n)
        expected = run_reference(reference, x, volumes, f, h)

        particles = ifpm.Particles(x, volumes=volumes)
        kernel = ifpm.Kernel("cubic_spline", dim, h)
        for method in ifpm.APPROX_TYPES:
            with self.subTest(method=method), ifpm.Approximator(method, particles, kernel=kernel) as approx:
                value, grad = approx.apply(f)
                cond, flags = approx.diagnostics()
                ref = expected[method]
                scale = max(1.0, np.abs(ref[:, : dim + 1]).max())
                np.testing.assert_allclose(value, ref[:, 0], rtol=0, atol=1e-14 * scale)
                np.testing.assert_allclose(grad, ref[:, 1 : dim + 1], rtol=0, atol=1e-14 * scale)
                np.testing.assert_allclose(cond, ref[:, dim + 1], rtol=1e-14)
                np.testing.assert_array_equal(flags, ref[:, dim + 2].astype(np.uint32))
                self.assertEqual(approx.count_flagged, np.count_nonzero(flags))


def run_reference(program, x, volumes, f, h):
    """Runs reference.c; returns {method: (n, dim + 3) array of value, grad, cond, flags}."""
    n, dim = x.shape
    with tempfile.TemporaryDirectory() as tmp:
        input_path, output_path = os.path.join(tmp, "input.txt"), os.path.join(tmp, "output.txt")
        with open(input_path, "w") as out:
            out.write(f"{dim} {n} {h!r}\n")  # repr round-trips a float exactly
            for point, volume, value in zip(x, volumes, f):
                out.write(" ".join(repr(float(c)) for c in (*point, volume, value)) + "\n")
        subprocess.run([program, input_path, output_path], check=True, timeout=30)
        with open(output_path) as result:
            lines = result.read().split("\n")
    results = {}
    for block in range(3):
        start = block * (n + 1)
        rows = [[float(word) for word in line.split()] for line in lines[start + 1 : start + 1 + n]]
        results[lines[start]] = np.array(rows)
    return results


class Errors(unittest.TestCase):
    """Every status code surfaces as ifpm.Error with its code and a message naming the argument."""

    def assertError(self, code, fragments, call, *args, **kwargs):
        with self.assertRaises(ifpm.Error) as caught:
            call(*args, **kwargs)
        self.assertEqual(caught.exception.code, code, caught.exception.message)
        for fragment in fragments:
            self.assertIn(fragment, caught.exception.message)
        return caught.exception

    def test_einval(self):
        self.assertError(ifpm.EINVAL, ['unknown kernel "cubic"'], ifpm.Kernel, "cubic", 1, 1.0)
        self.assertError(ifpm.EINVAL, ["dim is 0"], ifpm.Kernel, "cubic_spline", 0, 1.0)
        self.assertError(ifpm.EINVAL, ["dim is 4"], ifpm.Kernel, "cubic_spline", 4, 1.0)
        self.assertError(ifpm.EINVAL, ["dim is -1"], ifpm.Kernel, "cubic_spline", -1, 1.0)
        self.assertError(ifpm.EINVAL, ["h is 0"], ifpm.Kernel, "cubic_spline", 1, 0.0)
        self.assertError(ifpm.EINVAL, ["h is -1"], ifpm.Kernel, "cubic_spline", 1, -1.0)
        self.assertError(ifpm.EINVAL, ["h is nan"], ifpm.Kernel, "cubic_spline", 1, float("nan"))
        self.assertError(ifpm.EINVAL, ["dim is 4"], ifpm.Particles, np.zeros((3, 4)))
        self.assertError(ifpm.EINVAL, ["n is 0"], ifpm.Particles, np.zeros((0, 2)))
        self.assertError(ifpm.EINVAL, ["x has shape (2, 2, 2)"], ifpm.Particles, np.zeros((2, 2, 2)))
        self.assertError(ifpm.EINVAL, ["x is complex"], ifpm.Particles, np.ones(3) * 1j)
        self.assertError(ifpm.EINVAL, ["x is not an array of numbers"], ifpm.Particles, ["a", "b"])
        particles = paper_particles()
        kernel = ifpm.Kernel("cubic_spline", 1, 1.0)
        self.assertError(ifpm.EINVAL, ['unknown method "spline"'], ifpm.Approximator, "spline",
                         particles, kernel=kernel)
        self.assertError(ifpm.EINVAL, ["k is NULL", "sph needs a kernel"], ifpm.Approximator, "sph",
                         particles)
        self.assertError(ifpm.EINVAL, ["particles is ndarray"], ifpm.Approximator, "sph", PAPER_X,
                         kernel=kernel)
        self.assertError(ifpm.EINVAL, ["COND_MAX = 0.5"], ifpm.Approximator, "fpm", particles, kernel=kernel,
                         cond_max=0.5)
        self.assertError(ifpm.EINVAL, ["THREADS = 1.5"], ifpm.Approximator, "fpm", particles, kernel=kernel,
                         threads=1.5)
        approx = ifpm.Approximator("fpm", particles, kernel=kernel)
        self.assertError(ifpm.EINVAL, ["ORDER = 2"], approx.set_param, ifpm.PARAM_ORDER, 2)
        self.assertError(ifpm.EINVAL, ["STRICT = 2"], approx.set_param, "strict", 2)
        self.assertError(ifpm.EINVAL, ["unknown parameter key 99"], approx.get_param, 99)
        self.assertError(ifpm.EINVAL, ["unknown parameter 'colour'"], approx.get_param, "colour")
        self.assertError(ifpm.EINVAL, ["p has dim 2, must be 1"], ifpm.Particles(np.eye(2)).voronoi1d, 0, 1)
        self.assertError(ifpm.EINVAL, ["f has shape (10, 1)"], approx.apply, np.ones((10, 1)))

    def test_edom(self):
        x = np.zeros((5, 3))
        x[4, 2] = np.nan
        self.assertError(ifpm.EDOM, ["ifpm_particles_set_positions", "x[3*4+2] is NaN"], ifpm.Particles, x)
        particles = ifpm.Particles(PAPER_X)
        one_empty = np.where(np.arange(10) == 3, 0.0, 1.0)
        self.assertError(ifpm.EDOM, ["v[3] is 0"], setattr, particles, "volumes", one_empty)
        self.assertError(ifpm.EDOM, ["v[0] is -1"], setattr, particles, "volumes", -np.ones(10))
        self.assertError(ifpm.EDOM, ["v is 0"], particles.set_uniform_volume, 0.0)
        self.assertError(ifpm.EDOM, ["x[4] = 6.241 lies outside [0, 5]"], particles.voronoi1d, 0.0, 5.0)
        np.testing.assert_array_equal(particles.volumes, 1.0)  # nothing written on failure
        approx = ifpm.Approximator("ifpm", particles)
        f = PAPER_X.copy()
        f[2] = np.nan
        self.assertError(ifpm.EDOM, ["ifpm_approx_apply", "f[2] is NaN"], approx.apply, f)
        f[2] = -np.inf
        self.assertError(ifpm.EDOM, ["f[2] is Inf"], approx.apply, f)
        kernel = ifpm.Kernel("gaussian", 2, 1.0)
        self.assertError(ifpm.EDOM, ["ifpm_kernel_eval", "r[1] is Inf"], kernel.eval, [0.0, np.inf])

    def test_ebadlen(self):
        particles_2d = ifpm.Particles(np.eye(3)[:, :2])
        kernel_1d = ifpm.Kernel("cubic_spline", 1, 1.0)
        self.assertError(ifpm.EBADLEN, ["kernel has dim 1, particles have dim 2"], ifpm.Approximator, "fpm",
                         particles_2d, kernel=kernel_1d)
        approx = ifpm.Approximator("fpm", paper_particles(), kernel=kernel_1d)
        self.assertError(ifpm.EBADLEN, ["f has 9 values, expected 10"], approx.apply, np.ones(9))
        self.assertError(ifpm.EBADLEN, ["ifpm_approx_init", "particles have dim 2, approximator 1"],
                         approx.init, particles_2d)
        self.assertEqual(approx.n, 10)  # the previous plan is kept
        self.assertError(ifpm.EBADLEN, ["v has 2 values, expected 3"], setattr, particles_2d, "volumes",
                         [1, 1])
        self.assertError(ifpm.EBADLEN, ["x has shape (3, 3)"], setattr, particles_2d, "positions", np.eye(3))
        kernel_2d = ifpm.Kernel("cubic_spline", 2, 1.0)
        self.assertError(ifpm.EBADLEN, ["r has 1 coordinates"], kernel_2d.eval, [0.5])

    def test_estate_from_the_c_library(self):
        # Approximator always initialises, so apply-before-init is only reachable through ifpm.lib.
        lib = ifpm.lib
        raw = lib.ifpm_approx_alloc(lib.ifpm_approx_type_by_name(b"ifpm"), 1, None)
        self.assertTrue(raw)
        try:
            self.assertEqual(lib.ifpm_approx_size(raw), 0)
            status = lib.ifpm_approx_apply(raw, np.ones(3), None, None)
            self.assertEqual(status, ifpm.ESTATE)
            error = self.assertError(ifpm.ESTATE, ["ifpm_approx_apply: apply before ifpm_approx_init"],
                                     ifpm.check, status)
            self.assertIn("IFPM_ESTATE", str(error))
            cond = np.empty(3)
            self.assertEqual(lib.ifpm_approx_diagnostics(raw, cond, None), ifpm.ESTATE)
        finally:
            lib.ifpm_approx_free(raw)

    def test_estate_after_close(self):
        approx = ifpm.Approximator("ifpm", paper_particles())
        approx.close()
        self.assertError(ifpm.ESTATE, ["Approximator: used after close()"], approx.apply, PAPER_X)
        particles = paper_particles()
        particles.close()
        self.assertError(ifpm.ESTATE, ["Particles: used after close()"], ifpm.Approximator, "ifpm", particles)

    def test_esing_strict_isolated_particles(self):
        particles = ifpm.Particles(np.array([0.0, 10.0]))
        kernel = ifpm.Kernel("cubic_spline", 1, 1.0)
        self.assertError(ifpm.ESING, ["ifpm_approx_init", "strict mode: particle 0 is degenerate for fpm"],
                         ifpm.Approximator, "fpm", particles, kernel=kernel, strict=True)
        # Without strict the same set is planned, and both particles are flagged.
        with ifpm.Approximator("fpm", particles, kernel=kernel) as approx:
            cond, flags = approx.diagnostics()
            self.assertEqual(approx.count_flagged, 2)
            np.testing.assert_array_equal(flags, ifpm.FLAG_ISOLATED | ifpm.FLAG_REDUCED_ORDER)
            self.assertEqual(ifpm.flag_names(flags[0]), ["REDUCED_ORDER", "ISOLATED"])
            value, grad = approx.apply([2.0, 5.0])  # an isolated particle keeps its value
            np.testing.assert_array_equal(value, [2.0, 5.0])
            np.testing.assert_array_equal(grad, 0.0)
        # A failed strict init keeps the previous plan.
        approx = ifpm.Approximator("fpm", paper_particles(), kernel=kernel, strict=True)
        self.assertError(ifpm.ESING, ["particle 0"], approx.init, particles)
        self.assertEqual(approx.n, 10)
        np.testing.assert_allclose(approx.apply(PAPER_X)[0], PAPER_X, rtol=0, atol=EXACT_TOL)

    def test_error_handler_prototype(self):
        seen = []
        handler = ifpm._library.error_handler_t(lambda reason, file, line, code: seen.append((reason, code)))
        previous = ifpm.lib.ifpm_set_error_handler(handler)
        try:
            self.assertRaises(ifpm.Error, ifpm.Kernel, "cubic_spline", 1, -2.0)
        finally:
            ours = ifpm.lib.ifpm_set_error_handler(previous if previous else None)
        self.assertEqual(ifpm._library.address(ours), ifpm._library.address(handler))
        self.assertEqual(seen, [(b"ifpm_kernel_alloc: h is -2, must be finite and > 0", ifpm.EINVAL)])

    def test_enomem_from_a_null_allocation(self):
        # Allocators return no code; the package tells ENOMEM from EINVAL by the message.
        self.assertFalse(ifpm.lib.ifpm_particles_alloc(1, 2**62))
        error = ifpm.errors.error_from_null()
        self.assertEqual(error.code, ifpm.ENOMEM)
        self.assertEqual(error.message, f"ifpm_particles_alloc: n = {2**62} is too large")
        self.assertFalse(ifpm.lib.ifpm_particles_alloc(1, 0))
        self.assertEqual(ifpm.errors.error_from_null().code, ifpm.EINVAL)

    def test_strerror_and_constants(self):
        self.assertEqual(ifpm.strerror(ifpm.SUCCESS), "success")
        self.assertEqual(ifpm.strerror(ifpm.ESING), ifpm.lib.ifpm_strerror(5).decode())
        self.assertEqual(ifpm.strerror(99), "unknown error")
        expected = {"SUCCESS": 0, "EINVAL": 1, "EDOM": 2, "EBADLEN": 3, "ENOMEM": 4, "ESING": 5, "ESTATE": 6,
                    "FLAG_OK": 0, "FLAG_ILL_CONDITIONED": 1, "FLAG_STENCIL_REPAIRED": 2,
                    "FLAG_REDUCED_ORDER": 4, "FLAG_ISOLATED": 8, "PARAM_ORDER": 1, "PARAM_COND_MAX": 2,
                    "PARAM_THREADS": 3, "PARAM_STRICT": 4}
        for name, value in expected.items():
            self.assertEqual(getattr(ifpm, name), value, name)
            self.assertEqual(getattr(ifpm, "IFPM_" + name), value, name)


class Objects(unittest.TestCase):
    def test_particles_round_trip(self):
        x = np.arange(12.0).reshape(4, 3)
        with ifpm.Particles(x, volumes=[1, 2, 3, 4]) as particles:
            self.assertEqual((particles.dim, particles.n, len(particles)), (3, 4, 4))
            positions = particles.positions
            np.testing.assert_array_equal(positions, x)
            positions[0, 0] = 100.0  # a copy: the set is unchanged
            np.testing.assert_array_equal(particles.positions, x)
            np.testing.assert_array_equal(particles.volumes, [1, 2, 3, 4])
            particles.set_uniform_volume(0.25)
            np.testing.assert_array_equal(particles.volumes, 0.25)
            particles.positions = x[::-1]  # a non-contiguous view is accepted
            np.testing.assert_array_equal(particles.positions, x[::-1])
        one_d = ifpm.Particles([3.0, 1.0])
        self.assertEqual(one_d.positions.shape, (2, 1))
        self.assertEqual(one_d.dim, 1)

    def test_kernel_properties_and_eval(self):
        with ifpm.Kernel("cubic_spline", 1, 0.5) as kernel:
            self.assertEqual((kernel.name, kernel.dim, kernel.h, kernel.support),
                             ("cubic_spline", 1, 0.5, 1.0))
            for r in (0.0, 0.1, -0.3, 0.5, 0.75, -0.9, 1.0, 1.3):
                w, grad = kernel.eval(r)
                expected_w, expected_grad = cubic_spline_1d(r, 0.5)
                self.assertAlmostEqual(w, expected_w, delta=1e-15)
                self.assertEqual(grad.shape, (1,))
                self.assertAlmostEqual(grad[0], expected_grad, delta=1e-14)
            w, grad = kernel.eval([[0.1], [0.7]])
            self.assertEqual((w.shape, grad.shape), ((2,), (2, 1)))
            self.assertAlmostEqual(w[1], cubic_spline_1d(0.7, 0.5)[0], delta=1e-15)
        kernel = ifpm.Kernel("wendland_c2", 3, 1.0)
        w, grad = kernel.eval([0.3, -0.2, 0.1])
        self.assertGreater(w, 0)
        self.assertTrue(np.all(np.sign(grad) == [-1, 1, -1]))  # W decreases away from 0
        self.assertEqual(kernel.eval([2.0, 0.0, 0.0])[0], 0.0)

    def test_type_names_match_the_c_type_objects(self):
        self.assertEqual(ifpm.KERNEL_TYPES, ("cubic_spline", "quintic_spline", "wendland_c2", "gaussian"))
        self.assertEqual(ifpm.APPROX_TYPES, ("sph", "fpm", "ifpm"))
        address = ifpm._library.address
        for name, exported in ifpm._library.KERNEL_TYPE_OBJECTS.items():
            self.assertEqual(address(ifpm.lib.ifpm_kernel_type_by_name(name.encode())), address(exported))
            self.assertEqual(ifpm.Kernel(name, 2, 1.0).name, name)
        for name, exported in ifpm._library.APPROX_TYPE_OBJECTS.items():
            self.assertEqual(address(ifpm.lib.ifpm_approx_type_by_name(name.encode())), address(exported))

    def test_approximator_parameters_and_diagnostics(self):
        particles = paper_particles()
        kernel = ifpm.Kernel("cubic_spline", 1, 1.0)
        approx = ifpm.Approximator("fpm", particles, kernel=kernel, cond_max=1e6, threads=1, strict=True)
        self.assertEqual((approx.name, approx.dim, approx.n), ("fpm", 1, 10))
        self.assertIs(approx.kernel, kernel)
        self.assertEqual(approx.get_param("cond_max"), 1e6)
        self.assertEqual(approx.get_param(ifpm.PARAM_THREADS), 1.0)
        self.assertEqual(approx.get_param("strict"), 1.0)
        self.assertEqual(approx.get_param("order"), 1.0)
        approx.set_param("strict", False)
        self.assertEqual(approx.get_param(ifpm.IFPM_PARAM_STRICT), 0.0)
        self.assertGreater(approx.stencil_entries, 10)  # every particle sees itself and more
        cond, flags = approx.diagnostics()
        self.assertEqual((cond.shape, cond.dtype, flags.shape, flags.dtype),
                         ((10,), np.float64, (10,), np.uint32))
        self.assertTrue(np.all(cond >= 1) and np.all(np.isfinite(cond)))
        np.testing.assert_array_equal(flags, ifpm.FLAG_OK)
        self.assertEqual(approx.count_flagged, 0)
        value, grad = approx.apply(PAPER_X)
        self.assertEqual((value.shape, grad.shape), ((10,), (10, 1)))

    def test_init_after_the_particles_move(self):
        rng = np.random.default_rng(7)
        x = rng.random((50, 2))
        particles = ifpm.Particles(x)
        approx = ifpm.Approximator("ifpm", particles)
        moved = 100.0 + 3.0 * x[:, ::-1]
        particles.positions = moved
        approx.init(particles)
        f = 2.0 * moved[:, 0] - moved[:, 1]
        value, grad = approx.apply(f)
        np.testing.assert_allclose(value, f, rtol=0, atol=1e-11)  # |f| ~ 300: a few ulps of the fit
        np.testing.assert_allclose(grad, np.tile([2.0, -1.0], (50, 1)), rtol=0, atol=1e-10)

    def test_with_closes_and_close_is_idempotent(self):
        with ifpm.Particles(PAPER_X) as particles, ifpm.Kernel("cubic_spline", 1, 1.0) as kernel:
            with ifpm.Approximator("sph", particles, kernel=kernel) as approx:
                self.assertFalse(approx.closed)
            self.assertTrue(approx.closed)
        self.assertTrue(particles.closed and kernel.closed)
        for obj in (approx, particles, kernel):
            obj.close()  # a second close is harmless
            self.assertIn("closed", repr(obj))
            with self.assertRaises(ifpm.Error) as caught:
                obj.handle
            self.assertEqual(caught.exception.code, ifpm.ESTATE)

    def test_kernel_may_be_closed_while_in_use(self):
        # The approximator keeps its own copy of the kernel (API.md).
        particles = paper_particles()
        kernel = ifpm.Kernel("cubic_spline", 1, 1.0)
        approx = ifpm.Approximator("sph", particles, kernel=kernel)
        kernel.close()
        particles.close()
        np.testing.assert_array_equal(np.round(approx.apply(np.ones(10))[0], 4), TABLE1_SPH)

    def test_version(self):
        version = ifpm.version()
        self.assertRegex(version, r"^\d+\.\d+\.\d+$")
        self.assertEqual(ifpm.__version__, version)
        expected = os.environ.get("IFPM_EXPECTED_VERSION")
        if not expected:
            self.skipTest("IFPM_EXPECTED_VERSION is not set (meson test sets it)")
        self.assertEqual(version, expected)


class LibrarySearch(unittest.TestCase):
    """How the package finds libifpm.so (ifpm/_library.py), each in a fresh interpreter."""

    def run_import(self, pythonpath, **variables):
        env = {key: value for key, value in os.environ.items()
               if key not in ("IFPM_LIBRARY", "IFPM_BUILD_DIR")}
        env.update(variables, PYTHONPATH=pythonpath, PYTHONDONTWRITEBYTECODE="1")
        return subprocess.run([sys.executable, "-c", "import ifpm; print(ifpm.library_path)"], env=env,
                              capture_output=True, text=True, timeout=30)

    def test_build_dir_variable(self):
        built = pathlib.Path(ifpm.library_path).resolve()
        build_dir = built.parent.parent  # <build>/src/libifpm.so*
        if not (build_dir / "src" / "libifpm.so").exists():
            self.skipTest(f"{ifpm.library_path} is not in a meson build tree")
        result = self.run_import(str(PACKAGE_PARENT), IFPM_BUILD_DIR=str(build_dir))
        self.assertEqual(result.returncode, 0, result.stderr)
        self.assertEqual(result.stdout.strip(), str(build_dir / "src" / "libifpm.so"))

    def test_installed_layout(self):
        # PREFIX/lib/python3/dist-packages/ifpm finds PREFIX/lib/<multiarch or nothing>/libifpm.so.0.
        with tempfile.TemporaryDirectory() as prefix:
            package = pathlib.Path(prefix, "lib", "python3", "dist-packages")
            shutil.copytree(PACKAGE_PARENT / "ifpm", package / "ifpm")
            libdir = pathlib.Path(prefix, "lib", sysconfig.get_config_var("MULTIARCH") or "")
            libdir.mkdir(parents=True, exist_ok=True)
            (libdir / "libifpm.so.0").symlink_to(pathlib.Path(ifpm.library_path).resolve())
            result = self.run_import(str(package))
        self.assertEqual(result.returncode, 0, result.stderr)
        self.assertEqual(result.stdout.strip(), str(libdir / "libifpm.so.0"))

    def test_bad_library_variable_is_a_clear_import_error(self):
        result = self.run_import(str(PACKAGE_PARENT), IFPM_LIBRARY="/nonexistent/libifpm.so")
        self.assertNotEqual(result.returncode, 0)
        self.assertIn("ImportError: ifpm: cannot load IFPM_LIBRARY=/nonexistent/libifpm.so", result.stderr)


class MatchesTheHeaders(unittest.TestCase):
    """Every IFPM_API function of include/ifpm/*.h has a prototype of the same shape, and every
    enum constant is exported with its value (one declaration per line, STYLE.md)."""

    SCALARS = {"int": ctypes.c_int, "unsigned": ctypes.c_uint, "unsigned int": ctypes.c_uint,
               "double": ctypes.c_double, "size_t": ctypes.c_size_t,
               "ifpm_param": ctypes.c_int, "ifpm_scene_effect": ctypes.c_int}  # enums are int

    @classmethod
    def setUpClass(cls):
        text = ""
        for header in sorted(INCLUDE_DIR.glob("*.h")) + sorted(INCLUDE_DIR.glob("*.h.in")):
            text += re.sub(r"/\*.*?\*/|//[^\n]*", " ", header.read_text(), flags=re.S)
        cls.functions = {name: (result, arguments) for result, name, arguments in
                         re.findall(r"IFPM_API\s+(?!extern)([^;(]*?)\b(ifpm_\w+)\s*\(([^)]*)\)\s*;", text)}
        cls.constants = dict(re.findall(r"\b(IFPM_[A-Z0-9_]+)\s*=\s*([^,}]+)", text))

    def c_type(self, declaration, named):
        """ctypes scalar type of a C declaration, "pointer", or None for void."""
        if "*" in declaration:
            return "pointer"
        words = [w for w in re.findall(r"\w+", declaration) if w != "const"]
        words = words[:-1] if named else words
        if words == ["void"]:
            return None
        return self.SCALARS[" ".join(words)]

    def ctypes_kind(self, declared):
        return declared if declared in self.SCALARS.values() or declared is None else "pointer"

    def test_every_function_has_a_matching_prototype(self):
        self.assertIn("ifpm_approx_apply", self.functions, f"no declarations read in {INCLUDE_DIR}")
        prototypes = {**ifpm._library.PROTOTYPES, **ifpm._library.SCENE_PROTOTYPES}
        self.assertEqual(sorted(self.functions), sorted(prototypes))
        for name, (result, arguments) in self.functions.items():
            with self.subTest(function=name):
                restype, argtypes = prototypes[name]
                self.assertEqual(self.ctypes_kind(restype), self.c_type(result, named=False))
                c_arguments = [] if arguments.strip() == "void" else arguments.split(",")
                self.assertEqual([self.ctypes_kind(t) for t in argtypes],
                                 [self.c_type(argument, named=True) for argument in c_arguments])
                if name in ifpm._library.PROTOTYPES or ifpm.HAS_SCENE:
                    function = getattr(ifpm.lib, name)
                    self.assertEqual((function.restype, function.argtypes), (restype, argtypes))

    def test_every_constant_is_exported(self):
        self.assertIn("IFPM_ESTATE", self.constants)
        for c_name, expression in self.constants.items():
            with self.subTest(constant=c_name):
                shift = re.fullmatch(r"(\d+)u?\s*<<\s*(\d+)", expression.strip())
                value = int(shift[1]) << int(shift[2]) if shift else int(expression.strip().rstrip("u"))
                self.assertEqual(getattr(ifpm, c_name), value)
                self.assertEqual(getattr(ifpm, c_name[len("IFPM_"):]), value)

    def test_scene_prototypes_when_the_engine_is_built(self):
        if not ifpm.HAS_SCENE:
            self.skipTest("this libifpm has no scene engine")
        self.assertEqual(ifpm.lib.ifpm_scene_effect_name(ifpm.SCENE_DIFFUSION), b"diffusion")
        self.assertIsNone(ifpm.lib.ifpm_scene_effect_name(ifpm.SCENE_EFFECT_COUNT))
        self.assertFalse(ifpm.lib.ifpm_scene_load_string(b"[scene]\nno_such_key = 1\n", b"bad.ini"))
        self.assertIn("bad.ini", ifpm.last_error())


class CaseLinesResult(unittest.TextTestResult):
    """Adds one cmocka-style line per case to unittest's output, as tools/test_summary.py counts."""

    def addSuccess(self, test):
        super().addSuccess(test)
        self.stream.writeln(f"[       OK ] {test.id()}")

    def addFailure(self, test, err):
        super().addFailure(test, err)
        self.stream.writeln(f"[  FAILED  ] {test.id()}")

    def addError(self, test, err):
        super().addError(test, err)
        self.stream.writeln(f"[  FAILED  ] {test.id()}")

    def addSkip(self, test, reason):
        super().addSkip(test, reason)
        self.stream.writeln(f"[  SKIPPED ] {test.id()}")

    def addSubTest(self, test, subtest, err):
        super().addSubTest(test, subtest, err)
        if err is not None:
            self.stream.writeln(f"[  FAILED  ] {subtest.id()}")


if __name__ == "__main__":
    print(f"ifpm {ifpm.version()} from {ifpm.library_path}")
    runner = unittest.TextTestRunner(stream=sys.stdout, verbosity=2, resultclass=CaseLinesResult)
    unittest.main(testRunner=runner)
