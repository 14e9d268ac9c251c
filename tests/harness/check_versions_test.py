"""tools/check_versions.py: the source tree and its build agree on the release, and a copy of
them with one place changed fails, naming that place.

    check_versions_test.py PATH/TO/check_versions.py SOURCE_ROOT BUILD_ROOT
"""
import importlib.util
import os
import pathlib
import re
import shutil
import subprocess
import sys
import tempfile
import unittest

# The project's result class (tests/case_lines.py), from the tests/ directory above this file.
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from case_lines import CaseLinesResult  # noqa: E402

CHECKER = None  # set from argv
SOURCE = None
BUILD = None


def load_checker():
    spec = importlib.util.spec_from_file_location("check_versions", CHECKER)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run(source, build=None):
    args = [sys.executable, str(CHECKER), str(source)] + ([str(build)] if build else [])
    done = subprocess.run(args, capture_output=True, text=True, check=False)
    return done.returncode, done.stdout + done.stderr


class TheTree(unittest.TestCase):
    def test_source_and_build_agree(self):
        code, out = run(SOURCE, BUILD)
        self.assertEqual(code, 0, out)
        self.assertRegex(out, r"check_versions: \d+ places agree on \d+\.\d+\.\d+")
        # The generated files were read, not only the sources.
        self.assertIn("BUILD/include/ifpm/ifpm_version.h IFPM_VERSION_STRING", out)
        self.assertIn("BUILD/meson-private/ifpmConfigVersion.cmake PACKAGE_VERSION", out)
        self.assertIn("BUILD/meson-private/ifpm.pc Version", out)

    def test_the_release_is_the_one_meson_configured(self):
        # The build directory's own record of the project version, against meson.build's.
        release = re.search(r"^\s*version : '([^']*)'", (SOURCE / "meson.build").read_text(), re.M).group(1)
        info = (BUILD / "meson-info" / "intro-projectinfo.json").read_text()
        self.assertIn(f'"version": "{release}"', info)


