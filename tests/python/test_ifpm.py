"""Tests of the Python package ifpm against the paper's tables, the methods recomputed in numpy,
and the C library itself (reference.c, which checks the binding).

Run by meson (suite 'python'), which sets IFPM_LIBRARY, PYTHONPATH, IFPM_REFERENCE (the C
reference program) and IFPM_EXPECTED_VERSION. Besides unittest's summary, each case prints a
cmocka-style "[       OK ] name" line, which the project's test summary counts.
"""
import ctypes
import itertools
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

# The project's result class (tests/case_lines.py), from the tests/ directory above this file.
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from case_lines import CaseLinesResult  # noqa: E402

# The paper's Tables 1 and 2 (doc/paper.md): 10 particles in [0, 10], Voronoi volumes, h = 1.
PAPER_X = np.array([0.3770, 2.3160, 3.9550, 4.8890, 6.2410, 6.7910, 7.9620, 8.8520, 9.1330, 9.8800])
TABLE1_SPH = [0.8977, 1.2028, 1.1022, 1.0648, 1.0745, 1.0971, 0.9539, 1.0076, 0.9476, 0.5817]
TABLE2_SPH = [0.3386, 2.8021, 4.5517, 5.0218, 6.8541, 7.3309, 7.6692, 8.8754, 8.5581, 5.5330]
SOURCE_ROOT = pathlib.Path(__file__).resolve().parents[2]
INCLUDE_DIR = SOURCE_ROOT / "include" / "ifpm"
PACKAGE_PARENT = pathlib.Path(ifpm.__file__).resolve().parents[1]  # the directory holding ifpm/

# FPM and IFPM reproduce constant and linear fields up to rounding: a few eps of the values (<= 10).
EXACT_TOL = 1e-13


def cubic_spline_1d(r, h):
    """Monaghan's cubic spline in 1D (doc/paper.md) and its derivative, written out independently."""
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
    """A seeded random 2D set through Python and through the C program reference.c: a binding
    test (same arrays in, same numbers out); AgainstNumpy checks the numbers themselves."""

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


# The cubic spline's norms per dimension (doc/paper.md), and what a float64 rounding is worth.
CUBIC_NORM = {1: 2.0 / 3.0, 2: 10.0 / (7.0 * math.pi), 3: 1.0 / math.pi}
EPS = np.finfo(float).eps


def cubic_spline(r, h):
    """W(r) and dW/dr of Monaghan's cubic spline, for an array of offsets r (..., dim), from the
    formula (independently of the library): W = a w(q), dW/dr = a/h dw/dq r/|r|, 0 at r = 0."""
    dim = r.shape[-1]
    dist = np.linalg.norm(r, axis=-1)
    q = dist / h
    w = np.where(q < 1, 1 - 1.5 * q**2 + 0.75 * q**3, np.where(q < 2, 0.25 * (2 - q) ** 3, 0.0))
    dw_dq = np.where(q < 1, -3 * q + 2.25 * q**2, np.where(q < 2, -0.75 * (2 - q) ** 2, 0.0))
    a = CUBIC_NORM[dim] / h**dim
    safe = np.where(dist > 0, dist, 1.0)[..., None]
    unit = np.where(dist[..., None] > 0, r / safe, 0.0)
    return a * w, (a / h * dw_dq)[..., None] * unit


def fpm_support(offsets, volumes, i, h):
    """The smoothing length FPM's support repair gives particle i (IFPM_PARAM_SUPPORT_REPAIR):
    h widened by 1.25 until the support holds more than dim + 1 points and the neighbours weigh
    at least a quarter of the particle itself, at most 8 times (COND_MAX is not reached here)."""
    dim = offsets.shape[1]
    for widening in range(9):
        own_h = h * 1.25**widening
        w, _ = cubic_spline(offsets, own_h)
        inside = np.linalg.norm(offsets, axis=1) < 2 * own_h
        neighbour_weight = (np.sum(w * volumes) - w[i] * volumes[i]) / (w[i] * volumes[i])
        if np.count_nonzero(inside) > dim + 1 and neighbour_weight >= 0.25:
            break
    return own_h


def nearest_others(x, i):
    """Indices of all particles but i, nearest to x_i first, ties in distance to the lower index."""
    d2 = ((x - x[i]) ** 2).sum(axis=1)
    d2[i] = np.inf
    return np.lexsort((np.arange(len(x)), d2))[:-1]


def ifpm_stencils(dim, nearest):
    """The stencils an unflagged IFPM particle chooses from (ifpm.cpp): the dim+1 nearest
    first; in 2D and 3D also the k nearest, k = dim+2 .. 4(dim+1) (at least 12), and in 2D
    the other triples of the six nearest (the library tries them only where the least-squares
    fits still extrapolate)."""
    m = dim + 1
    stencils = [nearest[:m]]
    if dim > 1:
        stencils += [nearest[:k] for k in range(m + 1, max(4 * m, 12) + 1)]
    if dim == 2:
        stencils += [nearest[list(s)] for s in itertools.combinations(range(2 * m), m)][1:]
    return stencils


def fit(x, i, f, stencil):
    """The affine least-squares (exact for dim+1 points) fit [f_i, grad] through the stencil,
    and its truncation length: scale times the Frobenius norm of the gradient's response to
    the quadratic monomials (o_a o_b, o_a^2 / 2) of the offsets over the scale."""
    offsets = x[stencil] - x[i]
    scale = np.sqrt((offsets ** 2).sum(axis=1)).max()
    system = np.column_stack([np.ones(len(stencil)), offsets / scale])
    solution = np.linalg.pinv(system)
    c = solution @ f[stencil]
    c[1:] /= scale
    o = offsets / scale
    dim = x.shape[1]
    quadratics = np.column_stack([o[:, a] * o[:, b] * (0.5 if a == b else 1.0)
                                  for a in range(dim) for b in range(a, dim)])
    length = scale * np.linalg.norm(solution[1:] @ quadratics)
    return c, length


def random_set(dim, n, seed):
    """n random particles in the unit box with volumes around 1/n, a smooth nonlinear field on
    them, and h = 1.3 mean spacings."""
    rng = np.random.default_rng(seed)
    x = rng.random((n, dim))
    volumes = (0.5 + rng.random(n)) / n
    f = np.sin(3 * x[:, 0]) + np.cos(2 * x.sum(axis=1)) + x[:, 0] * x[:, -1]
    return x, volumes, f, 1.3 * n ** (-1.0 / dim)


