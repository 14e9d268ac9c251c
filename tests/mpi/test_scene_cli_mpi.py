"""ifpm-scene under mpirun against ifpm-scene alone: the same steps and errors in the summary,
the bytes per step the blocks give, the output files once, and a bad scene or an unwritable
output failing on every rank with one message and no hang.

usage: test_scene_cli_mpi.py MPIRUN IFPM_SCENE SCENES_DIR SCRATCH_DIR
"""
import os
import pathlib
import re
import shutil
import subprocess
import sys
import unittest

MPIRUN, IFPM_SCENE, SCENES, SCRATCH = (sys.argv.pop(1) for _ in range(4))
HEAT = str(pathlib.Path(SCENES) / "heat2d.ini")
SHORT = ["--set", "time.t_end=0.0125"]


def run(ranks, *args, timeout=120):
    command = [IFPM_SCENE, *args]
    if ranks > 1:
        command = [MPIRUN, "-np", str(ranks), "--oversubscribe", *command]
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout)


def lines_starting(out, prefix):
    return [line for line in out.splitlines() if line.startswith(prefix)]


def summary_line(out, prefix):
    """The one line of ifpm-scene's summary that starts with prefix. A summary without it (or
    with two) fails here, with the output: two runs that both lack it must not compare equal."""
    lines = lines_starting(out, prefix)
    if len(lines) != 1:
        raise AssertionError(f"{len(lines)} lines start with {prefix!r} in the summary, one expected:\n{out}")
    return lines[0]


class SceneOverMpi(unittest.TestCase):
    def run_heat(self, ranks):
        directory = pathlib.Path(SCRATCH) / f"np{ranks}"
        shutil.rmtree(directory, ignore_errors=True)
        result = run(ranks, HEAT, *SHORT, "--set", f"output.vtk={directory}/heat",
                     "--set", f"output.csv={directory}/heat.csv", "--set", "output.every=20")
        self.assertEqual(result.returncode, 0, result.stderr)
        return result.stdout, directory

    def test_same_summary_as_one_process(self):
        serial, serial_dir = self.run_heat(1)
        for ranks in (2, 3):
            out, directory = self.run_heat(ranks)
            # once: rank 0 alone prints
            self.assertEqual(out.count("errors against exact"), 1, out)
            self.assertEqual(summary_line(out, "time "), summary_line(serial, "time "))
            self.assertEqual(summary_line(out, "  l2 = "), summary_line(serial, "  l2 = "))
            # heat2d: 33 x 33 particles, 128 in the band; rk4: 4 Laplacians of the 961 free rows per step
            processes = summary_line(out, "processes ")
            mine = 961 * 1 // ranks
            self.assertIn(f"processes  {ranks} (MPI): rank 0 received {4 * 8 * (961 - mine)} bytes per step", processes)
            self.assertEqual(sorted(p.name for p in directory.iterdir()),
                             sorted(p.name for p in serial_dir.iterdir()))
            self.assertEqual(len((directory / "heat.csv").read_text().splitlines()),
                             len((serial_dir / "heat.csv").read_text().splitlines()))
        self.assertEqual(lines_starting(serial, "processes "), [], "one process prints no exchange")

    def test_bad_scene_fails_once_on_every_rank(self):
        for ranks in (1, 3):
            result = run(ranks, HEAT, "--set", "effects.diffusion=fast", timeout=60)
            self.assertEqual(result.returncode, 1, result.stderr)
            messages = [line for line in result.stderr.splitlines() if line.startswith("ifpm-scene:")]
            self.assertEqual(len(messages), 1, result.stderr)
            self.assertIn("[effects] diffusion", messages[0])

    def test_unwritable_output_fails_on_every_rank(self):
        # only rank 0 writes: the others learn of its failure and stop with it
        result = run(3, HEAT, *SHORT, "--set", "output.csv=/proc/ifpm-no-such-directory/heat.csv", timeout=60)
        self.assertEqual(result.returncode, 1, result.stderr)
        messages = [line for line in result.stderr.splitlines() if line.startswith("ifpm-scene:")]
        self.assertEqual(len(messages), 1, result.stderr)
        self.assertIn("/proc/ifpm-no-such-directory", messages[0])


if __name__ == "__main__":
    os.makedirs(SCRATCH, exist_ok=True)
    unittest.main()