class PlantedMismatch(unittest.TestCase):
    """A scratch copy of what the checker reads, in which each test changes one place."""

    def setUp(self):
        checker = load_checker()
        self.directory = pathlib.Path(tempfile.mkdtemp())
        self.source, self.build = self.directory / "source", self.directory / "build"
        for name in checker.SOURCE_FILES:
            (self.source / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(SOURCE / name, self.source / name)
        for pattern in checker.BUILD_FILES + checker.BUILD_GLOBS:
            for path in BUILD.glob(pattern):
                target = self.build / path.relative_to(BUILD)
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy(path, target)
        code, out = run(self.source, self.build)
        self.assertEqual(code, 0, "the unchanged copy must pass:\n" + out)
        self.release = re.search(r"agree on (\S+)", out).group(1)
        self.major_minor = ".".join(self.release.split(".")[:2])

    def tearDown(self):
        shutil.rmtree(self.directory)

    def edit(self, path, old, new, count=1):
        text = path.read_text(encoding="utf-8")
        self.assertGreaterEqual(text.count(old), 1, f"{old!r} not in {path}")
        path.write_text(text.replace(old, new, count), encoding="utf-8")

    def fails_with(self, *expected, build=True):
        code, out = run(self.source, self.build if build else None)
        self.assertEqual(code, 1, out)
        for text in expected:
            self.assertIn(text, out)
        return out

    def older(self):
        major, minor, _ = (int(part) for part in self.release.split("."))
        return f"{major}.{minor - 1}.0" if minor > 0 else f"{major - 1}.9.0"

    def test_meson_build_alone_bumped(self):
        major, minor, patch = (int(part) for part in self.release.split("."))
        bumped = f"{major}.{minor}.{patch + 1}"
        self.edit(self.source / "meson.build", f"version : '{self.release}'", f"version : '{bumped}'")
        self.fails_with(f"debian/changelog top entry", f"says {self.release}, meson.build {bumped}",
                        f"NEWS latest release heading says {self.release}",
                        "BUILD/include/ifpm/ifpm_version.h IFPM_VERSION_STRING says")

    def test_meson_build_without_version(self):
        self.edit(self.source / "meson.build", f"  version : '{self.release}',\n", "")
        self.fails_with("no version in project()")

    def test_pyproject_static_version(self):
        self.edit(self.source / "pyproject.toml", 'dynamic = ["version"]', f'version = "{self.older()}"')
        self.fails_with(f"pyproject.toml [project] version says {self.older()}")

    def test_pyproject_without_version(self):
        self.edit(self.source / "pyproject.toml", 'dynamic = ["version"]\n', "")
        self.fails_with("pyproject.toml: [project] has neither a version nor a dynamic version")

    def test_debian_changelog_top_entry(self):
        self.edit(self.source / "debian" / "changelog", f"libifpm ({self.release}-", f"libifpm ({self.older()}-")
        self.fails_with(f"debian/changelog top entry ({self.older()}-1), upstream part says {self.older()}")

    def test_debian_man_page_and_tarball(self):
        self.edit(self.source / "debian" / "ifpm-scene.1", f'"libifpm {self.release}"', f'"libifpm {self.older()}"')
        self.edit(self.source / "debian" / "README.source", f"libifpm-{self.release}.tar.xz",
                  f"libifpm-{self.older()}.tar.xz")
        self.fails_with(f"debian/ifpm-scene.1 .TH says {self.older()}",
                        f"debian/README.source tarball says {self.older()}")

    def test_debian_symbols_from_a_later_release(self):
        major, minor, _ = (int(part) for part in self.release.split("."))
        self.edit(self.source / "debian" / "libifpm0.symbols", f" {self.release}", f" {major}.{minor + 1}.0")
        self.fails_with(f"minimum version {major}.{minor + 1}.0 is newer than the release {self.release}")

    def test_generated_header(self):
        major, minor, _ = (int(part) for part in self.release.split("."))
        header = self.build / "include" / "ifpm" / "ifpm_version.h"
        self.edit(header, f"#define IFPM_VERSION_MINOR {minor} ", f"#define IFPM_VERSION_MINOR {minor + 1} ")
        self.fails_with("BUILD/include/ifpm/ifpm_version.h MAJOR.MINOR.PATCH says")

    def test_header_template_with_a_number(self):
        self.edit(self.source / "include" / "ifpm" / "ifpm_version.h.in", '"@IFPM_VERSION_STRING@"',
                  f'"{self.release}"')
        self.fails_with(f"IFPM_VERSION_STRING is \"{self.release}\", not meson's @IFPM_VERSION_STRING@")

    def test_cmake_version_file(self):
        self.edit(self.build / "meson-private" / "ifpmConfigVersion.cmake", f'set(PACKAGE_VERSION "{self.release}")',
                  f'set(PACKAGE_VERSION "{self.older()}")')
        self.fails_with(f"ifpmConfigVersion.cmake PACKAGE_VERSION says {self.older()}")

    def test_cmake_version_file_not_from_meson(self):
        self.edit(self.source / "packaging" / "meson.build", "version : meson.project_version(),\n  compatibility",
                  f"version : '{self.release}',\n  compatibility")
        self.fails_with("CMake's version file is not written with version : meson.project_version()")

    def test_pkg_config(self):
        self.edit(self.build / "meson-private" / "ifpm.pc", f"Version: {self.release}", f"Version: {self.older()}")
        self.fails_with(f"BUILD/meson-private/ifpm.pc Version says {self.older()}")

    def test_news_without_the_release(self):
        self.edit(self.source / "NEWS", f"## {self.release}", "## Unreleased")
        out = self.fails_with("NEWS latest release heading says")
        self.assertNotIn(f"NEWS latest release heading: {self.release}", out)

    def test_news_next_not_after_the_release(self):
        news = self.source / "NEWS"
        text = news.read_text(encoding="utf-8")
        text = re.sub(r"^## Next.*$", f"## Next: {self.release} (not released)", text, count=1, flags=re.M)
        if "## Next" not in text:
            text = text.replace(f"## {self.release}", f"## Next: {self.release}\n\n## {self.release}", 1)
        news.write_text(text, encoding="utf-8")
        self.fails_with(f"NEWS: the next release {self.release} is not after {self.release}")

    def test_readme_find_package(self):
        self.edit(self.source / "README.md", f"find_package(ifpm {self.major_minor} REQUIRED COMPONENTS mpi)",
                  "find_package(ifpm 0.0 REQUIRED COMPONENTS mpi)")
        self.fails_with(f"README.md: find_package(ifpm 0.0), the release is {self.major_minor}")

    def test_cmake_config_comment(self):
        self.edit(self.source / "packaging" / "cmake" / "ifpmConfig.cmake.in", f"find_package(ifpm {self.major_minor}",
                  "find_package(ifpm 9.9")
        self.fails_with("packaging/cmake/ifpmConfig.cmake.in: find_package(ifpm 9.9)")

    def test_a_place_missing(self):
        (self.source / "NEWS").unlink()
        self.fails_with("NEWS: cannot read")

    def test_source_alone_ignores_the_build(self):
        self.edit(self.build / "meson-private" / "ifpm.pc", f"Version: {self.release}", f"Version: {self.older()}")
        code, out = run(self.source)
        self.assertEqual(code, 0, out)


if __name__ == "__main__":
    CHECKER, SOURCE, BUILD = (pathlib.Path(arg) for arg in sys.argv[1:4])
    runner = unittest.TextTestRunner(stream=sys.stdout, verbosity=2, resultclass=CaseLinesResult)
    unittest.main(argv=sys.argv[:1], testRunner=runner)
