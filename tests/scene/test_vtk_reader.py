"""The scene engine's VTK output read back by VTK's own reader (python3-vtk9).

usage: test_vtk_reader.py EXAMPLES_SCENES_DIR   (PYTHONPATH and IFPM_LIBRARY as for tests/python)

Runs small scenes through the Python Scene binding with [output] vtk and csv, records the state
the scene reports after every step (field, exact solution, time; positions and regions), and
reads every frame the .pvd lists with vtkXMLPolyDataReader: the point count, one vertex cell per
particle, the points equal to the positions (z = 0 below 3D), the arrays u, exact, error and
region equal to the scene's values, the .pvd's times to the scene's times, and the CSV's rows to
the frames. A flow's frames (binary by default, ASCII on request) hold the moved positions and
velocity, pressure, density and region, equal to what the scene reports (binary: bit for bit). VTK has no reader of .pvd collections (that is ParaView's vtkPVDReader): the .pvd is
parsed as the XML it is and the files it names are read with VTK.

VTK missing is a failure, not a skip: make check installs python3-vtk9.
"""
import csv
import os
import sys
import tempfile
import unittest
import xml.etree.ElementTree as ET

try:
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader
except ImportError as error:
    sys.exit(f"test_vtk_reader: cannot import VTK's Python module ({error}); "
             "make check installs it (Debian package python3-vtk9)")

import numpy as np

import ifpm

SCENES = None
TOLERANCE = 1e-12  # relative to max(1, |value|); the frames hold 17 significant digits


class Recorder:
    """The state the scene reports after every step, keyed by the step number."""

    def __init__(self, scene):
        self.scene = scene
        self.states = {}
        self.record(0)

    def record(self, step):
        scene = self.scene
        self.states[step] = {
            "t": scene.time,
            "u": scene.field(),
            "exact": scene.exact() if scene.has_exact else None,
        }

    def __call__(self, step, _total_steps, _t):
        self.record(step)


def read_frame(path):
    """The PolyData of one .vtp, read by VTK; a reader error fails the test."""
    errors = []
    reader = vtkXMLPolyDataReader()
    reader.AddObserver("ErrorEvent", lambda _object, _event: errors.append(path))
    reader.SetFileName(path)
    reader.Update()
    if errors or reader.GetErrorCode() != 0:
        raise AssertionError(f"vtkXMLPolyDataReader could not read {path}")
    return reader.GetOutput()


class VtkReader(unittest.TestCase):
    def setUp(self):
        self.directory = tempfile.TemporaryDirectory()

    def tearDown(self):
        self.directory.cleanup()

    def assert_close(self, actual, expected, what):
        actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
        self.assertEqual(actual.shape, expected.shape, what)
        scale = np.maximum(1.0, np.abs(expected))
        worst = np.max(np.abs(actual - expected) / scale) if expected.size else 0.0
        self.assertLessEqual(worst, TOLERANCE, f"{what}: relative difference {worst:.3e}")

    def run_scene(self, file, overrides):
        """Runs the scene with VTK and CSV output in the temporary directory; returns the scene,
        its recorded states, the .pvd path and the CSV path."""
        prefix = os.path.join(self.directory.name, "frames", "scene")
        table = os.path.join(self.directory.name, "scene.csv")
        scene = ifpm.Scene.from_file(os.path.join(SCENES, file))
        scene.set_many({**overrides, "output.vtk": prefix, "output.csv": table})
        scene.start()
        recorder = Recorder(scene)
        scene.run(recorder)
        return scene, recorder.states, prefix + ".pvd", table

    def check_frames(self, scene, states, index_path, table_path, expected_steps):
        n, dim = scene.size, scene.dim
        positions, regions = scene.positions(), scene.regions()
        points = np.zeros((n, 3))
        points[:, :dim] = positions

        datasets = ET.parse(index_path).getroot().findall("./Collection/DataSet")
        names = [dataset.get("file") for dataset in datasets]
        self.assertEqual(names, [f"scene_{step:06d}.vtp" for step in expected_steps])
        with open(table_path, newline="") as handle:
            rows = list(csv.DictReader(handle))
        self.assertEqual([int(row["step"]) for row in rows], expected_steps)

        for step, dataset, row in zip(expected_steps, datasets, rows):
            state = states[step]
            where = f"step {step}"
            self.assert_close(float(dataset.get("timestep")), state["t"], where + ": .pvd timestep")
            frame = read_frame(os.path.join(os.path.dirname(index_path), dataset.get("file")))

            self.assertEqual(frame.GetNumberOfPoints(), n, where)
            self.assert_close(vtk_to_numpy(frame.GetPoints().GetData()), points, where + ": points")
            verts = frame.GetVerts()
            self.assertEqual(verts.GetNumberOfCells(), n, where)
            self.assertEqual(vtk_to_numpy(verts.GetConnectivityArray()).tolist(), list(range(n)), where)
            self.assertEqual(vtk_to_numpy(verts.GetOffsetsArray()).tolist(), list(range(n + 1)), where)

            data = frame.GetPointData()
            self.assertEqual(data.GetScalars().GetName(), "u", where)
            u = vtk_to_numpy(data.GetArray("u"))
            self.assert_close(u, state["u"], where + ": u")
            self.assertEqual(vtk_to_numpy(data.GetArray("region")).tolist(), regions.tolist(), where)
            if state["exact"] is None:
                self.assertIsNone(data.GetArray("exact"), where)
                self.assertIsNone(data.GetArray("error"), where)
                self.assertEqual(data.GetNumberOfArrays(), 2, where)  # u and region
            else:
                self.assert_close(vtk_to_numpy(data.GetArray("exact")), state["exact"], where + ": exact")
                self.assert_close(vtk_to_numpy(data.GetArray("error")), state["u"] - state["exact"],
                                  where + ": error")
                self.assertEqual(data.GetNumberOfArrays(), 4, where)
            # The CSV has 10 significant digits: its extremes are those of the frame's u to 1e-9.
            self.assertAlmostEqual(float(row["t"]), state["t"], delta=1e-9 * max(1.0, state["t"]))
            self.assertAlmostEqual(float(row["u_min"]), u.min(), delta=1e-9 * max(1.0, abs(u.min())))
            self.assertAlmostEqual(float(row["u_max"]), u.max(), delta=1e-9 * max(1.0, abs(u.max())))

    def test_heat2d_random(self):
        # 2D random particles (coordinates of full precision), the exact solution on file;
        # 10 steps with an output every 4: frames 0, 4, 8 and the last step 10
        scene, states, index, table = self.run_scene("heat2d_random.ini", {
            "particles.n": "100", "time.t_end": "0.01", "time.dt": "0.001", "output.every": "4"})
        self.assertEqual(scene.steps_taken, 10)
        self.assertEqual(set(scene.regions().tolist()) >= {0, 1}, True)  # the boundary band is there
        self.check_frames(scene, states, index, table, [0, 4, 8, 10])

    def test_advection1d_without_exact(self):
        # 1D (y = z = 0 in the frames), no exact solution: only u and region
        scene, states, index, table = self.run_scene("advection1d.ini", {
            "particles.n": "41", "time.t_end": "0.5", "time.dt": "0.05", "output.every": "5",
            "output.exact": ""})
        self.assertFalse(scene.has_exact)
        self.check_frames(scene, states, index, table, [0, 5, 10])


