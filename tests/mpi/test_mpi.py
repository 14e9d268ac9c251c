"""Tests of ifpm.mpi under mpirun -np P (P = 1, 2, 3): each rank draws its own particles (a
different number on each, none on one), the union is gathered with mpi4py, and every rank checks
its part of ifpm.mpi.Approximator's answer against ifpm.Approximator on that union; then errors
raised on one rank, which every rank must raise alike.

Run by meson (suite 'mpi'), which sets IFPM_LIBRARY, IFPM_MPI_LIBRARY and PYTHONPATH. Each case
runs on every rank; rank 0 prints one cmocka-style line per case, "[       OK ] name" or
"[  FAILED  ] name", for the verdict of all ranks (tools/test_summary.py counts them). Every
case makes all its collective calls before it asserts anything, so that a rank failing an
assertion leaves no other waiting.
"""
import os
import sys
import unittest
import unittest.mock

import numpy as np
from mpi4py import MPI

import ifpm
import ifpm.mpi

COMM = MPI.COMM_WORLD
RANK, SIZE = COMM.Get_rank(), COMM.Get_size()
# ifpm_mpi.h: results equal the union's to 1e-13 relative (to the largest value, gradient
# component or condition number of the serial answer).
TOLERANCE = 1e-13
DIM = 2


def field(x):
    return np.sin(1.3 * x[:, 0]) + 0.5 * x[:, 0] ** 2 + np.cos(0.7 * x[:, 1]) * x[:, 0]


def local_particles(seed, empty_rank=None):
    """This rank's own particles (60 + 45 * rank, none on empty_rank) and volumes, and the
    union gathered from all ranks in rank order, with this rank's slice of it."""
    rng = np.random.default_rng([seed, RANK])
    n_local = 0 if RANK == empty_rank else 60 + 45 * RANK
    x = rng.random((n_local, DIM))
    volumes = (0.5 + rng.random(n_local)) / 300
    parts = COMM.allgather((x, volumes))
    first = sum(part[0].shape[0] for part in parts[:RANK])
    union_x = np.concatenate([part[0] for part in parts])
    union_volumes = np.concatenate([part[1] for part in parts])
    return x, volumes, union_x, union_volumes, slice(first, first + n_local)


