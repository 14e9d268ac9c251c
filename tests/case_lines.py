"""The unittest result class of the project's Python test programs: one cmocka-style line per
case ("[       OK ] name", "[  FAILED  ] name", "[  SKIPPED ] name"), which tools/test_summary.py
counts, besides unittest's own report."""
import unittest


class CaseLinesResult(unittest.TextTestResult):
    """Adds one cmocka-style line per case to unittest's output."""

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
