"""tools/run-checks.sh against a stand-in meson, clang and fuzz harnesses: a stage that does not
build or run is a failure, no stage's old log is read, and FUZZ_SECONDS cannot mean "no limit".

    run_checks_test.py PATH/TO/run-checks.sh
"""
import json
import os
import pathlib
import re
import stat
import subprocess
import sys
import tempfile
import unittest

# The project's result class (tests/case_lines.py), from the tests/ directory above this file.
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from case_lines import CaseLinesResult  # noqa: E402

RUN_CHECKS = None  # set from argv
STAGES = ("release", "asan", "tsan", "fuzz")

# meson compile fails where the build directory holds stub-compile-fails; meson test records its
# arguments in stub-calls and writes a log of one passing test, or none where stub-no-log is.
STUB_MESON = """#!{python}
import json, os, sys

command, args = sys.argv[1], sys.argv[2:]
directory = args[args.index("-C") + 1]
if command == "compile":
    sys.exit(1 if os.path.exists(os.path.join(directory, "stub-compile-fails")) else 0)
with open(os.path.join(directory, "stub-calls"), "a") as calls:
    calls.write(" ".join(args) + " OMP_TOOL_LIBRARIES=" + os.environ.get("OMP_TOOL_LIBRARIES", "") + "\\n")
if os.path.exists(os.path.join(directory, "stub-no-log")):
    sys.exit(1)
logbase = args[args.index("--logbase") + 1] if "--logbase" in args else "testlog"
if "--wrapper" in args:  # meson 1.0 appends the wrapper's program name
    logbase += "-" + os.path.basename(args[args.index("--wrapper") + 1].split()[0])
os.makedirs(os.path.join(directory, "meson-logs"), exist_ok=True)
with open(os.path.join(directory, "meson-logs", logbase + ".json"), "w") as log:
    log.write(json.dumps({{"name": directory + " " + logbase, "result": "OK", "stdout": ""}}) + "\\n")
"""

STUB_FUZZER = """#!/bin/sh
echo "$@" > "$(dirname "$0")/$(basename "$0").args"
echo "stat::number_of_executed_units: 7"
"""


def executable(path, text):
    path.write_text(text)
    path.chmod(path.stat().st_mode | stat.S_IXUSR)


def stale_log(directory, passes=5):
    (directory / "meson-logs").mkdir(parents=True, exist_ok=True)
    lines = [json.dumps({"name": f"stale {i}", "result": "OK", "stdout": ""}) for i in range(passes)]
    (directory / "meson-logs" / "testlog.json").write_text("\n".join(lines) + "\n")


class RunChecks(unittest.TestCase):
    def setUp(self):
        directory = tempfile.TemporaryDirectory()
        self.addCleanup(directory.cleanup)
        self.root = pathlib.Path(directory.name)
        (self.root / "bin").mkdir()
        (self.root / "lib").mkdir()
        executable(self.root / "bin" / "meson", STUB_MESON.format(python=sys.executable))
        executable(self.root / "bin" / "clang", "#!/bin/sh\nexit 0\n")
        (self.root / "lib" / "libarcher.so").write_text("")
        for stage in STAGES:
            (self.root / stage).mkdir()
            (self.root / stage / "build.ninja").write_text("")
        (self.root / "fuzz" / "tests" / "fuzz").mkdir(parents=True)
        for harness in ("fuzz_api", "fuzz_scene"):
            executable(self.root / "fuzz" / "tests" / "fuzz" / harness, STUB_FUZZER)

    def run_checks(self, fuzz_seconds="3", clang=None):
        """Runs run-checks.sh in the stand-in tree; returns (closing line, exit status)."""
        env = dict(os.environ, PATH=f"{self.root / 'bin'}{os.pathsep}{os.environ['PATH']}",
                   CLANG=clang or str(self.root / "bin" / "clang"))
        run = subprocess.run(["sh", RUN_CHECKS, *STAGES, fuzz_seconds, sys.executable], cwd=self.root,
                             env=env, capture_output=True, text=True)
        lines = run.stdout.strip().splitlines()
        self.output = run.stdout + run.stderr
        return (lines[-1] if lines else ""), run.returncode

    def fuzz_seconds_given(self, harness):
        arguments = (self.root / "fuzz" / "tests" / "fuzz" / (harness + ".args")).read_text()
        return int(re.search(r"-max_total_time=(\d+)", arguments).group(1))

    def test_every_stage_passing_passes(self):
        # release, asan, asan's python suite, tsan, fuzz_api, fuzz_scene
        self.assertEqual(self.run_checks(), ("6 passed, 0 failed", 0), self.output)

    def test_fuzz_seconds_too_small_or_not_a_number_is_refused_before_anything_runs(self):
        for seconds in ("1", "0", "", "1.5", "ten"):
            closing, status = self.run_checks(seconds)
            self.assertEqual(status, 2, seconds)
            self.assertIn("FUZZ_SECONDS", self.output)
            self.assertFalse(any((self.root / stage / "stub-calls").exists() for stage in STAGES))

    def test_each_fuzz_harness_gets_at_least_a_second(self):
        self.assertEqual(self.run_checks("2")[1], 0, self.output)
        self.assertEqual((self.fuzz_seconds_given("fuzz_api"), self.fuzz_seconds_given("fuzz_scene")), (1, 1))
        self.assertEqual(self.run_checks("60")[1], 0, self.output)
        self.assertEqual((self.fuzz_seconds_given("fuzz_api"), self.fuzz_seconds_given("fuzz_scene")), (40, 20))

    def test_no_clang_fails_the_tsan_and_fuzz_stages(self):
        closing, status = self.run_checks(clang=str(self.root / "no-such-clang"))
        self.assertEqual((closing, status), ("3 passed, 2 failed", 1), self.output)
        self.assertIn("fuzz (did not run)", self.output)
        self.assertIn("tsan (did not run)", self.output)

    def test_no_archer_fails_the_tsan_stage(self):
        (self.root / "lib" / "libarcher.so").unlink()
        self.assertEqual(self.run_checks(), ("5 passed, 1 failed", 1), self.output)
        self.assertIn("tsan (did not run)", self.output)

    def test_a_stage_that_does_not_build_is_a_failure_and_its_old_log_is_not_read(self):
        stale_log(self.root / "asan")
        (self.root / "asan" / "stub-compile-fails").write_text("")
        # release, tsan, fuzz_api, fuzz_scene pass; asan's 5 stale passes are not counted
        self.assertEqual(self.run_checks(), ("4 passed, 1 failed", 1), self.output)
        self.assertIn("asan-build (failed)", self.output)

    def test_a_test_run_that_writes_no_log_is_a_failure_not_its_old_log(self):
        stale_log(self.root / "release")
        (self.root / "release" / "stub-no-log").write_text("")
        self.assertEqual(self.run_checks(), ("5 passed, 1 failed", 1), self.output)
        self.assertFalse((self.root / "release" / "meson-logs" / "testlog.json").exists())

    def test_tsan_runs_the_threads_suite_with_archer(self):
        self.run_checks()
        calls = (self.root / "tsan" / "stub-calls").read_text()
        self.assertIn("--suite threads", calls)
        self.assertIn("OMP_TOOL_LIBRARIES=" + str(self.root / "bin" / ".." / "lib" / "libarcher.so"), calls)


if __name__ == "__main__":
    RUN_CHECKS = os.path.abspath(sys.argv.pop(1))
    unittest.main(testRunner=unittest.TextTestRunner(stream=sys.stdout, verbosity=2, resultclass=CaseLinesResult))