class AgainstSerial(unittest.TestCase):
    """ifpm.mpi against ifpm on the union, value, gradient, cond and flags."""

    def compare(self, method, seed, with_volumes, empty_rank=None, **params):
        x, volumes, union_x, union_volumes, mine = local_particles(seed, empty_rank)
        kernel = None if method == "ifpm" else ifpm.Kernel("cubic_spline", DIM, 0.12)
        particles = ifpm.Particles(union_x)
        if with_volumes:
            particles.volumes = union_volumes
        with ifpm.Approximator(method, particles, kernel=kernel, **params) as serial:
            serial_value, serial_grad = serial.apply(field(union_x))
            serial_cond, serial_flags = serial.diagnostics()
        with ifpm.mpi.Approximator(COMM, method, DIM, kernel, **params) as approx:
            approx.init(x, volumes if with_volumes else None)
            value, grad = approx.apply(field(x))
            cond, flags = approx.diagnostics()
            local_size, owned, ghosts = approx.local_size, approx.owned, approx.ghosts
        owned_total = COMM.allreduce(owned)

        self.assertEqual(local_size, x.shape[0])
        self.assertEqual(owned_total, union_x.shape[0])
        if SIZE == 1:
            self.assertEqual(ghosts, 0)
        self.assertEqual(value.shape, (x.shape[0],))
        self.assertEqual(grad.shape, (x.shape[0], DIM))
        value_scale, grad_scale = np.abs(serial_value).max(), np.abs(serial_grad).max()
        self.assertGreater(value_scale, 0.1)
        self.assertGreater(grad_scale, 0.1)
        np.testing.assert_allclose(value, serial_value[mine], rtol=0, atol=TOLERANCE * value_scale)
        np.testing.assert_allclose(grad, serial_grad[mine], rtol=0, atol=TOLERANCE * grad_scale)
        np.testing.assert_allclose(cond, serial_cond[mine], rtol=0, atol=TOLERANCE * serial_cond.max())
        np.testing.assert_array_equal(flags, serial_flags[mine])

    def test_sph_2d(self):
        self.compare("sph", 11, with_volumes=False)

    def test_fpm_2d_volumes(self):
        self.compare("fpm", 12, with_volumes=True)

    def test_ifpm_2d(self):
        self.compare("ifpm", 13, with_volumes=False)

    def test_fpm_2d_automatic_supports(self):
        # each particle's support from its 10th nearest in the union (ifpm.Approximator's
        # support_neighbours), with volumes
        self.compare("fpm", 15, with_volumes=True, support_neighbours=10, support_factor=1.6)

    def test_fpm_2d_a_rank_with_no_particle(self):
        # the middle rank (rank 0 when alone) holds none: with one rank only, no particle at
        # all, which is an error; so it is rank 1 of 2 or 3, and no rank on a single one
        self.compare("fpm", 14, with_volumes=False, empty_rank=1 if SIZE > 1 else None,
                     cond_max=1e6, threads=1)

    def test_fpm_2d_several_fields(self):
        # f (n_local, k): one exchange of k fields, against the serial k-field apply on the
        # union (1e-13) and against k single distributed applies (bit for bit)
        x, _, union_x, _, mine = local_particles(15)
        kernel = ifpm.Kernel("cubic_spline", DIM, 0.12)
        fields = lambda points: np.stack([field(points), points[:, 0] * points[:, 1], 3 * field(points)], axis=1)
        with ifpm.Approximator("fpm", ifpm.Particles(union_x), kernel=kernel) as serial:
            serial_value, serial_grad = serial.apply(fields(union_x))
        with ifpm.mpi.Approximator(COMM, "fpm", DIM, kernel) as approx:
            approx.init(x)
            value, grad = approx.apply(fields(x))
            singles = [approx.apply(fields(x)[:, c]) for c in range(3)]
            halo_size, ghosts = approx.halo_size, approx.ghosts
            bytes_one, bytes_three = approx.apply_bytes(), approx.apply_bytes(3)
        halo_total, ghost_total = COMM.allreduce(halo_size), COMM.allreduce(ghosts)

        self.assertEqual(value.shape, (x.shape[0], 3))
        self.assertEqual(grad.shape, (x.shape[0], 3, DIM))
        np.testing.assert_allclose(value, serial_value[mine], rtol=0,
                                   atol=TOLERANCE * np.abs(serial_value).max())
        np.testing.assert_allclose(grad, serial_grad[mine], rtol=0, atol=TOLERANCE * np.abs(serial_grad).max())
        for c, (single_value, single_grad) in enumerate(singles):
            np.testing.assert_array_equal(value[:, c], single_value)
            np.testing.assert_array_equal(grad[:, c, :], single_grad)
        # every ghost a rank received is a halo item its owner sent
        self.assertEqual(halo_total, ghost_total)
        self.assertEqual(bytes_three, 3 * bytes_one)
        if SIZE == 1:
            self.assertEqual((halo_size, bytes_one), (0, 0))
        else:
            self.assertGreaterEqual(bytes_one, 8 * halo_size)
            self.assertGreater(COMM.allreduce(bytes_one), 0)


