"""End-to-end test of the ifpm-scene command (standard library only).

usage: test_cli.py IFPM_SCENE_EXECUTABLE EXAMPLES_SCENES_DIR

Runs a small heat scene and checks the summary, the CSV (header, one row per output step,
cumulative counts, errors) and the VTK files (each .vtp parses as PolyData with Points, Verts
and PointData "u"; the .pvd lists them); then the refusals: a malformed scene, a bad --set,
a bad command line; --compare; Ctrl-C (exit 130, the step reached written).
"""
import csv
import os
import signal
import subprocess
import sys
import tempfile
import time
import unittest
import xml.etree.ElementTree as ET

EXE = SCENES = None

REQUIRED_COLUMNS = ["step", "t", "l2_error", "linf_error", "gradient_applications", "laplacian_applications"]


def run(*args, cwd=None):
    return subprocess.run([EXE, *args], capture_output=True, text=True, timeout=60, cwd=cwd)


def numbers(text):
    return [float(word) for word in text.split()]


class ScenesCommand(unittest.TestCase):
    def setUp(self):
        self.directory = tempfile.TemporaryDirectory()
        self.out = os.path.join(self.directory.name, "deep", "er")  # created by the command

    def tearDown(self):
        self.directory.cleanup()

    def small_heat(self, *extra):
        # heat2d on 9 x 9 particles, 10 steps of 0.005, an output every 4 steps
        return run(os.path.join(SCENES, "heat2d.ini"), "--set", "particles.n=9 9", "--set", "time.dt=0.005",
                   "--set", "output.every=4", "--set", "output.vtk=" + os.path.join(self.out, "frames", "heat"),
                   "--set", "output.csv=" + os.path.join(self.out, "heat.csv"), *extra)

    def test_run_writes_csv_and_vtk(self):
        result = self.small_heat()
        self.assertEqual(result.returncode, 0, result.stderr)
        self.assertEqual(result.stderr, "")  # no progress bar: stderr is not a terminal
        self.assertIn("diffusion = 1", result.stdout)
        self.assertIn("l2 = ", result.stdout)

        with open(os.path.join(self.out, "heat.csv"), newline="") as table:
            rows = list(csv.reader(table))
        header, body = rows[0], rows[1:]
        self.assertEqual(header[:len(REQUIRED_COLUMNS)], REQUIRED_COLUMNS)
        self.assertEqual([int(row[0]) for row in body], [0, 4, 8, 10])
        column = {name: [row[k] for row in body] for k, name in enumerate(header)}
        self.assertAlmostEqual(float(column["t"][-1]), 0.05, places=12)
        self.assertLess(float(column["l2_error"][0]), 1e-15)  # the initial field is the exact one
        for name in ("l2_error", "linf_error"):
            self.assertTrue(all(0 <= float(v) < 0.2 for v in column[name]), column[name])
        # cumulative counts: 4 RK4 stages per step, a Laplacian each; FPM's positive-stencil
        # Laplacian applies no gradient
        self.assertEqual([int(v) for v in column["laplacian_applications"]], [0, 16, 32, 40])
        self.assertEqual([int(v) for v in column["gradient_applications"]], [0, 0, 0, 0])

        index = ET.parse(os.path.join(self.out, "frames", "heat.pvd")).getroot()
        datasets = index.findall("./Collection/DataSet")
        self.assertEqual(len(datasets), 4)
        for dataset in datasets:
            self.check_vtp(os.path.join(self.out, "frames", dataset.get("file")), 81)

    def test_summary_names_the_supports(self):
        result = self.small_heat("--set", "scene.support_neighbours=9", "--set", "particles.volumes=density")
        self.assertEqual(result.returncode, 0, result.stderr)
        self.assertIn("method     fpm (kernel cubic_spline, h = 1.2 x spacing; supports 1.5 x the distance to "
                      "the 9-th neighbour; volumes from the density)", result.stdout)
        plain = self.small_heat()
        self.assertIn("method     fpm (kernel cubic_spline, h = 1.2 x spacing)\n", plain.stdout)
        refused = self.small_heat("--set", "scene.support_neighbours=81")
        self.assertEqual(refused.returncode, 1)
        self.assertIn("[scene] support_neighbours: '81': there are only 80 other particles", refused.stderr)

    def test_ctrl_c_stops_after_the_step_with_its_output(self):
        # heat2d with dt = 1e-10: 5 x 10^8 steps, which no machine runs within the test's
        # timeout, so the run is still going whenever SIGINT comes. SIGINT is sent once the
        # step-0 row is on file, which the run writes after the handler is installed: the run
        # stops after some step k >= 1, writes its row, and exits 130, however fast or slow it is.
        table = os.path.join(self.out, "long.csv")
        total_steps = 500000000
        process = subprocess.Popen(
            [EXE, os.path.join(SCENES, "heat2d.ini"), "--set", "time.dt=1e-10",
             "--set", "output.every=1000000000", "--set", "output.vtk=", "--set", "output.csv=" + table],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            # Waiting is all the clock does here: the verdict does not depend on how long it takes.
            # The deadline only keeps a hung set-up from outliving the test.
            deadline = time.monotonic() + 100
            while not self.has_lines(table, 2):  # the header and the row of step 0
                if process.poll() is not None:
                    self.fail("ifpm-scene ended before its first row: " + process.communicate()[1])
                self.assertLess(time.monotonic(), deadline, "no row of step 0 after 100 s")
                time.sleep(0.01)
            process.send_signal(signal.SIGINT)
            stdout, stderr = process.communicate(timeout=100)
        finally:
            if process.poll() is None:
                process.kill()
                process.communicate()
        self.assertEqual(process.returncode, 130, stderr)
        self.assertIn("interrupted at t = ", stderr)
        self.assertIn(f" of {total_steps}); the output of that step is written", stderr)
        self.assertIn("laplacian  positive", stdout)  # the summary is printed
        with open(table, newline="") as handle:
            rows = list(csv.DictReader(handle))
        steps = [int(row["step"]) for row in rows]
        self.assertEqual(len(steps), 2, steps)  # step 0 and the step it stopped at
        self.assertEqual(steps[0], 0)
        self.assertTrue(0 < steps[1] < total_steps, steps)
        self.assertIn(f"(step {steps[1]} of {total_steps})", stderr)

    @staticmethod
    def has_lines(path, count):
        """True once the file at path holds count complete lines."""
        try:
            with open(path) as handle:
                return handle.read().count("\n") >= count
        except FileNotFoundError:
            return False

    def test_div_grad_laplacian_counts_its_gradients(self):
        result = self.small_heat("--set", "scene.laplacian=div_grad")
        self.assertEqual(result.returncode, 0, result.stderr)
        with open(os.path.join(self.out, "heat.csv"), newline="") as table:
            rows = list(csv.DictReader(table))
        # 1 + dim gradient applications per Laplacian
        self.assertEqual([int(row["gradient_applications"]) for row in rows], [0, 48, 96, 120])

    def check_vtp(self, path, n):
        root = ET.parse(path).getroot()
        self.assertEqual(root.get("type"), "PolyData")
        piece = root.find("./PolyData/Piece")
        self.assertEqual(int(piece.get("NumberOfPoints")), n)
        self.assertEqual(int(piece.get("NumberOfVerts")), n)
        points = numbers(piece.find("./Points/DataArray").text)
        self.assertEqual(len(points), 3 * n)
        self.assertTrue(all(0 <= p <= 1 for p in points))
        verts = {array.get("Name"): numbers(array.text) for array in piece.findall("./Verts/DataArray")}
        self.assertEqual(verts["connectivity"], list(range(n)))
        self.assertEqual(verts["offsets"], list(range(1, n + 1)))
        data = {array.get("Name"): numbers(array.text) for array in piece.findall("./PointData/DataArray")}
        self.assertEqual(piece.find("./PointData").get("Scalars"), "u")
        self.assertEqual(len(data["u"]), n)
        self.assertLessEqual(max(abs(e) for e in data["error"]), 0.2)

    def test_errors_empty_without_exact(self):
        result = self.small_heat("--set", "output.exact=", "--quiet")
        self.assertEqual(result.returncode, 0, result.stderr)
        self.assertEqual(result.stdout, "")
        with open(os.path.join(self.out, "heat.csv"), newline="") as table:
            rows = list(csv.DictReader(table))
        self.assertEqual(len(rows), 4)
        self.assertTrue(all(row["l2_error"] == "" and row["linf_error"] == "" for row in rows))

    def test_malformed_scene_names_file_line_and_key(self):
        path = os.path.join(self.directory.name, "bad.ini")
        with open(os.path.join(SCENES, "heat2d.ini")) as original, open(path, "w") as bad:
            lines = original.read().replace("diffusion = 1", "difusion = 1").splitlines()
            bad.write("\n".join(lines) + "\n")
        line = next(k for k, text in enumerate(lines, 1) if text.startswith("difusion"))
        result = run(path, cwd=self.directory.name)
        self.assertEqual(result.returncode, 1)
        self.assertIn(f"{path}:{line}: [effects] difusion: unknown key", result.stderr)
        self.assertFalse(os.path.exists(os.path.join(self.directory.name, "out")))  # nothing ran

    def test_bad_overrides_and_command_lines(self):
        scene = os.path.join(SCENES, "heat2d.ini")
        result = run(scene, "--set", "effects.diffusion=hot")
        self.assertEqual(result.returncode, 1)
        self.assertIn("[effects] diffusion: 'hot' is not a number", result.stderr)
        result = run(scene, "--set", "effects.velocity=1")
        self.assertEqual(result.returncode, 1)
        self.assertIn("unknown key 'effects.velocity'", result.stderr)
        self.assertEqual(run(scene, "--set", "novalue").returncode, 2)
        self.assertEqual(run(scene, "--frobnicate").returncode, 2)
        self.assertEqual(run().returncode, 2)
        self.assertEqual(run(os.path.join(self.directory.name, "missing.ini")).returncode, 1)

    def test_compare_prints_every_method(self):
        result = run(os.path.join(SCENES, "heat2d.ini"), "--compare", "--set", "particles.n=9 9",
                     "--set", "time.dt=0.005", cwd=self.directory.name)
        self.assertEqual(result.returncode, 0, result.stderr)
        rows = {line.split()[0]: line.split() for line in result.stdout.splitlines()[2:]}
        self.assertEqual(sorted(rows), ["fpm", "ifpm", "sph"])
        for method in ("sph", "fpm"):  # l2, linf, linf next to the boundary: small on this short run
            self.assertTrue(all(0 <= float(value) < 0.2 for value in rows[method][1:4]), rows[method])
        self.assertEqual(int(rows["sph"][4]), 0)  # Brookshaw's Laplacian takes no gradient
        self.assertEqual(int(rows["fpm"][4]), 0)  # nor does FPM's positive stencil
        self.assertFalse(os.path.exists(os.path.join(self.directory.name, "out")))  # --compare writes no files


if __name__ == "__main__":
    EXE, SCENES = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
    unittest.main(argv=[sys.argv[0]], verbosity=2)