class AgainstNumpy(unittest.TestCase):
    """The three methods recomputed here in numpy from their definitions (doc/paper.md): SPH sums of
    the cubic spline, FPM's moment system solved by numpy.linalg.solve, IFPM's affine fit through
    the dim+1 nearest others (and the documented least-squares repair over the 4(dim+1), at least
    12, nearest). Tolerances: 20 roundings of SPH's sums, 100 roundings of f (over h for a
    gradient) for the solves; the differences measured are 1/5 to 1/50 of them. A library that changed a method's definition (a basis, the stencil, the tie rule, a sign)
    fails here even if it still agrees with reference.c, which calls the same library."""

    SETS = ((1, 40, 3), (2, 150, 4), (3, 300, 5))  # dim, n, seed

    def library(self, method, x, volumes, f, h, **options):
        particles = ifpm.Particles(x, volumes=volumes)
        kernel = ifpm.Kernel("cubic_spline", x.shape[1], h)
        with ifpm.Approximator(method, particles, kernel=kernel, **options) as approx:
            value, grad = approx.apply(f)
            cond, flags = approx.diagnostics()
        return value, grad, flags

    def test_sph_is_the_kernel_sum(self):
        for dim, n, seed in self.SETS:
            with self.subTest(dim=dim):
                x, volumes, f, h = random_set(dim, n, seed)
                w, grad_w = cubic_spline(x[:, None, :] - x[None, :, :], h)  # W(x_i - x_j)
                terms = w * volumes * f
                grad_terms = grad_w * (volumes * f)[None, :, None]
                value, grad, flags = self.library("sph", x, volumes, f, h)
                # 20 roundings of the sum of |terms|, per particle (measured <= 4 eps)
                np.testing.assert_allclose(value, terms.sum(axis=1), rtol=0,
                                           atol=20 * EPS * np.abs(terms).sum(axis=1).max())
                np.testing.assert_allclose(grad, grad_terms.sum(axis=1), rtol=0,
                                           atol=20 * EPS * np.abs(grad_terms).sum(axis=1).max())
                np.testing.assert_array_equal(flags, ifpm.FLAG_OK)

    def test_fpm_solves_its_moment_system(self):
        for dim, n, seed in self.SETS:
            with self.subTest(dim=dim):
                x, volumes, f, h = random_set(dim, n, seed)
                value, grad, flags = self.library("fpm", x, volumes, f, h)
                # 1.3 spacings give every particle a solvable system; the support repair widens
                # those with too few neighbours (measured: 5 of 40 in 1D, 0 of 150 in 2D, 0 of
                # 300 in 3D), which fpm_support() finds here by the documented rule.
                self.assertTrue(set(flags.tolist()) <= {ifpm.FLAG_OK, ifpm.FLAG_SUPPORT_WIDENED})
                self.assertLessEqual(np.count_nonzero(flags), {1: 8, 2: 3, 3: 3}[dim])
                for i in range(n):
                    offsets = x - x[i]
                    own_h = fpm_support(offsets, volumes, i, h)
                    self.assertEqual(own_h != h, flags[i] == ifpm.FLAG_SUPPORT_WIDENED, f"particle {i}")
                    w, grad_w = cubic_spline(offsets, own_h)  # phi_1 = W, phi_(1+d) = dW/dx_d at x_j - x_i
                    phi = np.column_stack([w, grad_w]) * volumes[:, None]
                    moments = phi.T @ np.column_stack([np.ones(n), offsets])  # A_kl = sum_j phi_k P_l V_j
                    c = np.linalg.solve(moments, phi.T @ f)  # c = [f_i, grad f_i]
                    # 100 roundings of f for the value, and over a spacing for the gradient
                    # (measured 6 eps and 4e-14 = 0.02 of this)
                    self.assertLessEqual(abs(value[i] - c[0]), 100 * EPS * np.abs(f).max(), f"particle {i}")
                    np.testing.assert_allclose(grad[i], c[1:], rtol=0,
                                               atol=100 * EPS * np.abs(f).max() / h, err_msg=f"particle {i}")

    def test_ifpm_is_the_fit_through_the_nearest(self):
        # Repaired (cond > 100: thin simplices) particles measured: 1 of 40 in 1D, 4 of 150 in
        # 2D, 24 of 300 in 3D; nothing else is flagged.
        max_repaired = {1: 3, 2: 10, 3: 35}
        for dim, n, seed in self.SETS:
            with self.subTest(dim=dim):
                x, volumes, f, h = random_set(dim, n, seed)
                value, grad, flags = self.library("ifpm", x, volumes, f, h)
                self.assertTrue(set(flags.tolist()) <= {ifpm.FLAG_OK, ifpm.FLAG_STENCIL_REPAIRED})
                self.assertLessEqual(np.count_nonzero(flags), max_repaired[dim])
                searched = 0
                for i in range(n):
                    nearest = nearest_others(x, i)
                    # eq. (11): [1, x_j - x_i] c = f_j over the dim+1 nearest others; repaired:
                    # least squares over the 4(dim+1), at least 12, nearest; in 2D and 3D an
                    # unflagged particle takes, among the nearest set and the other stencils of
                    # ifpm_stencils(), the one of least truncation length (ifpm.cpp).
                    if flags[i] == ifpm.FLAG_OK:
                        fits = [fit(x, i, f, stencil) for stencil in ifpm_stencils(dim, nearest)]
                    else:
                        fits = [fit(x, i, f, nearest[:max(4 * (dim + 1), 12)])]
                    # as for FPM; measured 14 eps (value) and 2e-14 (gradient)
                    matching = [k for k, (c, _) in enumerate(fits)
                                if abs(value[i] - c[0]) <= 100 * EPS * np.abs(f).max()
                                and np.abs(grad[i] - c[1:]).max() <= 100 * EPS * np.abs(f).max() / h]
                    self.assertTrue(matching, f"particle {i}: no candidate fit gives the library's answer")
                    if flags[i] == ifpm.FLAG_OK:
                        self.assertLessEqual(min(fits[k][1] for k in matching), fits[0][1] * (1 + 1e-9),
                                             f"particle {i}")
                        searched += 0 not in matching
                if dim == 1:
                    self.assertEqual(searched, 0)  # 1D keeps the two nearest
                else:
                    self.assertGreater(searched, n // 4)  # the search found a better stencil for many

    def test_ifpm_without_search_is_the_fit_through_the_nearest(self):
        # stencil_search=False: the paper's eq. (11) over the dim+1 nearest others at every
        # unflagged particle; repaired (cond > 100: thin simplices) particles measured: 1 of 40
        # in 1D, 4 of 150 in 2D, 24 of 300 in 3D; nothing else is flagged.
        max_repaired = {1: 3, 2: 10, 3: 35}
        for dim, n, seed in self.SETS:
            with self.subTest(dim=dim):
                x, volumes, f, h = random_set(dim, n, seed)
                value, grad, flags = self.library("ifpm", x, volumes, f, h, stencil_search=False)
                self.assertTrue(set(flags.tolist()) <= {ifpm.FLAG_OK, ifpm.FLAG_STENCIL_REPAIRED})
                self.assertLessEqual(np.count_nonzero(flags), max_repaired[dim])
                for i in range(n):
                    nearest = nearest_others(x, i)
                    # least squares over the 4(dim+1), at least 12, nearest where repaired (ifpm.cpp)
                    count = dim + 1 if flags[i] == ifpm.FLAG_OK else max(4 * (dim + 1), 12)
                    stencil = nearest[:count]
                    system = np.column_stack([np.ones(count), x[stencil] - x[i]])
                    if count == dim + 1:
                        c = np.linalg.solve(system, f[stencil])
                    else:
                        c = np.linalg.lstsq(system, f[stencil], rcond=None)[0]
                    # as for FPM; measured 14 eps (value) and 2e-14 (gradient)
                    self.assertLessEqual(abs(value[i] - c[0]), 100 * EPS * np.abs(f).max(), f"particle {i}")
                    np.testing.assert_allclose(grad[i], c[1:], rtol=0,
                                               atol=100 * EPS * np.abs(f).max() / h, err_msg=f"particle {i}")

    def test_paper_tables_1_and_2(self):
        # The SPH columns recomputed in numpy give the printed digits; the library agrees with
        # numpy to rounding, and FPM and IFPM (2 nearest others, solved here) are exact.
        x = PAPER_X
        volumes = np.concatenate([[(x[0] + x[1]) / 2], (x[2:] - x[:-2]) / 2, [10 - (x[-2] + x[-1]) / 2]])
        w, _ = cubic_spline(x[:, None, None] - x[None, :, None], 1.0)
        for f, table in ((np.ones(10), TABLE1_SPH), (x, TABLE2_SPH)):
            sph = (w * volumes * f).sum(axis=1)
            np.testing.assert_array_equal(np.round(sph, 4), table)
            value, _, _ = self.library("sph", x[:, None], volumes, f, 1.0)
            np.testing.assert_allclose(value, sph, rtol=0, atol=20 * EPS * 10)
            value, grad, _ = self.library("ifpm", x[:, None], volumes, f, 1.0)
            for i in range(10):
                stencil = nearest_others(x[:, None], i)[:2]
                c = np.linalg.solve(np.column_stack([np.ones(2), x[stencil] - x[i]]), f[stencil])
                self.assertLessEqual(abs(value[i] - c[0]), 100 * EPS * 10)
                self.assertLessEqual(abs(grad[i, 0] - c[1]), 100 * EPS * 10)
            # Table 1/2's FPM and IFPM columns: errors of rounding size (README: |error| <= 2e-15)
            for method in ("fpm", "ifpm"):
                value, _, _ = self.library(method, x[:, None], volumes, f, 1.0)
                np.testing.assert_allclose(value, f, rtol=0, atol=10 * EPS * 10)


class ErrorAssertions:
    """assertError for the test classes: call(*args, **kwargs) raises ifpm.Error with this code
    and a message holding every fragment."""

    def assertError(self, code, fragments, call, *args, **kwargs):
        with self.assertRaises(ifpm.Error) as caught:
            call(*args, **kwargs)
        self.assertEqual(caught.exception.code, code, caught.exception.message)
        for fragment in fragments:
            self.assertIn(fragment, caught.exception.message)
        return caught.exception


class Errors(ErrorAssertions, unittest.TestCase):
    """Every status code surfaces as ifpm.Error with its code and a message naming the argument."""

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
        self.assertError(ifpm.EINVAL, ["ORDER = 3"], approx.set_param, ifpm.PARAM_ORDER, 3)
        self.assertError(ifpm.EINVAL, ["STRICT = 2"], approx.set_param, "strict", 2)
        self.assertError(ifpm.EINVAL, ["unknown parameter key 99"], approx.get_param, 99)
        self.assertError(ifpm.EINVAL, ["unknown parameter 'colour'"], approx.get_param, "colour")
        self.assertError(ifpm.EINVAL, ["p has dim 2, must be 1"], ifpm.Particles(np.eye(2)).voronoi1d, 0, 1)
        self.assertError(ifpm.EINVAL, ["f has shape (10, 1, 1)"], approx.apply, np.ones((10, 1, 1)))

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
        # Without the support repair, which would widen the supports (2 to 11.9) until the two
        # particles 10 apart see each other, each is alone in its support: the fallbacks.
        particles = ifpm.Particles(np.array([0.0, 10.0]))
        kernel = ifpm.Kernel("cubic_spline", 1, 1.0)
        self.assertError(ifpm.ESING, ["ifpm_approx_init", "strict mode: particle 0 is degenerate for fpm"],
                         ifpm.Approximator, "fpm", particles, kernel=kernel, strict=True, support_repair=False)
        # Without strict the same set is planned, and both particles are flagged.
        with ifpm.Approximator("fpm", particles, kernel=kernel, support_repair=False) as approx:
            cond, flags = approx.diagnostics()
            self.assertEqual(approx.count_flagged, 2)
            np.testing.assert_array_equal(flags, ifpm.FLAG_ISOLATED | ifpm.FLAG_REDUCED_ORDER)
            self.assertEqual(ifpm.flag_names(flags[0]), ["REDUCED_ORDER", "ISOLATED"])
            value, grad = approx.apply([2.0, 5.0])  # an isolated particle keeps its value
            np.testing.assert_array_equal(value, [2.0, 5.0])
            np.testing.assert_array_equal(grad, 0.0)
        # With the repair (the default) strict mode accepts them: both widened to full order,
        # the line through the two values.
        with ifpm.Approximator("fpm", particles, kernel=kernel, strict=True) as approx:
            np.testing.assert_array_equal(approx.diagnostics()[1], ifpm.FLAG_SUPPORT_WIDENED)
            value, grad = approx.apply([2.0, 5.0])
            np.testing.assert_allclose(value, [2.0, 5.0], rtol=0, atol=EXACT_TOL)
            np.testing.assert_allclose(grad[:, 0], [0.3, 0.3], rtol=0, atol=EXACT_TOL)
        # A failed strict init keeps the previous plan.
        approx = ifpm.Approximator("fpm", paper_particles(), kernel=kernel, strict=True, support_repair=False)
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
        # The first two particles' neighbours weigh less than a quarter of themselves (x_2 is
        # 1.94 from x_1, near the edge of the support 2): the repair widens their supports.
        np.testing.assert_array_equal(flags, [ifpm.FLAG_SUPPORT_WIDENED] * 2 + [ifpm.FLAG_OK] * 8)
        self.assertEqual(approx.count_flagged, 2)
        self.assertEqual(ifpm.flag_names(flags[0]), ["SUPPORT_WIDENED"])
        self.assertEqual((approx.get_param("support_neighbours"), approx.get_param("support_factor"),
                          approx.get_param(ifpm.PARAM_SUPPORT_REPAIR)), (0.0, 1.5, 1.0))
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

    def test_clear_then_init_gives_the_same_plan(self):
        rng = np.random.default_rng(8)
        particles = ifpm.Particles(rng.random((80, 2)))
        kernel = ifpm.Kernel("cubic_spline", 2, 0.15)
        approx = ifpm.Approximator("fpm", particles, kernel, cond_max=1e6)
        f = np.sin(3 * particles.positions[:, 0])
        value, grad = approx.apply(f)
        approx.clear()
        self.assertEqual(approx.n, 0)
        with self.assertRaises(ifpm.Error) as caught:
            approx.apply(f)
        self.assertEqual(caught.exception.code, ifpm.ESTATE)
        self.assertEqual(approx.get_param("cond_max"), 1e6)
        approx.init(particles)
        again_value, again_grad = approx.apply(f)
        np.testing.assert_array_equal(again_value, value)
        np.testing.assert_array_equal(again_grad, grad)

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
        # The approximator keeps its own copy of the kernel (ifpm_approx.h, ifpm_approx_alloc).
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


class Diagnostics(unittest.TestCase):
    """ifpm.simd_path() (ifpm_simd_path) and ifpm_error, which bindings record errors with."""

    def test_simd_path_is_what_ifpm_simd_asked_for(self):
        self.assertIn(ifpm.simd_path(), ("baseline", "avx2", "avx512vl"))
        env = dict(os.environ, IFPM_SIMD="baseline", PYTHONDONTWRITEBYTECODE="1")
        run = subprocess.run([sys.executable, "-c", "import ifpm; print(ifpm.simd_path())"], env=env,
                             capture_output=True, text=True, timeout=30)
        self.assertEqual(run.returncode, 0, run.stderr)
        self.assertEqual(run.stdout.strip(), "baseline")

    def test_error_recorded_by_a_caller(self):
        self.assertEqual(ifpm.lib.ifpm_error(b"binding: x is short", None, 0, ifpm.EDOM), ifpm.EDOM)
        self.assertEqual(ifpm.last_error(), "binding: x is short")
        self.assertEqual(ifpm.lib.ifpm_last_errno(), ifpm.EDOM)
        self.assertEqual(ifpm.lib.ifpm_error(None, None, 0, ifpm.EBADLEN), ifpm.EBADLEN)
        self.assertEqual(ifpm.last_error(), ifpm.strerror(ifpm.EBADLEN))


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
    enum constant is exported with its value (one declaration per line, as the headers keep them)."""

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

    def test_scene_prototypes(self):
        # the scene engine is always part of libifpm (src/meson.build): its functions are declared
        self.assertTrue(ifpm.HAS_SCENE, f"{ifpm.library_path} has no ifpm_scene_load_string")
        self.assertEqual(ifpm.lib.ifpm_scene_effect_name(ifpm.SCENE_DIFFUSION), b"diffusion")
        self.assertIsNone(ifpm.lib.ifpm_scene_effect_name(ifpm.SCENE_EFFECT_COUNT))
        self.assertFalse(ifpm.lib.ifpm_scene_load_string(b"[scene]\nno_such_key = 1\n", b"bad.ini"))
        self.assertIn("bad.ini", ifpm.last_error())


class ManyFields(unittest.TestCase):
    """apply() of an (n, k) array: k fields in one pass, as k single applies to the bit."""

    def setUp(self):
        rng = np.random.default_rng(7)
        self.x = rng.random((400, 2))
        particles = ifpm.Particles(self.x)
        particles.set_uniform_volume(1 / 400)
        self.approx = ifpm.Approximator("fpm", particles, kernel=ifpm.Kernel("cubic_spline", 2, 0.1))

    def test_velocity_gives_its_gradient_tensor(self):
        slopes = np.array([[2.0, -3.0], [-1.0, 4.0]])  # slopes[c, d] = dv_c/dx_d
        v = self.x @ slopes.T + np.array([1.0, 0.5])
        value, grad = self.approx.apply(v)
        self.assertEqual(value.shape, (400, 2))
        self.assertEqual(grad.shape, (400, 2, 2))
        np.testing.assert_allclose(value, v, rtol=0, atol=EXACT_TOL * 10)
        np.testing.assert_allclose(grad, np.broadcast_to(slopes, (400, 2, 2)), rtol=0, atol=1e-11)
        for c in range(2):
            one_value, one_grad = self.approx.apply(v[:, c])
            self.assertTrue(np.array_equal(one_value, value[:, c]))
            self.assertTrue(np.array_equal(one_grad, grad[:, c, :]))

    def test_non_contiguous_columns_and_bad_shapes(self):
        f = np.asfortranarray(np.column_stack([np.sin(3 * self.x[:, 0]), self.x[:, 1] ** 2, self.x[:, 0]]))
        value, grad = self.approx.apply(f)
        self.assertTrue(np.array_equal(value[:, 1], self.approx.apply(f[:, 1].copy())[0]))
        with self.assertRaises(ifpm.Error) as raised:
            self.approx.apply(np.zeros((399, 2)))
        self.assertEqual(raised.exception.code, ifpm.EBADLEN)
        with self.assertRaises(ifpm.Error) as raised:
            self.approx.apply(np.zeros((400, 0)))
        self.assertEqual(raised.exception.code, ifpm.EINVAL)
        self.assertIn("k is 0", raised.exception.message)
        with self.assertRaises(ifpm.Error) as raised:
            self.approx.apply(np.zeros((400, 2, 2)))
        self.assertEqual(raised.exception.code, ifpm.EINVAL)


class SecondOrder(unittest.TestCase):
    """order=2: value, gradient and Hessian of a quadratic exact for fpm and ifpm; sph refuses."""

    def setUp(self):
        rng = np.random.default_rng(3)
        self.x = rng.random((500, 2))
        self.particles = ifpm.Particles(self.x)
        self.particles.set_uniform_volume(1 / 500)
        x, y = self.x[:, 0], self.x[:, 1]
        self.f = 1 + 2 * x - y + 1.5 * x**2 - 0.8 * x * y + 0.6 * y**2
        self.grad = np.column_stack([2 + 3 * x - 0.8 * y, -1 - 0.8 * x + 1.2 * y])
        self.hess = np.broadcast_to([3.0, -0.8, 1.2], (500, 3))

    def test_quadratic_is_exact(self):
        kernel = ifpm.Kernel("cubic_spline", 2, 1.6 / math.sqrt(500))
        for method in ("fpm", "ifpm"):
            approx = ifpm.Approximator(method, self.particles, kernel=kernel, order=2)
            self.assertEqual(approx.get_param("order"), 2)
            value, grad = approx.apply(self.f)
            hess = approx.hessian(self.f)
            self.assertEqual(hess.shape, (500, 3))
            np.testing.assert_allclose(value, self.f, rtol=0, atol=1e-11)
            np.testing.assert_allclose(grad, self.grad, rtol=0, atol=1e-9)
            np.testing.assert_allclose(hess, self.hess, rtol=0, atol=1e-8)

    def test_order_one_and_sph_refuse(self):
        kernel = ifpm.Kernel("cubic_spline", 2, 0.07)
        approx = ifpm.Approximator("fpm", self.particles, kernel=kernel)
        with self.assertRaises(ifpm.Error) as raised:
            approx.hessian(self.f)
        self.assertEqual(raised.exception.code, ifpm.EINVAL)
        with self.assertRaises(ifpm.Error) as raised:
            ifpm.Approximator("sph", self.particles, kernel=kernel, order=2)
        self.assertEqual(raised.exception.code, ifpm.EINVAL)

    def test_kernel_hessian_against_gradient_differences(self):
        kernel = ifpm.Kernel("wendland_c2", 2, 0.5)
        r, step = np.array([0.31, -0.42]), 1e-6
        hess = kernel.hessian(r)
        self.assertEqual(hess.shape, (3,))
        columns = [(kernel.eval(r + step * e)[1] - kernel.eval(r - step * e)[1]) / (2 * step) for e in np.eye(2)]
        np.testing.assert_allclose(hess, [columns[0][0], columns[0][1], columns[1][1]], rtol=1e-6)


class Targets(unittest.TestCase):
    """Approximator(..., targets=y) evaluates at points that are no particles; owned=m at the
    first m particles, rows equal to a full init's."""

    def setUp(self):
        rng = np.random.default_rng(11)
        self.x = rng.random((500, 2))
        self.particles = ifpm.Particles(self.x)
        self.particles.set_uniform_volume(1 / 500)
        self.kernel = ifpm.Kernel("cubic_spline", 2, 0.09)
        self.f = 1.5 + 2 * self.x[:, 0] - 3 * self.x[:, 1]

    def test_linear_field_at_targets(self):
        y = np.array([[0.5, 0.5], [0.2, 0.8], [1.02, 0.5]])
        for method in ("fpm", "ifpm"):
            with self.subTest(method=method):
                approx = ifpm.Approximator(method, self.particles, kernel=self.kernel, targets=y)
                self.assertEqual((approx.n, approx.sources), (3, 500))
                value, grad = approx.apply(self.f)
                np.testing.assert_allclose(value, 1.5 + 2 * y[:, 0] - 3 * y[:, 1], rtol=0, atol=1e-12)
                np.testing.assert_allclose(grad, np.tile([2.0, -3.0], (3, 1)), rtol=0, atol=1e-9)
                _, flags = approx.diagnostics()
                self.assertEqual(list(flags & ifpm.FLAG_EXTRAPOLATED), [0, 0, ifpm.FLAG_EXTRAPOLATED])
                self.assertEqual(ifpm.flag_names(int(flags[2])), ["EXTRAPOLATED"])

    def test_owned_rows_equal_a_full_init(self):
        full = ifpm.Approximator("fpm", self.particles, kernel=self.kernel)
        owned = ifpm.Approximator("fpm", self.particles, kernel=self.kernel, owned=200)
        f = np.sin(4 * self.x[:, 0])
        self.assertTrue(np.array_equal(owned.apply(f)[0], full.apply(f)[0][:200]))
        self.assertTrue(np.array_equal(owned.apply(f)[1], full.apply(f)[1][:200]))

    def test_bad_targets(self):
        with self.assertRaises(ifpm.Error) as raised:
            ifpm.Approximator("fpm", self.particles, kernel=self.kernel, targets=np.zeros((3, 3)))
        self.assertEqual(raised.exception.code, ifpm.EBADLEN)
        with self.assertRaises(ifpm.Error) as raised:
            ifpm.Approximator("fpm", self.particles, kernel=self.kernel, targets=[[np.nan, 0.0]])
        self.assertEqual(raised.exception.code, ifpm.EDOM)
        self.assertIn("targets[2*0+0] is NaN", raised.exception.message)
        with self.assertRaises(ifpm.Error) as raised:
            ifpm.Approximator("fpm", self.particles, kernel=self.kernel, owned=501)
        self.assertEqual(raised.exception.code, ifpm.EINVAL)
        with self.assertRaises(ifpm.Error) as raised:
            ifpm.Approximator("fpm", self.particles, kernel=self.kernel, owned=0)
        self.assertEqual(raised.exception.code, ifpm.EINVAL)


class Laplacian(ErrorAssertions, unittest.TestCase):
    """Approximator.laplacian(f): the positive stencil is exact for quadratics at its
    consistent rows, SPH's default is Brookshaw's, owned rows equal a full init's, errors."""

    def setUp(self):
        side = np.linspace(0, 1, 13)
        self.x = np.array([(a, b) for b in side for a in side])
        self.particles = ifpm.Particles(self.x)
        self.particles.set_uniform_volume(1 / len(self.x))
        self.kernel = ifpm.Kernel("cubic_spline", 2, 0.1)
        self.f = self.x[:, 0] ** 2 - 2 * self.x[:, 0] * self.x[:, 1] + 4 * self.x[:, 1] ** 2  # lap = 10

    def test_positive_stencil_exact_for_a_quadratic(self):
        for method in ("fpm", "ifpm"):
            with self.subTest(method=method):
                approx = ifpm.Approximator(method, self.particles, kernel=self.kernel, laplacian="positive")
                self.assertEqual(approx.get_param("laplacian"), ifpm.LAPLACIAN_POSITIVE)
                lap = approx.laplacian(self.f)
                self.assertEqual(lap.shape, (len(self.x),))
                diagonal, flags = approx.laplacian_diagnostics()
                consistent = (flags & ifpm.FLAG_LAPLACIAN_INCONSISTENT) == 0
                interior = np.min(np.minimum(self.x, 1 - self.x), axis=1) >= 2 / 12 - 1e-12
                self.assertTrue(np.all(consistent[interior]))
                np.testing.assert_allclose(lap[consistent], 10.0, rtol=1e-9, atol=0)
                self.assertTrue(np.all(diagonal > 0))

    def test_sph_default_is_brookshaw(self):
        auto = ifpm.Approximator("sph", self.particles, kernel=self.kernel)
        brookshaw = ifpm.Approximator("sph", self.particles, kernel=self.kernel, laplacian=ifpm.LAPLACIAN_BROOKSHAW)
        self.assertTrue(np.array_equal(auto.laplacian(self.f), brookshaw.laplacian(self.f)))
        positive = ifpm.Approximator("sph", self.particles, kernel=self.kernel, laplacian="positive")
        self.assertFalse(np.array_equal(auto.laplacian(self.f), positive.laplacian(self.f)))

    def test_owned_rows_equal_a_full_init(self):
        full = ifpm.Approximator("ifpm", self.particles)
        owned = ifpm.Approximator("ifpm", self.particles, owned=70)
        lap = owned.laplacian(self.f)
        self.assertEqual(lap.shape, (70,))
        self.assertTrue(np.array_equal(lap, full.laplacian(self.f)[:70]))

    def test_errors(self):
        approx = ifpm.Approximator("fpm", self.particles, kernel=self.kernel)
        self.assertError(ifpm.EINVAL, ["order 2 only"], approx.set_param, "laplacian", "hessian_trace")
        self.assertError(ifpm.EINVAL, ["unknown Laplacian 'div_grad'"], approx.set_param, "laplacian", "div_grad")
        self.assertError(ifpm.EBADLEN, [], approx.laplacian, self.f[:-1])
        f = self.f.copy()
        f[3] = np.nan
        self.assertError(ifpm.EDOM, ["ifpm_approx_apply_laplacian", "f[3] is NaN"], approx.laplacian, f)
        at_points = ifpm.Approximator("fpm", self.particles, kernel=self.kernel, targets=[[0.5, 0.5]])
        self.assertError(ifpm.EINVAL, ["defined at particles only"], at_points.laplacian, self.f)


SCENES_DIR = SOURCE_ROOT / "examples" / "scenes"

# A field that only decays, u' = -2 u from u = 1: explicit Euler gives (1 - 2 dt)^steps exactly.
REACTION_1D = """\
[scene]
dim = 1
method = fpm
[particles]
layout = grid
n = 5
lo = 0
hi = 1
[field]
initial = 1
[effects]
reaction = 2
[time]
t_end = 0.1
dt = 0.01
integrator = euler
"""


def heat2d(overrides=None):
    """examples/scenes/heat2d.ini writing no files, with further overrides applied together."""
    scene = ifpm.Scene.from_file(SCENES_DIR / "heat2d.ini")
    scene.set_many({"output.vtk": "", "output.csv": "", **(overrides or {})})
    return scene


class Supports(ErrorAssertions, unittest.TestCase):
    """Per-particle smoothing lengths, supports from the k-th neighbour, FPM's support repair and
    volumes from the number density (ifpm_particles.h, ifpm_approx.h), each recomputed in numpy
    from its documented rule with the cubic spline written out here (support 2h)."""

    def test_smoothing_lengths_round_trip_and_removal(self):
        particles = ifpm.Particles(np.linspace(0.0, 1.0, 10))
        self.assertIsNone(particles.smoothing_lengths)  # none until set
        h = np.linspace(0.1, 0.3, 10)
        particles.smoothing_lengths = h
        stored = particles.smoothing_lengths
        np.testing.assert_array_equal(stored, h)
        self.assertEqual((stored.shape, stored.dtype), ((10,), np.float64))
        self.assertFalse(stored.flags.writeable)
        with self.assertRaises(ValueError):
            stored[0] = 1.0  # read-only
        h[0] = 5.0  # the set copied h
        self.assertEqual(particles.smoothing_lengths[0], 0.1)
        particles.smoothing_lengths = [0.2] * 10  # any sequence; a strided view too
        np.testing.assert_array_equal(particles.smoothing_lengths, 0.2)
        particles.smoothing_lengths = np.linspace(0.1, 0.3, 20)[::2]
        np.testing.assert_array_equal(particles.smoothing_lengths, np.linspace(0.1, 0.3, 20)[::2])
        particles.smoothing_lengths = None
        self.assertIsNone(particles.smoothing_lengths)
        particles.smoothing_lengths = None  # removing none is harmless
        self.assertIsNone(particles.smoothing_lengths)

    def test_bad_smoothing_lengths_name_the_index_and_change_nothing(self):
        particles = ifpm.Particles(np.random.default_rng(3).random((10, 2)))
        particles.smoothing_lengths = np.full(10, 0.2)
        for index, bad, text in ((7, -1.0, "h[7] is -1"), (2, np.nan, "h[2] is nan"), (0, 0.0, "h[0] is 0"),
                                 (9, np.inf, "h[9] is inf"), (4, 1e-80, "h[4] is 1e-80")):  # (1e-80)^4 < 1e-300
            with self.subTest(bad=bad):
                h = np.full(10, 0.3)
                h[index] = bad
                self.assertError(ifpm.EDOM, ["ifpm_particles_set_smoothing_lengths", text], setattr, particles,
                                 "smoothing_lengths", h)
                np.testing.assert_array_equal(particles.smoothing_lengths, 0.2)  # unchanged
        self.assertError(ifpm.EBADLEN, ["Particles.smoothing_lengths", "h has 9 values, expected 10"], setattr,
                         particles, "smoothing_lengths", np.full(9, 0.2))
        self.assertError(ifpm.EINVAL, ["h has shape (10, 1), must be 1-D (10,)"], setattr, particles,
                         "smoothing_lengths", np.full((10, 1), 0.2))
        self.assertError(ifpm.EINVAL, ["h is not an array of numbers"], setattr, particles, "smoothing_lengths",
                         ["a"] * 10)
        np.testing.assert_array_equal(particles.smoothing_lengths, 0.2)

    def density_volumes(self, x, h):
        """V_i = 1 / sum_j W(x_i - x_j; h_i), i included (ifpm_particles_volumes_from_density)."""
        return np.array([1.0 / cubic_spline(x - x[i], h[i])[0].sum() for i in range(len(x))])

    def test_volumes_from_density_against_numpy(self):
        rng = np.random.default_rng(12)
        for dim, n in ((1, 60), (2, 200), (3, 300)):
            x = rng.random((n, dim))
            spacing = n ** (-1.0 / dim)
            # the kernel's h; then lengths of the particles' own, 1.2 to 3.6 spacings (over 2x
            # apart, which the library serves from its kd-tree instead of its grid)
            for lengths in (None, spacing * (1.2 + 2.4 * x[:, 0])):
                with self.subTest(dim=dim, own_lengths=lengths is not None):
                    particles = ifpm.Particles(x)
                    particles.smoothing_lengths = lengths
                    kernel = ifpm.Kernel("cubic_spline", dim, 1.3 * spacing)
                    particles.volumes_from_density(kernel)
                    h = np.full(n, kernel.h) if lengths is None else lengths
                    # sums of positive terms: 20 roundings, relative (measured <= 8 eps, in 3D)
                    np.testing.assert_allclose(particles.volumes, self.density_volumes(x, h), rtol=20 * EPS,
                                               atol=0)
        particles = ifpm.Particles(rng.random((5, 2)))
        self.assertError(ifpm.EINVAL, ["kernel is float, must be ifpm.Kernel"], particles.volumes_from_density,
                         1.0)
        self.assertError(ifpm.EBADLEN, ["ifpm_particles_volumes_from_density", "kernel has dim 1, particles 2"],
                         particles.volumes_from_density, ifpm.Kernel("cubic_spline", 1, 0.5))
        np.testing.assert_array_equal(particles.volumes, 1.0)  # nothing written on failure

    def test_sph_gathers_with_the_particles_own_lengths(self):
        # value_i = sum_j f_j V_j W(x_i - x_j; h_i): the kernel gives only the shape.
        rng = np.random.default_rng(13)
        x = rng.random((120, 2))
        volumes = np.full(120, 1 / 120)
        f = np.sin(3 * x[:, 0]) + x[:, 1]
        h = 0.08 + 0.1 * x[:, 0]
        particles = ifpm.Particles(x, volumes=volumes)
        particles.smoothing_lengths = h
        with ifpm.Approximator("sph", particles, kernel=ifpm.Kernel("cubic_spline", 2, 1.0)) as approx:
            value, _ = approx.apply(f)
        terms = np.array([cubic_spline(x - x[i], h[i])[0] * volumes * f for i in range(120)])
        np.testing.assert_allclose(value, terms.sum(axis=1), rtol=0,
                                   atol=20 * EPS * np.abs(terms).sum(axis=1).max())

    def test_fpm_support_neighbours_against_numpy(self):
        # k = 9, factor 1.5: h_i = 1.5 d_9(i) / 2, d_9 the distance to the 9th nearest other
        # particle, 2 the cubic spline's support ratio; a support the repair widened (flag
        # SUPPORT_WIDENED) is h_i 1.25^s, found by fpm_support() (none measured here: 9
        # neighbours always fill the support). The kernel's own h (1.0) is not used.
        for seed in (4, 11):
            with self.subTest(seed=seed):
                x, volumes, f, _ = random_set(2, 150, seed)
                n = len(x)
                particles = ifpm.Particles(x, volumes=volumes)
                kernel = ifpm.Kernel("cubic_spline", 2, 1.0)
                approx = ifpm.Approximator("fpm", particles, kernel=kernel, support_neighbours=9)
                self.assertEqual((approx.get_param("support_neighbours"), approx.get_param("support_factor")),
                                 (9.0, 1.5))
                value, grad = approx.apply(f)
                _, flags = approx.diagnostics()
                self.assertTrue(set(flags.tolist()) <= {ifpm.FLAG_OK, ifpm.FLAG_SUPPORT_WIDENED})
                distances = np.sqrt(np.sort(((x[:, None, :] - x[None, :, :]) ** 2).sum(axis=2), axis=1))
                h = 1.5 * distances[:, 9] / 2  # column 0 is the particle itself
                self.assertGreater(h.max() / h.min(), 2.5)  # supports that differ, not one h
                for i in range(n):
                    offsets = x - x[i]
                    own_h = fpm_support(offsets, volumes, i, h[i])
                    self.assertEqual(own_h != h[i], flags[i] == ifpm.FLAG_SUPPORT_WIDENED, f"particle {i}")
                    w, grad_w = cubic_spline(offsets, own_h)
                    phi = np.column_stack([w, grad_w]) * volumes[:, None]
                    moments = phi.T @ np.column_stack([np.ones(n), offsets])
                    c = np.linalg.solve(moments, phi.T @ f)
                    # as in AgainstNumpy (measured 4 eps and 7 eps / h_i)
                    self.assertLessEqual(abs(value[i] - c[0]), 100 * EPS * np.abs(f).max(), f"particle {i}")
                    np.testing.assert_allclose(grad[i], c[1:], rtol=0, atol=100 * EPS * np.abs(f).max() / h[i],
                                               err_msg=f"particle {i}")
                # The same lengths given as the particles' own give the same plan, to rounding
                # (measured: to the bit).
                particles.smoothing_lengths = h
                with ifpm.Approximator("fpm", particles, kernel=kernel) as own:
                    own_value, own_grad = own.apply(f)
                    np.testing.assert_array_equal(own.diagnostics()[1], flags)
                np.testing.assert_allclose(own_value, value, rtol=0, atol=100 * EPS * np.abs(f).max())
                np.testing.assert_allclose(own_grad, grad, rtol=0, atol=100 * EPS * np.abs(f).max() / h.min())

    def test_sph_of_one_is_the_number_density_of_the_automatic_supports(self):
        # With unit volumes SPH's interpolant of 1 is sum_j W(x_i - x_j; h_i): the number density
        # volumes_from_density inverts, here at the supports of SUPPORT_NEIGHBOURS (which the
        # scene engine's volumes = density relies on).
        rng = np.random.default_rng(14)
        x = rng.random((200, 2)) ** 2  # denser towards a corner
        kernel = ifpm.Kernel("cubic_spline", 2, 1.0)
        with ifpm.Approximator("sph", ifpm.Particles(x), kernel=kernel, support_neighbours=12,
                               support_factor=1.8) as approx:
            density = approx.apply(np.ones(200))[0]
        distances = np.sqrt(np.sort(((x[:, None, :] - x[None, :, :]) ** 2).sum(axis=2), axis=1))
        particles = ifpm.Particles(x)
        particles.smoothing_lengths = 1.8 * distances[:, 12] / 2
        particles.volumes_from_density(kernel)
        np.testing.assert_allclose(density * particles.volumes, 1.0, rtol=0, atol=20 * EPS)

    def test_support_repair_is_a_choice(self):
        # Five of the 40 particles of the 1D random set have supports too sparse at h = 1.3
        # spacings (AgainstNumpy): widened by default, left to the plain solve without the repair.
        x, volumes, f, h = random_set(1, 40, 3)
        particles = ifpm.Particles(x, volumes=volumes)
        kernel = ifpm.Kernel("cubic_spline", 1, h)
        with ifpm.Approximator("fpm", particles, kernel=kernel) as repaired:
            widened = repaired.diagnostics()[1] == ifpm.FLAG_SUPPORT_WIDENED
            repaired_value = repaired.apply(f)[0]
        with ifpm.Approximator("fpm", particles, kernel=kernel, support_repair=False) as plain:
            self.assertEqual(plain.get_param("support_repair"), 0.0)
            np.testing.assert_array_equal(plain.diagnostics()[1] & ifpm.FLAG_SUPPORT_WIDENED, 0)
            plain_value = plain.apply(f)[0]
        self.assertEqual(np.count_nonzero(widened), 5)
        # particles that pass keep their weights bit for bit
        np.testing.assert_array_equal(repaired_value[~widened], plain_value[~widened])

    def test_bad_support_parameters(self):
        particles = ifpm.Particles(np.linspace(0.0, 1.0, 10))
        kernel = ifpm.Kernel("cubic_spline", 1, 0.2)
        self.assertError(ifpm.EINVAL, ["ifpm_approx_init", "SUPPORT_NEIGHBOURS = 10, but there are only 9 other"],
                         ifpm.Approximator, "fpm", particles, kernel=kernel, support_neighbours=10)
        self.assertError(ifpm.EINVAL, ["SUPPORT_NEIGHBOURS = 2.5, must be a whole number"], ifpm.Approximator,
                         "sph", particles, kernel=kernel, support_neighbours=2.5)
        self.assertError(ifpm.EINVAL, ["SUPPORT_NEIGHBOURS = -1"], ifpm.Approximator, "sph", particles,
                         kernel=kernel, support_neighbours=-1)
        self.assertError(ifpm.EINVAL, ["SUPPORT_FACTOR = 1, must be finite and > 1"], ifpm.Approximator, "fpm",
                         particles, kernel=kernel, support_factor=1.0)
        self.assertError(ifpm.EINVAL, ["SUPPORT_REPAIR = 0.5, must be 0 or 1"], ifpm.Approximator, "fpm",
                         particles, kernel=kernel, support_repair=0.5)
        # IFPM has no kernel: it ignores the supports, even k > n - 1.
        self.assertEqual(ifpm.Approximator("ifpm", particles, support_neighbours=50).n, 10)


class Periodic(ErrorAssertions, unittest.TestCase):
    """Particles(..., periodic=...) and the periodic property (ifpm_particles_set_periodic)."""

    def test_box_round_trip_and_wrapping(self):
        x = np.array([[0.25, 0.5], [1.75, -0.5], [-3.0, 0.125]])
        particles = ifpm.Particles(x, periodic=[(0.0, 1.0), None])
        self.assertEqual(particles.periodic, [(0.0, 1.0), None])
        np.testing.assert_array_equal(particles.positions, [[0.25, 0.5], [0.75, -0.5], [0.0, 0.125]])
        particles.periodic = [(0.0, 1.0), (0.0, 2.0)]
        np.testing.assert_array_equal(particles.positions[:, 1], [0.5, 1.5, 0.125])
        particles.periodic = None
        self.assertEqual(particles.periodic, [None, None])

    def test_bad_boxes_name_the_axis_and_change_nothing(self):
        particles = ifpm.Particles(np.zeros((4, 2)), periodic=[(0.0, 1.0), None])
        self.assertError(ifpm.EINVAL, ["axis 1", "lo < hi"], setattr, particles, "periodic", [None, (1.0, 1.0)])
        self.assertError(ifpm.EINVAL, ["axis 0"], setattr, particles, "periodic", [(0.0, np.nan), None])
        self.assertError(ifpm.EINVAL, ["axis 0", "not None or a (lo, hi) pair"], setattr, particles, "periodic",
                         [3.0, None])
        self.assertError(ifpm.EBADLEN, ["3 entries", "dim 2"], setattr, particles, "periodic", [None] * 3)
        self.assertEqual(particles.periodic, [(0.0, 1.0), None])

    def test_fpm_gradient_across_the_wrap(self):
        """FPM on 32 points of a periodic 1D box: the gradient of sin 2 pi x is as accurate at
        the two ends, whose supports wrap, as inside (within 1e-2 of 2 pi cos 2 pi x, relative to
        2 pi)."""
        x = np.arange(32) / 32.0
        particles = ifpm.Particles(x, volumes=np.full(32, 1 / 32), periodic=[(0.0, 1.0)])
        with ifpm.Kernel("cubic_spline", 1, 1.2 / 32) as kernel, \
                ifpm.Approximator("fpm", particles, kernel=kernel) as approx:
            _, grad = approx.apply(np.sin(2 * np.pi * x))
        error = np.abs(grad[:, 0] - 2 * np.pi * np.cos(2 * np.pi * x)) / (2 * np.pi)
        self.assertLess(error.max(), 1e-2)
        # x = 0 and 31/32 read across the wrap; x = 1/2 and 15/32 are where the same terms of the
        # field's expansion have the same size, inside
        np.testing.assert_allclose(error[[0, 31]], error[[16, 15]], rtol=1e-6, atol=1e-12)

    def test_a_support_of_half_a_period_is_refused(self):
        particles = ifpm.Particles(np.arange(8) / 8.0, periodic=[(0.0, 1.0)])
        with ifpm.Kernel("cubic_spline", 1, 0.3) as kernel:
            self.assertError(ifpm.EINVAL, ["half the period of axis 0"], ifpm.Approximator, "sph", particles,
                             kernel=kernel)


class Shifting(ErrorAssertions, unittest.TestCase):
    """Particles.concentration_gradient (ifpm_particles_concentration_gradient) on a periodic
    16 x 16 lattice of the unit square: volumes 1/256, cubic spline, h = 1.2 spacings."""

    SIDE = 16
    SPACING = 1.0 / SIDE

    def lattice(self):
        k, j = np.meshgrid(np.arange(self.SIDE), np.arange(self.SIDE))
        return np.column_stack([k.ravel(), j.ravel()]) * self.SPACING  # x runs fastest

    def gradient(self, x):
        particles = ifpm.Particles(x, volumes=np.full(len(x), self.SPACING**2), periodic=[(0.0, 1.0)] * 2)
        with ifpm.Kernel("cubic_spline", 2, 1.2 * self.SPACING) as kernel:
            return particles.concentration_gradient(kernel, self.SPACING)

    def documented_gradient(self, x):
        """grad C_i = sum_{j != i} V_j (1 + 0.2 (W_ij / W(spacing))^4) grad W(x_i - x_j; h), the
        offsets taken to their minimum image (the support, 0.15, is below half the period)."""
        h = 1.2 * self.SPACING
        reference, _ = cubic_spline(np.array([self.SPACING, 0.0]), h)
        grad = np.zeros_like(x)
        for i in range(len(x)):
            r = x[i] - x
            r -= np.round(r)
            r = np.delete(r, i, axis=0)
            w, dw = cubic_spline(r, h)
            grad[i] = self.SPACING**2 * (1 + 0.2 * (w / reference) ** 4) @ dw
        return grad

    def test_zero_on_a_uniform_lattice(self):
        grad = self.gradient(self.lattice())
        self.assertEqual((grad.shape, grad.dtype), ((self.SIDE**2, 2), np.float64))
        # each sum is of about 20 terms of up to 4 that cancel in pairs
        np.testing.assert_allclose(grad, 0.0, rtol=0, atol=1e-12)

    def test_a_displaced_particle_is_pushed_back(self):
        # Particle (5, 5) moved 0.3 spacing towards (6, 5): its gradient points to the neighbour
        # it approached, so that the shift dx = -D grad C takes it back, and the neighbour's
        # points to it, which pushes the neighbour away.
        x = self.lattice()
        moved = 5 * self.SIDE + 5
        approached = moved + 1
        x[moved, 0] += 0.3 * self.SPACING
        grad = self.gradient(x)
        self.assertGreater(grad[moved, 0], 0.0)
        self.assertLess(grad[approached, 0], 0.0)
        # the (n, dim) layout and the documented sum, anti-clumping term included
        np.testing.assert_allclose(grad, self.documented_gradient(x), rtol=0, atol=1e-12)
        self.assertGreater(abs(grad[moved, 0]), 1.0)  # far above that tolerance

    def test_bad_arguments_change_nothing(self):
        particles = ifpm.Particles(self.lattice(), volumes=np.full(self.SIDE**2, self.SPACING**2))
        with ifpm.Kernel("cubic_spline", 2, 1.2 * self.SPACING) as kernel:
            self.assertError(ifpm.EINVAL, ["Particles.concentration_gradient: kernel is float, must be ifpm.Kernel"],
                             particles.concentration_gradient, 1.0, self.SPACING)
            for spacing in (0.0, -1.0, np.nan, np.inf):
                with self.subTest(spacing=spacing):
                    self.assertError(ifpm.EINVAL, ["ifpm_particles_concentration_gradient", "spacing"],
                                     particles.concentration_gradient, kernel, spacing)
            self.assertError(ifpm.EINVAL, ["spacing has shape (2,), must be a number"],
                             particles.concentration_gradient, kernel, [0.1, 0.1])
            self.assertError(ifpm.EINVAL, ["spacing is not an array of numbers"],
                             particles.concentration_gradient, kernel, "wide")
        with ifpm.Kernel("cubic_spline", 1, 0.1) as kernel:
            self.assertError(ifpm.EBADLEN, ["kernel has dim 1, particles 2"], particles.concentration_gradient,
                             kernel, self.SPACING)
        # a support of half a period or more
        particles.periodic = [(0.0, 1.0), None]
        with ifpm.Kernel("cubic_spline", 2, 0.3) as kernel:
            self.assertError(ifpm.EINVAL, ["half the period of axis 0"], particles.concentration_gradient, kernel,
                             self.SPACING)
        np.testing.assert_array_equal(particles.volumes, self.SPACING**2)
        np.testing.assert_array_equal(particles.positions, self.lattice())


FLOW_2D = """\
[scene]
dim = 2
method = fpm
[particles]
layout = grid
n = 12 12
lo = 0 0
hi = 1 1
periodic = x y
[flow]
density = 1
sound_speed = 10
u = -cos(2*pi*x)*sin(2*pi*y)
v = sin(2*pi*x)*cos(2*pi*y)
p = -(cos(4*pi*x) + cos(4*pi*y))/4
[effects]
pressure = linear
viscosity = 0.01
shifting = 4
[time]
t_end = 0.01
"""


class SceneTests(unittest.TestCase):
    """ifpm.Scene against doc/scenes.md and the values tests/scene/test_scene.c asserts."""

    assertError = Errors.assertError

    def test_heat2d_fpm_to_t_end(self):
        with heat2d() as scene:
            self.assertEqual((scene.dim, scene.started, scene.size), (2, False, 0))
            self.assertIsNone(scene.get("output.vtk"))  # "" removed the key: nothing is written
            scene.run()
            self.assertTrue(scene.started)
            self.assertEqual((scene.total_steps, scene.steps_taken), (410, 410))  # dt = auto
            self.assertAlmostEqual(scene.time, 0.05, delta=1e-15)
            self.assertAlmostEqual(scene.dt, 0.05 / 410, delta=1e-18)
            l2, linf, next_to_boundary = scene.errors()
            self.assertLess(l2, 2.8e-3)  # doc/scenes.md: 1.37e-3
            self.assertLess(linf, 5.6e-3)  # 2.82e-3
            self.assertLess(next_to_boundary, 5.5e-4)  # 2.75e-4
            self.assertEqual(scene.laplacian, "positive")
            self.assertEqual(scene.laplacian_inconsistent, 0)
            gradients, laplacians, seconds = scene.effect_stats("diffusion")
            self.assertEqual((gradients, laplacians), (0, 4 * scene.total_steps))  # RK4: 4 stages
            self.assertEqual(scene.effect_stats(ifpm.SCENE_DIFFUSION)[:2], (0, 4 * 410))
            self.assertGreater(seconds, 0.0)
            self.assertGreater(scene.step_seconds, 0.0)
            self.assertGreater(scene.setup_seconds, 0.0)
            self.assertEqual(scene.effect_stats("advection"), (0, 0, 0.0))
            self.assertTrue(scene.has_effect("diffusion") and scene.has_effect("boundary"))
            self.assertFalse(scene.has_effect("advection") or scene.has_effect(ifpm.SCENE_SOURCE))

            u, x, region = scene.field(), scene.positions(), scene.regions()
            self.assertEqual((u.shape, u.dtype), ((1089,), np.float64))
            self.assertEqual((x.shape, x.dtype), ((1089, 2), np.float64))
            self.assertEqual((region.shape, region.dtype), ((1089,), np.uint32))
            self.assertTrue(set(np.unique(region).tolist()) <= {0, 1, 2})
            # The grid of 33 x 33 includes both faces, and [boundary] holds 0 on them.
            self.assertEqual((x.min(), x.max()), (0.0, 1.0))
            on_a_face = np.any((x == 0.0) | (x == 1.0), axis=1)
            np.testing.assert_array_equal(region[on_a_face], ifpm.SCENE_REGION_BOUNDARY)
            np.testing.assert_array_equal(u[on_a_face], 0.0)
            self.assertTrue(scene.has_exact)
            exact = scene.exact()
            np.testing.assert_allclose(exact, np.exp(-2 * np.pi**2 * 0.05) * np.sin(np.pi * x[:, 0])
                                       * np.sin(np.pi * x[:, 1]), rtol=0, atol=1e-15)
            np.testing.assert_allclose(u, exact, rtol=0, atol=1e-2)

            final = u.copy()
            u[:] = 7.0  # a copy: the scene's field is unchanged
            np.testing.assert_array_equal(scene.field(), final)

    def test_reaction_only_1d_from_string(self):
        with ifpm.Scene.from_string(REACTION_1D, "reaction.ini") as scene:
            self.assertFalse(scene.has_effect("diffusion"))
            self.assertTrue(scene.has_effect("reaction"))
            self.assertEqual(scene.laplacian, "")
            self.assertEqual(scene.get("scene.method"), "fpm")
            self.assertEqual(scene.get("time.integrator"), "euler")
            self.assertEqual(scene.get("scene.kernel"), "cubic_spline")  # a default
            self.assertIsNone(scene.get("effects.diffusion"))  # optional and not given
            self.assertIsNone(scene.get("effects.no_such_key"))
            scene.start()
            self.assertEqual((scene.size, scene.total_steps, scene.dt), (5, 10, 0.01))
            np.testing.assert_array_equal(scene.positions(), [[0.0], [0.25], [0.5], [0.75], [1.0]])
            np.testing.assert_array_equal(scene.field(), 1.0)
            np.testing.assert_array_equal(scene.rhs(), -2.0)  # no [boundary]: every particle evolves
            scene.run()
            self.assertEqual(scene.steps_taken, 10)
            np.testing.assert_allclose(scene.field(), (1 - 0.02) ** 10, rtol=0, atol=1e-14)
            self.assertEqual(scene.effect_stats("reaction")[:2], (0, 0))  # no derivative
            self.assertFalse(scene.has_exact)
            self.assertError(ifpm.EINVAL, ["ifpm_scene_get_exact"], scene.exact)

    def test_step_by_step(self):
        with ifpm.Scene.from_string(REACTION_1D) as scene:
            scene.step()  # starts the scene
            self.assertTrue(scene.started)
            self.assertEqual(scene.steps_taken, 1)
            self.assertAlmostEqual(scene.time, 0.01, delta=1e-17)
            np.testing.assert_allclose(scene.field(), 0.98, rtol=0, atol=1e-15)
            scene.run()  # from step 1 to the end
            self.assertEqual(scene.steps_taken, 10)
            np.testing.assert_allclose(scene.field(), 0.98**10, rtol=0, atol=1e-14)

    def test_progress_callback(self):
        calls = []
        with ifpm.Scene.from_string(REACTION_1D) as scene:
            scene.run(lambda step, total_steps, t: calls.append((step, total_steps, t)))
        self.assertEqual([step for step, _, _ in calls], list(range(1, 11)))
        self.assertTrue(all(total_steps == 10 for _, total_steps, _ in calls))
        times = [t for _, _, t in calls]
        self.assertEqual(times, sorted(times))
        self.assertAlmostEqual(times[-1], 0.1, delta=1e-15)
        self.assertEqual(calls[-1][0], calls[-1][1])

    def test_exception_in_progress_callback_stops_the_run(self):
        class Stop(Exception):
            pass

        calls = []

        def stop_at_three(step, total_steps, t):
            calls.append(step)
            if step == 3:
                raise Stop(f"stop at {step}")

        with ifpm.Scene.from_string(REACTION_1D) as scene:
            with self.assertRaises(Stop) as caught:
                scene.run(stop_at_three)
            self.assertEqual(str(caught.exception), "stop at 3")
            # ifpm_scene_stop ended the C loop after that step; a later run goes on to t_end.
            self.assertEqual(calls, [1, 2, 3])
            self.assertEqual(scene.steps_taken, 3)
            self.assertAlmostEqual(scene.time, 0.03, places=15)
            scene.run(lambda step, total_steps, t: calls.append(step))
            self.assertEqual(scene.steps_taken, 10)
            np.testing.assert_allclose(scene.field(), (1 - 0.02) ** 10, rtol=0, atol=1e-14)
        with ifpm.Scene.from_string(REACTION_1D) as scene:
            self.assertError(ifpm.EINVAL, ["Scene.run: progress is 5"], scene.run, 5)
            self.assertFalse(scene.started)

    def test_malformed_scene_names_file_line_and_key(self):
        bad_method = REACTION_1D.replace("method = fpm", "method = fem")
        self.assertError(ifpm.EINVAL, ["bad.ini:3: [scene] method: unknown method 'fem'"],
                         ifpm.Scene.from_string, bad_method, "bad.ini")
        bad_number = REACTION_1D.replace("reaction = 2", "reaction = fast")
        self.assertError(ifpm.EINVAL, ["bad.ini:12: [effects] reaction: 'fast' is not a number"],
                         ifpm.Scene.from_string, bad_number, "bad.ini")
        self.assertError(ifpm.EINVAL, ["<string>:"], ifpm.Scene.from_string, bad_method, None)
        self.assertError(ifpm.EINVAL, ["no_such_scene.ini"], ifpm.Scene.from_file,
                         SCENES_DIR / "no_such_scene.ini")

    def test_overrides(self):
        with ifpm.Scene.from_string(REACTION_1D, "r.ini") as scene:
            self.assertError(ifpm.EINVAL, ["unknown key 'effects.difusion'"], scene.set, "effects.difusion",
                             "1")
            self.assertError(ifpm.EINVAL, ["r.ini (override): [effects] reaction: 'much' is not a number"],
                             scene.set, "effects.reaction", "much")
            self.assertEqual(scene.get("effects.reaction"), "2")  # a refused value changes nothing
            self.assertError(ifpm.EINVAL, ["[scene] method: required key is missing"], scene.set,
                             "scene.method", "")
            scene.set("effects.diffusion", "0.5")
            self.assertTrue(scene.has_effect("diffusion"))
            self.assertEqual(scene.laplacian, "positive")
            scene.set("effects.diffusion", None)  # None removes an optional key, like ""
            self.assertFalse(scene.has_effect("diffusion"))
            scene.set("effects.reaction", "1")
            scene.start()
            self.assertError(ifpm.ESTATE, ["ifpm_scene_set"], scene.set, "effects.reaction", "3")
            self.assertError(ifpm.ESTATE, [], scene.set_many, {"effects.reaction": "3"})
            scene.run()
            np.testing.assert_allclose(scene.field(), 0.99**10, rtol=0, atol=1e-14)

    def test_set_many_applies_keys_together(self):
        with heat2d({"scene.method": "sph", "particles.n": "17 17"}) as scene:
            self.assertEqual(scene.get("scene.method"), "sph")
            self.assertEqual(scene.laplacian, "brookshaw")
            scene.run()
            self.assertEqual(scene.size, 17 * 17)
            self.assertEqual(scene.laplacian, "brookshaw")
            self.assertEqual(scene.effect_stats("diffusion")[:2], (0, 4 * scene.total_steps))
            self.assertLess(scene.errors()[0], 0.05)  # SPH at dx = 1/16: doc/scenes.md gives 1.59e-2
        with ifpm.Scene.from_string(REACTION_1D) as scene:
            # A grid needs dim counts: the whole set is refused and nothing changes.
            self.assertError(ifpm.EINVAL, ["[particles] n"], scene.set_many,
                             {"particles.layout": "grid", "particles.n": "5 5"})
            self.assertEqual(scene.get("particles.n"), "5")
            scene.set_many({})  # nothing to change
            scene.set_many({"particles.layout": "random", "particles.n": "30", "effects.reaction": None,
                            "effects.source": "1"})
            self.assertEqual(scene.get("particles.layout"), "random")
            self.assertFalse(scene.has_effect("reaction"))
            scene.run()
            self.assertEqual(scene.size, 30)
            np.testing.assert_allclose(scene.field(), 1.1, rtol=0, atol=1e-14)  # u' = 1 to t = 0.1

    def test_results_before_start_are_estate(self):
        with heat2d() as scene:
            for method in (scene.field, scene.positions, scene.regions, scene.exact, scene.rhs,
                           scene.errors, scene.write_output):
                with self.subTest(method=method.__name__):
                    self.assertError(ifpm.ESTATE, [], method)
            self.assertEqual((scene.size, scene.total_steps, scene.dt, scene.time), (0, 0, 0.0, 0.0))
            self.assertEqual(scene.setup_seconds, 0.0)
            self.assertFalse(scene.started)

    def test_rhs_is_the_diffusion_of_the_initial_field(self):
        # u = sin(pi x) sin(pi y): du/dt = D lap(u) = -2 pi^2 u in the interior, 0 on the faces.
        with heat2d() as scene:
            scene.start()
            x, dudt = scene.positions(), scene.rhs()
            interior = scene.regions() == ifpm.SCENE_REGION_INTERIOR
            expected = -2 * np.pi**2 * np.sin(np.pi * x[:, 0]) * np.sin(np.pi * x[:, 1])
            # The positive stencil is exact for quadratics: second order, dx = 1/32.
            np.testing.assert_allclose(dudt[interior], expected[interior], rtol=0, atol=2e-2 * 2 * np.pi**2)
            np.testing.assert_array_equal(dudt[scene.regions() == ifpm.SCENE_REGION_BOUNDARY], 0.0)
            self.assertEqual(scene.effect_stats("diffusion")[1], 1)  # counts like one stage

    def test_write_output(self):
        with tempfile.TemporaryDirectory() as tmp:
            csv = pathlib.Path(tmp, "sub", "r.csv")
            with ifpm.Scene.from_string(REACTION_1D) as scene:
                scene.set("output.csv", str(csv))
                scene.set("output.every", "5")
                scene.run()  # steps 0, 5 and 10
                scene.write_output()  # one more row
            lines = csv.read_text().splitlines()
        self.assertTrue(lines[0].startswith("step,t,l2_error,linf_error"))
        self.assertEqual([line.split(",")[0] for line in lines[1:]], ["0", "5", "10", "10"])

    def test_python_argument_checks(self):
        self.assertError(ifpm.EINVAL, ["Scene: create one with Scene.from_file"], ifpm.Scene)
        self.assertError(ifpm.EINVAL, ["Scene.from_file: path is 42"], ifpm.Scene.from_file, 42)
        self.assertError(ifpm.EINVAL, ["Scene.from_file: path is b'x.ini'"], ifpm.Scene.from_file, b"x.ini")
        self.assertError(ifpm.EINVAL, ["Scene.from_file: path contains a NUL"], ifpm.Scene.from_file, "a\0b")
        self.assertError(ifpm.EINVAL, ["Scene.from_string: text is b'[scene]'"], ifpm.Scene.from_string,
                         b"[scene]")
        self.assertError(ifpm.EINVAL, ["Scene.from_string: name is 3"], ifpm.Scene.from_string,
                         REACTION_1D, 3)
        with ifpm.Scene.from_file(str(SCENES_DIR / "heat2d.ini")) as scene:  # a str path too
            self.assertError(ifpm.EINVAL, ["Scene.set: key is 1"], scene.set, 1, "x")
            self.assertError(ifpm.EINVAL, ["Scene.set: value of 'effects.diffusion' is 0.5, must be a str"],
                             scene.set, "effects.diffusion", 0.5)
            self.assertError(ifpm.EINVAL, ["contains a NUL"], scene.set, "effects.diffusion", "1\0 2")
            self.assertError(ifpm.EINVAL, ["Scene.set_many: overrides is list, must be a mapping"],
                             scene.set_many, [("scene.method", "sph")])
            self.assertError(ifpm.EINVAL, ["Scene.set_many: value of 'particles.n' is 17"], scene.set_many,
                             {"scene.method": "sph", "particles.n": 17})
            self.assertEqual(scene.get("scene.method"), "fpm")  # nothing was applied
            self.assertError(ifpm.EINVAL, ["Scene.get: key is None"], scene.get, None)
            self.assertError(ifpm.EINVAL, ["unknown effect 'conduction' (diffusion, advection, reaction, "
                                           "source, boundary, pressure, viscosity, body_force, density_diffusion, "
                                           "shifting)"], scene.has_effect, "conduction")
            self.assertError(ifpm.EINVAL, ["unknown effect 10"], scene.effect_stats, ifpm.SCENE_EFFECT_COUNT)
            self.assertError(ifpm.EINVAL, ["Scene.effect_evaluations: unknown effect 10"],
                             scene.effect_evaluations, ifpm.SCENE_EFFECT_COUNT)
            self.assertError(ifpm.EINVAL, ["Scene.effect_evaluations: unknown effect 'conduction'"],
                             scene.effect_evaluations, "conduction")
            self.assertError(ifpm.EINVAL, ["unknown effect -1"], scene.has_effect, -1)
            self.assertError(ifpm.EINVAL, ["unknown effect 4294967296"], scene.has_effect, 2**32)
            self.assertError(ifpm.EINVAL, ["effect is 1.0"], scene.effect_stats, 1.0)

    def test_effect_names_match_the_constants(self):
        self.assertEqual(ifpm.SCENE_EFFECTS, ("diffusion", "advection", "reaction", "source", "boundary",
                                              "pressure", "viscosity", "body_force", "density_diffusion",
                                              "shifting"))
        self.assertEqual(len(ifpm.SCENE_EFFECTS), ifpm.SCENE_EFFECT_COUNT)
        for name in ifpm.SCENE_EFFECTS:
            self.assertEqual(ifpm.SCENE_EFFECTS.index(name), getattr(ifpm, "SCENE_" + name.upper()))

    def test_flow_at_t0_and_after_one_step(self):
        # At t = 0 the velocity, density and pressure are the [flow] expressions at the
        # particles: the density rho0 + p / c0^2 of the linear equation of state
        # p = c0^2 (rho - rho0), rho0 = 1, c0 = 10, from which the pressure is computed back
        # (c0^2 = 100 times the density's rounding).
        with ifpm.Scene.from_string(FLOW_2D, "flow.ini") as scene:
            for effect in ("pressure", "viscosity", "shifting"):
                self.assertTrue(scene.has_effect(effect), effect)
            for effect in ("body_force", "density_diffusion", "diffusion"):
                self.assertFalse(scene.has_effect(effect), effect)
            for method in (scene.velocity, scene.pressure, scene.density):
                with self.subTest(method=method.__name__):
                    self.assertError(ifpm.ESTATE, [f"ifpm_scene_get_{method.__name__}"], method)
            self.assertEqual(scene.effect_evaluations("pressure"), 0)
            scene.start()
            self.assertEqual(scene.size, 144)
            x = scene.positions()
            v = scene.velocity()
            self.assertEqual((v.shape, v.dtype), ((144, 2), np.float64))
            two_pi_x, two_pi_y = 2 * np.pi * x[:, 0], 2 * np.pi * x[:, 1]
            np.testing.assert_allclose(v[:, 0], -np.cos(two_pi_x) * np.sin(two_pi_y), rtol=0, atol=1e-14)
            np.testing.assert_allclose(v[:, 1], np.sin(two_pi_x) * np.cos(two_pi_y), rtol=0, atol=1e-14)
            p0 = -(np.cos(2 * two_pi_x) + np.cos(2 * two_pi_y)) / 4
            rho, p = scene.density(), scene.pressure()
            self.assertEqual((rho.shape, p.shape), ((144,), (144,)))
            np.testing.assert_allclose(rho, 1 + p0 / 100, rtol=0, atol=1e-14)
            np.testing.assert_allclose(p, p0, rtol=0, atol=1e-12)
            first = v.copy()
            v[:] = 7.0  # a copy: the scene's velocities are unchanged
            np.testing.assert_array_equal(scene.velocity(), first)
            scene.step()
            self.assertGreater(scene.effect_evaluations("pressure"), 0)
            self.assertEqual(scene.effect_evaluations(ifpm.SCENE_PRESSURE), scene.effect_evaluations("pressure"))
            self.assertEqual(scene.effect_evaluations("body_force"), 0)
            self.assertEqual(scene.effect_evaluations(ifpm.SCENE_BODY_FORCE), 0)

    def test_flow_errors_are_pysph_s(self):
        # taylor_green.ini's [exact]: the errors the library reports equal PySPH's definitions
        # computed here from the getters.
        with ifpm.Scene.from_file(SCENES_DIR / "taylor_green.ini") as scene:
            scene.set_many({"particles.n": "12 12", "time.t_end": "0.02", "output.vtk": "", "output.csv": ""})
            scene.run()
            l1, linf, l1_p = scene.flow_errors()
            x, v, p, t = scene.positions(), scene.velocity(), scene.pressure(), scene.time
            b = -8 * np.pi ** 2 / 100
            ue = -np.exp(b * t) * np.cos(2 * np.pi * x[:, 0]) * np.sin(2 * np.pi * x[:, 1])
            ve = np.exp(b * t) * np.sin(2 * np.pi * x[:, 0]) * np.cos(2 * np.pi * x[:, 1])
            pe = -np.exp(2 * b * t) * (np.cos(4 * np.pi * x[:, 0]) + np.cos(4 * np.pi * x[:, 1])) / 4
            speed, exact = np.hypot(v[:, 0], v[:, 1]), np.hypot(ue, ve)
            self.assertAlmostEqual(l1, np.mean(np.abs(speed - exact)) / np.mean(exact), delta=1e-12)
            self.assertAlmostEqual(linf, abs(speed.max() - exact.max()) / exact.max(), delta=1e-12)
            self.assertAlmostEqual(l1_p, np.mean(np.abs((p - p.mean()) - (pe - pe.mean()))) / np.abs(pe).max(),
                                   delta=1e-12)
            self.assertGreater(l1, 0)
        with ifpm.Scene.from_string(FLOW_2D, "flow.ini") as scene:  # no [exact]
            scene.start()
            self.assertError(ifpm.EINVAL, ["ifpm_scene_flow_errors", "[exact] velocity"], scene.flow_errors)

    def test_a_field_scene_is_not_a_flow(self):
        with ifpm.Scene.from_string(REACTION_1D, "reaction.ini") as scene:
            scene.start()
            for method in (scene.velocity, scene.pressure, scene.density):
                with self.subTest(method=method.__name__):
                    self.assertError(ifpm.EINVAL, [f"ifpm_scene_get_{method.__name__}", "reaction.ini",
                                                   "not a flow"], method)
            np.testing.assert_array_equal(scene.field(), 1.0)  # the field scene's own state is untouched
            scene.step()
            self.assertEqual(scene.effect_evaluations("reaction"), 1)  # Euler: one stage
            self.assertEqual(scene.effect_evaluations("pressure"), 0)

    def test_with_closes(self):
        with ifpm.Scene.from_string(REACTION_1D) as scene:
            self.assertFalse(scene.closed)
            self.assertIn("method=fpm", repr(scene))
        self.assertTrue(scene.closed)
        self.assertEqual(repr(scene), "<ifpm.Scene closed>")
        scene.close()  # a second close is harmless
        self.assertError(ifpm.ESTATE, ["Scene: used after close()"], scene.run)
        self.assertError(ifpm.ESTATE, ["Scene: used after close()"], lambda: scene.time)

    def test_operation_counts(self):
        with ifpm.Scene.from_string(REACTION_1D) as scene:
            names = list(scene.operation_counts())
            self.assertEqual(scene.operation_counts(), dict.fromkeys(names, 0))  # nothing done yet
            scene.run()
            # Reaction only, Euler: one right-hand side per step and no derivative at all.
            self.assertEqual(scene.operation_counts(), {**dict.fromkeys(names, 0), "rhs_evaluations": 10})
        # heat2d (positive stencil, Dirichlet band, RK4) plus advection: 10 steps of 4 stages.
        with heat2d({"particles.n": "9 9", "time.dt": "0.005", "effects.advection": "1 0"}) as scene:
            scene.run()
            self.assertEqual(scene.total_steps, 10)
            self.assertEqual(scene.operation_counts(), {
                "approximator_builds": 1, "laplacian_stencil_builds": 1, "rhs_evaluations": 40,
                "gradient_applications": 40, "laplacian_applications": 40, "stencil_applications": 40,
                "source_evaluations": 0, "boundary_impositions": 1 + 40})

    def test_operation_counts_struct_matches_the_header(self):
        header = (INCLUDE_DIR / "ifpm_scene.h").read_text()
        body = re.search(r"typedef struct \{(.*?)\} ifpm_scene_counts;", header, re.S)[1]
        fields = re.findall(r"^\s*(\w+)\s+(\w+);", re.sub(r"/\*.*?\*/", "", body, flags=re.S), re.M)
        self.assertEqual(len(fields), 8)
        self.assertEqual([(ctype, name) for ctype, name in fields],
                         [("size_t", name) for name, _ in ifpm._library.SceneCountsStruct._fields_])
        self.assertTrue(all(ctype is ctypes.c_size_t for _, ctype in ifpm._library.SceneCountsStruct._fields_))


if __name__ == "__main__":
    print(f"ifpm {ifpm.version()} from {ifpm.library_path}")
    runner = unittest.TextTestRunner(stream=sys.stdout, verbosity=2, resultclass=CaseLinesResult)
    unittest.main(testRunner=runner)