class Errors(unittest.TestCase):
    """A failure on one rank is the same ifpm.Error on every rank."""

    def setUp(self):
        self.kernel = ifpm.Kernel("cubic_spline", DIM, 0.12)
        self.x = np.random.default_rng([20, RANK]).random((40 + RANK, DIM))

    def raised_everywhere(self, call):
        """The Error call() raised here, after checking every rank raised one with this code
        and message."""
        try:
            call()
        except ifpm.Error as error:
            caught = error
        else:
            caught = None
        everyone = COMM.allgather(None if caught is None else (caught.code, caught.message))
        self.assertIsNotNone(caught, "no Error on this rank")
        self.assertEqual(everyone, [everyone[0]] * SIZE, "the ranks raised different errors")
        return caught

    def test_parameter_refused_on_one_rank(self):
        approx = ifpm.mpi.Approximator(COMM, "fpm", DIM, self.kernel)
        cond_max = -1.0 if RANK == SIZE - 1 else 1e8
        error = self.raised_everywhere(lambda: approx.set_param("cond_max", cond_max))
        # the refused value left the approximator usable
        approx.init(self.x)
        value, _ = approx.apply(field(self.x))
        approx.close()
        self.assertEqual(error.code, ifpm.EINVAL)
        self.assertTrue(error.message.startswith(f"ifpm_mpi_approx_set_param: rank {SIZE - 1}: "),
                        error.message)
        self.assertEqual(value.shape, (self.x.shape[0],))

    def test_unknown_parameter_name_on_one_rank(self):
        approx = ifpm.mpi.Approximator(COMM, "sph", DIM, self.kernel)
        name = "no_such_parameter" if RANK == 0 else "cond_max"
        error = self.raised_everywhere(lambda: approx.set_param(name, 1e6))
        approx.close()
        self.assertEqual(error.code, ifpm.EINVAL)
        self.assertTrue(error.message.startswith("ifpm.mpi.Approximator.set_param: rank 0: unknown parameter"),
                        error.message)

    def test_short_field_on_one_rank(self):
        approx = ifpm.mpi.Approximator(COMM, "sph", DIM, self.kernel)
        approx.init(self.x)
        f = field(self.x)
        if RANK == SIZE - 1:
            f = f[:-1]
        error = self.raised_everywhere(lambda: approx.apply(f))
        approx.close()
        self.assertEqual(error.code, ifpm.EBADLEN)
        last_size = 40 + SIZE - 1  # the particles of the last rank (setUp)
        self.assertIn(f"rank {SIZE - 1}: f has {last_size - 1} values, expected {last_size}", error.message)

    def test_fields_differ_on_one_rank(self):
        # k fields on every rank but the last: the exchanges would not match, so it is EINVAL
        # on every rank (with one rank, k = 0 is refused alike)
        approx = ifpm.mpi.Approximator(COMM, "fpm", DIM, self.kernel)
        approx.init(self.x)
        k = (0 if SIZE == 1 else 2) if RANK == SIZE - 1 else 3
        error = self.raised_everywhere(lambda: approx.apply(np.ones((self.x.shape[0], k))))
        f = np.ones((self.x.shape[0], 3))
        if RANK == SIZE - 1:
            f[5, 2] = np.nan
        nan_error = self.raised_everywhere(lambda: approx.apply(f))
        approx.close()
        self.assertEqual(error.code, ifpm.EINVAL)
        self.assertIn("ifpm_mpi_approx_apply_many: rank ", error.message)
        self.assertEqual(nan_error.code, ifpm.EDOM)
        self.assertIn(f"rank {SIZE - 1}: f[17] is NaN", nan_error.message)

    def test_nan_position_on_one_rank(self):
        approx = ifpm.mpi.Approximator(COMM, "ifpm", DIM)
        x = self.x.copy()
        if RANK == 0:
            x[3, 1] = np.nan
        error = self.raised_everywhere(lambda: approx.init(x))
        approx.close()
        self.assertEqual(error.code, ifpm.EDOM)
        self.assertIn("rank 0", error.message)
        self.assertIn("NaN", error.message)

    def test_apply_before_init(self):
        approx = ifpm.mpi.Approximator(COMM, "ifpm", DIM)
        error = self.raised_everywhere(lambda: approx.apply(np.zeros(0)))
        approx.close()
        self.assertEqual(error.code, ifpm.ESTATE)

    def test_bad_method_and_communicator(self):
        unknown = self.raised_everywhere(lambda: ifpm.mpi.Approximator(COMM, "nonesuch", DIM))
        null = self.raised_everywhere(lambda: ifpm.mpi.Approximator(MPI.COMM_NULL, "ifpm", DIM))
        self.assertEqual(unknown.code, ifpm.EINVAL)
        self.assertIn("unknown method 'nonesuch'", unknown.message)
        self.assertEqual(null.code, ifpm.EINVAL)
        self.assertIn("MPI_COMM_NULL", null.message)
        with self.assertRaises(ifpm.Error) as caught:
            ifpm.mpi.Approximator(3, "ifpm", DIM)
        self.assertIn("must be an mpi4py communicator", caught.exception.message)

    def test_without_mpi4py(self):
        # The module is imported already; constructing is what needs mpi4py.
        with unittest.mock.patch.dict(sys.modules, {"mpi4py": None, "mpi4py.MPI": None}):
            with self.assertRaises(ImportError) as caught:
                ifpm.mpi.Approximator(COMM, "ifpm", DIM)
        self.assertIn("python3-mpi4py", str(caught.exception))


