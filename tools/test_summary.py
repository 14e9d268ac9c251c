"""Counts test cases over meson test logs and prints the closing line of `make check`.

    test_summary.py [--result NAME=passed|failed|not-run]... [STAGE=]testlog.json...

A program that prints cmocka's case lines ("[ RUN      ] name", then "[       OK ] name",
"[  FAILED  ] name" or "[  SKIPPED ] name"; the Python and Fortran tests print the result lines
alone) counts each of its cases; any other test counts once, by its meson result.

What is not a pass:
- a failed case counts once: cmocka repeats "[  FAILED  ] name" in the list after
  "[==========] N test(s) run.", and that list is not counted;
- a case that started and printed no result (a crash inside it), and each case cmocka announced
  ("Running N test(s)") that never started, count as failed;
- a program that exits non-zero (or times out) with no failed case counts one failure (a crash
  or a leak report after its last case);
- a cmocka program that runs no case (a --only/--skip filter that matches nothing) is a failure;
- a skipped case or test (cmocka's SKIPPED, meson's SKIP) is counted apart, printed as
  ", N skipped", and fails the run as well: every test this configuration declares is expected
  to run, so a skip means something did not;
- a missing log, and a --result of failed or not-run (a stage that did not build, fuzzing that
  did not run), count one failure each.

Exit status 1 unless everything counted passed.
"""
import argparse
import json
import re
import sys

GROUP_START = re.compile(r"^\[=+\] Running (\d+) test\(s\)\.")
GROUP_END = re.compile(r"^\[=+\] \d+ test\(s\) run\.")
RUN = re.compile(r"^\[ RUN +\] (.*)")
# "[  FAILED  ] 2 test(s), listed below:" is a count, not a case.
RESULT = re.compile(r"^\[ *(OK|FAILED|SKIPPED) *\] (?!\d+ test\(s\))(.*)")
GOOD_RESULTS = ("OK", "EXPECTEDFAIL")


class Tally:
    def __init__(self):
        self.passed = self.failed = self.skipped = 0

    def add(self, other):
        self.passed += other.passed
        self.failed += other.failed
        self.skipped += other.skipped

    def line(self):
        text = f"{self.passed} passed, {self.failed} failed"
        return text + (f", {self.skipped} skipped" if self.skipped else "")


def count_cases(test, output, tally):
    """Counts the case lines of one program's output; returns how many case lines it had."""
    announced = None  # cases of the current cmocka group, from its "Running N test(s)"
    reported = 0  # cases of the current group with an outcome
    pending = None  # a case started with [ RUN ] and not reported yet
    structured = False  # cmocka proper (RUN lines), not bare result lines
    in_list = False  # after a group's end: cmocka's repeated list of failures
    case_lines = 0

    def fail(why):
        tally.failed += 1
        print(f"FAILED: {test}: {why}", file=sys.stderr)

    def settle_pending():
        nonlocal pending, reported
        if pending is not None:
            fail(f"{pending} (started, no result: crashed inside the case)")
            pending, reported = None, reported + 1

    def close_group():
        nonlocal announced, reported
        settle_pending()
        if announced == 0:
            fail("ran no case (a --only/--skip filter that matches nothing?)")
        elif announced is not None and reported < announced:
            tally.failed += announced - reported - 1  # fail() adds the last one
            fail(f"{announced - reported} announced case(s) did not run")
        announced, reported = None, 0

    for line in output.splitlines():
        if m := GROUP_START.match(line):
            close_group()
            announced, structured, in_list = int(m.group(1)), True, False
            case_lines += 1
        elif GROUP_END.match(line):
            close_group()
            in_list = True
        elif in_list:
            continue
        elif m := RUN.match(line):
            settle_pending()
            structured, pending = True, m.group(1).strip()
            case_lines += 1
        elif m := RESULT.match(line):
            kind, name = m.group(1), m.group(2).strip()
            if structured and pending is None:
                continue  # a result line outside a case: not a case
            pending, reported, case_lines = None, reported + 1, case_lines + 1
            if kind == "OK":
                tally.passed += 1
            elif kind == "SKIPPED":
                tally.skipped += 1
                print(f"SKIPPED: {test}: {name}", file=sys.stderr)
            else:
                fail(name)
    close_group()
    return case_lines


def count_log(log_path):
    tally = Tally()
    try:
        with open(log_path, encoding="utf-8", errors="replace") as log:
            lines = log.read().splitlines()
    except OSError:
        print(f"FAILED: no test log {log_path}", file=sys.stderr)
        tally.failed += 1
        return tally
    if not lines:
        print(f"FAILED: empty test log {log_path}", file=sys.stderr)
        tally.failed += 1
    for line in lines:
        entry = json.loads(line)
        test, result = entry.get("name"), entry.get("result")
        # Split logs hold cmocka's case lines in stdout and its list of failures in stderr;
        # stderr is read after stdout, so that list always follows the group's end.
        output = (entry.get("stdout") or "") + "\n" + (entry.get("stderr") or "")
        cases = Tally()
        case_lines = count_cases(test, output, cases)
        if case_lines:
            if result not in GOOD_RESULTS and cases.failed == 0:
                cases.failed += 1  # crashed, leaked or timed out after its last reported case
                print(f"FAILED: {test} ({result} after its last case)", file=sys.stderr)
        elif result in GOOD_RESULTS:
            cases.passed += 1
        elif result == "SKIP":
            cases.skipped += 1
            print(f"SKIPPED: {test}", file=sys.stderr)
        else:
            cases.failed += 1
            print(f"FAILED: {test} ({result})", file=sys.stderr)
        tally.add(cases)
    return tally


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--result", action="append", default=[], metavar="NAME=STATUS",
                        help="a check outside meson (passed, failed or not-run); each counts once")
    parser.add_argument("logs", nargs="*", metavar="[STAGE=]testlog.json")
    args = parser.parse_args()
    total = Tally()
    for log in args.logs:
        stage, path = log.split("=", 1) if "=" in log else (log, log)
        tally = count_log(path)
        print(f"  {stage}: {tally.line()}")
        total.add(tally)
    for result in args.result:
        name, _, status = result.partition("=")
        if status == "passed":
            total.passed += 1
        elif status in ("failed", "not-run"):
            total.failed += 1
            print(f"FAILED: {name} ({'did not run' if status == 'not-run' else 'failed'})", file=sys.stderr)
        else:
            parser.error(f"--result {result}: the status must be passed, failed or not-run")
        print(f"  {name}: {status}")
    print(total.line())
    return 1 if total.failed or total.skipped else 0


if __name__ == "__main__":
    sys.exit(main())
