"""Counts test cases over meson test logs and prints the closing line of `make check`.

A cmocka program counts each of its cases ("[       OK ]" / "[  FAILED  ]" lines); any other
test counts once, by its meson result. Exit status 1 if anything failed.
"""
import argparse
import json
import re
import sys

OK = re.compile(r"^\[\s+OK\s+\] ", re.M)
FAILED = re.compile(r"^\[\s+FAILED\s+\] (?!\d+ test)", re.M)


def count(log_path):
    passed = failed = 0
    try:
        lines = open(log_path, encoding="utf-8", errors="replace").read().splitlines()
    except OSError:
        print(f"test_summary: no log {log_path}", file=sys.stderr)
        return 0, 1
    for line in lines:
        entry = json.loads(line)
        output = entry.get("stdout", "") or ""
        ok_cases, failed_cases = len(OK.findall(output)), len(FAILED.findall(output))
        good = entry.get("result") in ("OK", "EXPECTEDFAIL", "SKIP")
        if ok_cases or failed_cases:
            passed += ok_cases
            failed += failed_cases
            if not good and failed_cases == 0:
                failed += 1  # crashed or timed out after its last reported case
        elif good:
            passed += 1
        else:
            failed += 1
            print(f"FAILED: {entry.get('name')} ({entry.get('result')})", file=sys.stderr)
    return passed, failed


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--fuzz", default="skipped", choices=["passed", "failed", "skipped"])
    parser.add_argument("--failed-stage", action="append", default=[],
                        help="a stage that did not build or run; counts as one failure")
    parser.add_argument("logs", nargs="*")
    args = parser.parse_args()
    passed = failed = 0
    for log in args.logs:
        p, f = count(log)
        passed += p
        failed += f
    for stage in args.failed_stage:
        print(f"FAILED: stage {stage}", file=sys.stderr)
        failed += 1
    if args.fuzz == "passed":
        passed += 1
    elif args.fuzz == "failed":
        failed += 1
    print(f"{passed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