HEAT = """
[scene]
dim = 2
method = {method}
[particles]
layout = grid
n = 17 17
lo = 0 0
hi = 1 1
[field]
initial = sin(pi*x) * sin(pi*y)
[effects]
diffusion = 1
[boundary]
dirichlet = 0
[time]
t_end = 0.01
integrator = rk2
[output]
exact = exp(-2*pi^2*t) * sin(pi*x) * sin(pi*y)
"""


class Scenes(unittest.TestCase):
    """ifpm.mpi.distribute(scene, comm) against the same scene on this process alone."""

    def compare(self, method):
        with ifpm.Scene.from_string(HEAT.format(method=method)) as serial:
            serial.run()
            serial_u, serial_errors, serial_bytes = serial.field(), serial.errors(), serial.exchanged_bytes()
        with ifpm.Scene.from_string(HEAT.format(method=method)) as scene:
            ifpm.mpi.distribute(scene, COMM)
            scene.run()
            u, errors, (setup_bytes, step_bytes) = scene.field(), scene.errors(), scene.exchanged_bytes()
            rhs = scene.operation_counts()["rhs_evaluations"]
        self.assertEqual(serial_bytes, (0, 0))
        np.testing.assert_allclose(u, serial_u, rtol=0, atol=1e-12 * np.abs(serial_u).max())
        np.testing.assert_allclose(errors, serial_errors, rtol=1e-12)
        # 17 x 17 particles, the 64 of the band fixed: 225 Laplacian rows, the others' sent here
        free = 17 * 17 - 64
        others = free - (free * (RANK + 1) // SIZE - free * RANK // SIZE)
        self.assertEqual(step_bytes, 8 * others * rhs)
        self.assertEqual(setup_bytes, 16 * others)

    def test_fpm(self):
        self.compare("fpm")

    def test_ifpm(self):
        self.compare("ifpm")

    def test_started_scene_refused_on_every_rank(self):
        with ifpm.Scene.from_string(HEAT.format(method="sph")) as scene:
            if RANK == SIZE - 1:
                scene.start()
            with self.assertRaises(ifpm.Error) as raised:
                ifpm.mpi.distribute(scene, COMM)
        self.assertIn(f"rank {SIZE - 1}: the scene has already started", str(raised.exception))


class Loading(unittest.TestCase):
    def test_one_libifpm_in_the_process(self):
        # libifpm_mpi's libifpm.so.0 must be the package's own: one copy, one set of type objects.
        ifpm.mpi.Approximator(COMM, "ifpm", DIM).close()
        with open("/proc/self/maps", encoding="utf-8") as maps:
            mapped = {line.split()[-1] for line in maps if len(line.split()) == 6}
        libifpm = {os.path.realpath(path) for path in mapped if os.path.basename(path).startswith("libifpm.so")}
        libifpm_mpi = {path for path in mapped if os.path.basename(path).startswith("libifpm_mpi.so")}
        self.assertEqual(len(libifpm), 1, libifpm)
        self.assertEqual(len(libifpm_mpi), 1, libifpm_mpi)
        self.assertEqual(os.path.realpath(ifpm.library_path), libifpm.pop())


class RankAgreedResult(unittest.TextTestResult):
    """After each case, the verdict of all ranks: rank 0 prints one line per case."""

    def startTest(self, test):
        super().startTest(test)
        self._case_failed = False

    def addFailure(self, test, err):
        super().addFailure(test, err)
        self._case_failed = True

    def addError(self, test, err):
        super().addError(test, err)
        self._case_failed = True

    def addSkip(self, test, reason):
        super().addSkip(test, reason)
        self._case_failed = True  # every case is expected to run

    def stopTest(self, test):
        super().stopTest(test)
        failed_on = [rank for rank, failed in enumerate(COMM.allgather(self._case_failed)) if failed]
        if RANK == 0:
            if failed_on:
                self.stream.writeln(f"[  FAILED  ] {test.id()} (on rank(s) {failed_on})")
            else:
                self.stream.writeln(f"[       OK ] {test.id()}")
            self.stream.flush()


if __name__ == "__main__":
    if RANK == 0:
        print(f"ifpm {ifpm.version()} from {ifpm.library_path}, {SIZE} rank(s), mpi4py on "
              f"{MPI.Get_library_version().splitlines()[0]}")
    # The other ranks' unittest reports go to stderr, away from the case lines.
    runner = unittest.TextTestRunner(stream=sys.stdout if RANK == 0 else sys.stderr, verbosity=2,
                                     resultclass=RankAgreedResult)
    unittest.main(testRunner=runner)
