"""tools/test_summary.py against synthetic meson logs: each case below is a way of counting a
run that did not pass as a pass, or a failure twice.

    test_summary_test.py PATH/TO/test_summary.py
"""
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import unittest

# The project's result class (tests/case_lines.py), from the tests/ directory above this file.
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from case_lines import CaseLinesResult  # noqa: E402

SUMMARY = None  # set from argv

CMOCKA_HEADER = "[==========] Running {n} test(s).\n"


def cmocka_case(name, outcome="OK"):
    """stdout of one cmocka case: RUN, then its result line (none if it crashed inside)."""
    text = f"[ RUN      ] {name}\n"
    if outcome == "OK":
        text += f"[       OK ] {name}\n"
    elif outcome == "FAILED":
        text += f"[  FAILED  ] {name}\n"
    elif outcome == "SKIPPED":
        text += f"[  SKIPPED ] {name}\n"
    return text


def entry(name, result, stdout="", stderr=None, returncode=None):
    if returncode is None:
        returncode = {"OK": 0, "SKIP": 77, "FAIL": 1}.get(result, -6)
    e = {"name": name, "result": result, "returncode": returncode, "stdout": stdout, "duration": 0.1}
    if stderr is not None:
        e["stderr"] = stderr
    return e


class Summary(unittest.TestCase):
    def setUp(self):
        self.directory = tempfile.TemporaryDirectory()
        self.addCleanup(self.directory.cleanup)

    def summarize(self, *entries, extra=()):
        """Runs test_summary.py over one log of these entries; returns (closing line, status)."""
        log = pathlib.Path(self.directory.name) / "testlog.json"
        log.write_text("".join(json.dumps(e) + "\n" for e in entries))
        run = subprocess.run([sys.executable, SUMMARY, *extra, str(log)], capture_output=True, text=True)
        lines = run.stdout.strip().splitlines()
        return (lines[-1] if lines else ""), run.returncode

    def test_a_failed_case_counts_once_in_a_split_log(self):
        # cmocka 1.1.5: result lines on stdout, the list of failures on stderr.
        stdout = (CMOCKA_HEADER.format(n=3) + cmocka_case("good") + cmocka_case("bad", "FAILED")
                  + cmocka_case("good2") + "[==========] 3 test(s) run.\n")
        stderr = ("[  ERROR   ] --- 0x1 != 0x2\n[   LINE   ] --- t.c:10: error: Failure!\n"
                  "[  PASSED  ] 2 test(s).\n[  FAILED  ] 1 test(s), listed below:\n[  FAILED  ] bad\n"
                  "\n 1 FAILED TEST(S)\n")
        self.assertEqual(self.summarize(entry("t", "FAIL", stdout, stderr)), ("2 passed, 1 failed", 1))

    def test_a_failed_case_counts_once_in_a_merged_log(self):
        # meson test --no-stdsplit: both streams in stdout, the list after the group's end.
        stdout = (CMOCKA_HEADER.format(n=3) + cmocka_case("good")
                  + "[ RUN      ] bad\n[  ERROR   ] --- 0x1 != 0x2\n[   LINE   ] --- t.c:10: error: Failure!\n"
                  "[  FAILED  ] bad\n" + cmocka_case("good2") + "[==========] 3 test(s) run.\n"
                  "[  PASSED  ] 2 test(s).\n[  FAILED  ] 1 test(s), listed below:\n[  FAILED  ] bad\n"
                  "\n 1 FAILED TEST(S)\n")
        self.assertEqual(self.summarize(entry("t", "FAIL", stdout)), ("2 passed, 1 failed", 1))

    def test_a_signal_caught_by_cmocka_counts_once(self):
        stdout = (CMOCKA_HEADER.format(n=2) + cmocka_case("good") + cmocka_case("crash", "FAILED")
                  + "[==========] 2 test(s) run.\n")
        stderr = ("[  ERROR   ] --- Test failed with exception: Segmentation fault(11)\n"
                  "[  PASSED  ] 1 test(s).\n[  FAILED  ] 1 test(s), listed below:\n[  FAILED  ] crash\n")
        self.assertEqual(self.summarize(entry("t", "FAIL", stdout, stderr)), ("1 passed, 1 failed", 1))

    def test_a_crash_inside_a_case_fails_it_and_the_cases_after_it(self):
        # abort() or a sanitizer report inside the second of three cases: no result line, no end.
        stdout = CMOCKA_HEADER.format(n=3) + cmocka_case("good") + cmocka_case("dies", None)
        stderr = "==1==ERROR: AddressSanitizer: heap-buffer-overflow\n"
        self.assertEqual(self.summarize(entry("t", "FAIL", stdout, stderr, -6)), ("1 passed, 2 failed", 1))

    def test_a_crash_after_the_last_case_counts_one_failure(self):
        # LeakSanitizer reports at exit, after cmocka's summary.
        stdout = CMOCKA_HEADER.format(n=2) + cmocka_case("a") + cmocka_case("b") + "[==========] 2 test(s) run.\n"
        stderr = "[  PASSED  ] 2 test(s).\n==1==ERROR: LeakSanitizer: detected memory leaks\n"
        self.assertEqual(self.summarize(entry("t", "FAIL", stdout, stderr, 23)), ("2 passed, 1 failed", 1))

    def test_a_filter_that_matches_no_case_fails(self):
        # cmocka 1.1.5 with --only nomatch: exit status 0, "Running 0 test(s)".
        stdout = CMOCKA_HEADER.format(n=0) + "[==========] 0 test(s) run.\n"
        self.assertEqual(self.summarize(entry("t", "OK", stdout, "[  PASSED  ] 0 test(s).\n")),
                         ("0 passed, 1 failed", 1))

    def test_a_meson_skip_is_not_a_pass(self):
        self.assertEqual(self.summarize(entry("ok", "OK", "fine\n"), entry("skipped", "SKIP")),
                         ("1 passed, 0 failed, 1 skipped", 1))

    def test_a_skipped_cmocka_case_is_not_a_pass(self):
        stdout = (CMOCKA_HEADER.format(n=2) + cmocka_case("a") + cmocka_case("b", "SKIPPED")
                  + "[==========] 2 test(s) run.\n")
        self.assertEqual(self.summarize(entry("t", "OK", stdout)), ("1 passed, 0 failed, 1 skipped", 1))

    def test_bare_result_lines_count_each_case(self):
        # The Python and Fortran tests print result lines without RUN lines.
        stdout = "[       OK ] one\n[  FAILED  ] two: why\n[       OK ] three\n[  SKIPPED ] four\n"
        self.assertEqual(self.summarize(entry("py", "FAIL", stdout)), ("2 passed, 1 failed, 1 skipped", 1))

    def test_a_test_without_case_lines_counts_by_its_result(self):
        self.assertEqual(self.summarize(entry("a", "OK", "x\n"), entry("b", "TIMEOUT", "y\n"), entry("c", "FAIL")),
                         ("1 passed, 2 failed", 1))

    def test_everything_passed(self):
        stdout = CMOCKA_HEADER.format(n=2) + cmocka_case("a") + cmocka_case("b") + "[==========] 2 test(s) run.\n"
        self.assertEqual(self.summarize(entry("t", "OK", stdout, "[  PASSED  ] 2 test(s).\n"), entry("s", "OK")),
                         ("3 passed, 0 failed", 0))

    def test_a_missing_log_is_a_failure(self):
        run = subprocess.run([sys.executable, SUMMARY, os.path.join(self.directory.name, "none.json")],
                             capture_output=True, text=True)
        self.assertEqual((run.stdout.strip().splitlines()[-1], run.returncode), ("0 passed, 1 failed", 1))

    def test_a_stage_that_did_not_run_is_a_failure(self):
        self.assertEqual(self.summarize(entry("s", "OK"), extra=["--result", "fuzz=not-run"]),
                         ("1 passed, 1 failed", 1))
        self.assertEqual(self.summarize(entry("s", "OK"), extra=["--result", "asan-build=failed"]),
                         ("1 passed, 1 failed", 1))
        self.assertEqual(self.summarize(entry("s", "OK"), extra=["--result", "fuzz_api=passed"]),
                         ("2 passed, 0 failed", 0))


if __name__ == "__main__":
    SUMMARY = sys.argv.pop(1)
    unittest.main(testRunner=unittest.TextTestRunner(stream=sys.stdout, verbosity=2, resultclass=CaseLinesResult))