class FlowFrames(unittest.TestCase):
    def setUp(self):
        self.directory = tempfile.TemporaryDirectory()

    def tearDown(self):
        self.directory.cleanup()

    def run_flow(self, encoding):
        prefix = os.path.join(self.directory.name, encoding, "flow")
        table = os.path.join(self.directory.name, encoding + ".csv")
        scene = ifpm.Scene.from_file(os.path.join(SCENES, "taylor_green.ini"))
        scene.set_many({"particles.n": "12 12", "time.t_end": "0.02", "output.every": "4",
                        "output.vtk": prefix, "output.csv": table, "output.vtk_encoding": encoding})
        scene.start()
        states = {}

        def record(step, _total, _t):
            states[step] = (scene.time, scene.positions(), scene.velocity(), scene.pressure(),
                            scene.density())
        record(0, 0, 0)
        scene.run(record)
        return scene, states, prefix + ".pvd", table

    def check(self, encoding, tolerance):
        scene, states, index, table = self.run_flow(encoding)
        last = scene.steps_taken
        expected = sorted({0, last} | set(range(0, last + 1, 4)))
        datasets = ET.parse(index).getroot().findall("./Collection/DataSet")
        self.assertEqual([d.get("file") for d in datasets], [f"flow_{step:06d}.vtp" for step in expected])
        with open(table, newline="") as handle:
            rows = list(csv.DictReader(handle))
        self.assertEqual([int(row["step"]) for row in rows], expected)
        for step, dataset, row in zip(expected, datasets, rows):
            t, x, v, p, rho = states[step]
            where = f"{encoding} step {step}"
            path = os.path.join(os.path.dirname(index), dataset.get("file"))
            with open(path, "rb") as handle:
                head = handle.read(4096)
            self.assertEqual(b'format="appended"' in head, encoding == "binary", where)
            frame = read_frame(path)
            n = scene.size
            self.assertEqual(frame.GetNumberOfPoints(), n, where)
            self.assertEqual(frame.GetVerts().GetNumberOfCells(), n, where)
            points = np.zeros((n, 3))
            points[:, :2] = x
            velocity = np.zeros((n, 3))
            velocity[:, :2] = v
            data = frame.GetPointData()
            self.assertEqual(data.GetScalars().GetName(), "pressure", where)
            self.assertEqual(sorted(data.GetArrayName(k) for k in range(data.GetNumberOfArrays())),
                             ["density", "pressure", "region", "velocity"], where)
            for name, got, want in (("points", frame.GetPoints().GetData(), points),
                                    ("velocity", data.GetArray("velocity"), velocity),
                                    ("pressure", data.GetArray("pressure"), p),
                                    ("density", data.GetArray("density"), rho)):
                got = vtk_to_numpy(got)
                self.assertEqual(got.shape, want.shape, where + ": " + name)
                worst = np.max(np.abs(got - want) / np.maximum(1.0, np.abs(want)))
                self.assertLessEqual(worst, tolerance, f"{where}: {name}: relative difference {worst:.3e}")
            self.assertEqual(vtk_to_numpy(data.GetArray("region")).tolist(), [0] * n, where)
            self.assertAlmostEqual(float(row["t"]), t, delta=1e-9)
            speed = np.sqrt((v ** 2).sum(axis=1)).max()
            self.assertAlmostEqual(float(row["max_speed"]), speed, delta=1e-9 * speed)
        # the particles moved: the last frame's points are not the first's
        self.assertGreater(np.abs(states[last][1] - states[0][1]).max(), 1e-4)

    def test_binary_frames_are_the_state_bit_for_bit(self):
        self.check("binary", 0.0)

    def test_ascii_frames(self):
        self.check("ascii", TOLERANCE)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    SCENES = sys.argv.pop(1)
    unittest.main(verbosity=2)
