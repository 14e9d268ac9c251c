"""Checks that every place stating libifpm's release says the same as meson.build.

usage: check_versions.py SOURCE [BUILD]

SOURCE is the source tree, BUILD a configured build directory of it (optional: its generated
files are checked too). The release is meson.build's project version, MAJOR.MINOR.PATCH. Read
against it:

- pyproject.toml: a static [project] version equal to it, or the version dynamic (meson-python
  then takes meson.build's);
- debian/changelog: the top entry's upstream version (the part before the last '-'); the
  tarball in debian/README.source and the release on ifpm-scene's man page (debian/
  ifpm-scene.1); debian/libifpm0.symbols' minimum version no newer than the release;
- include/ifpm/ifpm_version.h.in: the IFPM_VERSION_* macros are meson's placeholders, not
  numbers; in BUILD the generated include/ifpm/ifpm_version.h (MAJOR, MINOR, PATCH, STRING);
- packaging/meson.build: CMake's version file written from meson.project_version(); in BUILD
  the generated ifpmConfigVersion.cmake's PACKAGE_VERSION, every ifpm*.pc's Version and the
  Doxyfile's PROJECT_NUMBER;
- NEWS: its first release heading (`## X.Y.Z ...`); a `## Next: X.Y.Z` heading above it, if
  any, must name a later release;
- README.md and packaging/cmake/ifpmConfig.cmake.in: every find_package(ifpm M.N ...) asks for
  the release's MAJOR.MINOR.

Prints one line per place read; exit status 0 if all agree, 1 with one line per disagreement
(a missing file or an unreadable version is one too), 2 on a usage error.
"""
import pathlib
import re
import sys

# What is read, relative to SOURCE (the tests copy these into a scratch tree).
SOURCE_FILES = ["meson.build", "pyproject.toml", "debian/changelog", "debian/README.source",
                "debian/ifpm-scene.1", "debian/libifpm0.symbols", "include/ifpm/ifpm_version.h.in",
                "packaging/meson.build", "packaging/cmake/ifpmConfig.cmake.in", "NEWS", "README.md"]
# ... and relative to BUILD.
BUILD_FILES = ["include/ifpm/ifpm_version.h", "meson-private/ifpmConfigVersion.cmake",
               "meson-private/ifpm.pc", "doc/Doxyfile"]
BUILD_GLOBS = ["meson-private/ifpm*.pc"]

RELEASE = re.compile(r"^(\d+)\.(\d+)\.(\d+)$")


def release_tuple(text):
    match = RELEASE.match(text)
    return tuple(int(part) for part in match.groups()) if match else None


class Checker:
    def __init__(self, source, build):
        self.source, self.build = source, build
        self.problems = []
        self.places = 0
        self.release = None

    def problem(self, text):
        self.problems.append(text)

    def read(self, root, name):
        path = root / name
        try:
            return path.read_text(encoding="utf-8")
        except OSError as error:
            self.problem(f"{path}: cannot read ({error.strerror})")
            return None

    def agree(self, place, stated):
        """One place stating the release: it must be meson.build's."""
        self.places += 1
        print(f"{place}: {stated}")
        if stated != self.release:
            self.problem(f"{place} says {stated}, meson.build {self.release}")

    def meson(self):
        text = self.read(self.source, "meson.build")
        if text is None:
            return False
        project = re.search(r"\bproject\s*\((.*?)\)\s*$", text, re.S | re.M)
        match = re.search(r"\bversion\s*:\s*'([^']*)'", project.group(1)) if project else None
        if not match:
            self.problem(f"{self.source / 'meson.build'}: no version in project()")
            return False
        self.release = match.group(1)
        if not release_tuple(self.release):
            self.problem(f"meson.build: version '{self.release}' is not MAJOR.MINOR.PATCH")
            return False
        print(f"meson.build: {self.release}")
        return True

    def pyproject(self):
        text = self.read(self.source, "pyproject.toml")
        if text is None:
            return
        project = re.search(r"^\[project\]\s*$(.*?)(?=^\[|\Z)", text, re.S | re.M)
        if not project:
            self.problem("pyproject.toml: no [project] table")
            return
        static = re.search(r'^version\s*=\s*"([^"]*)"', project.group(1), re.M)
        dynamic = re.search(r"^dynamic\s*=\s*\[([^\]]*)\]", project.group(1), re.M)
        if static:
            self.agree("pyproject.toml [project] version", static.group(1))
        elif dynamic and '"version"' in dynamic.group(1):
            self.places += 1
            print(f"pyproject.toml: version dynamic (meson-python takes meson.build's {self.release})")
        else:
            self.problem("pyproject.toml: [project] has neither a version nor a dynamic version")

    def debian(self):
        text = self.read(self.source, "debian/changelog")
        if text is not None:
            match = re.match(r"libifpm \(([^)\s]+)\) ", text)
            if not match:
                self.problem("debian/changelog: the first line is no 'libifpm (VERSION) ...' entry")
            else:
                version = match.group(1)
                upstream = version.split(":", 1)[-1].rsplit("-", 1)[0]
                self.agree(f"debian/changelog top entry ({version}), upstream part", upstream)
        text = self.read(self.source, "debian/README.source")
        if text is not None:
            tarballs = re.findall(r"libifpm[-_](\d[^\s]*?)(?:\.orig)?\.tar\.xz", text)
            if not tarballs:
                self.problem("debian/README.source: names no libifpm tarball")
            for stated in tarballs:
                self.agree("debian/README.source tarball", stated)
        text = self.read(self.source, "debian/ifpm-scene.1")
        if text is not None:
            match = re.search(r'^\.TH\s+\S+\s+\S+\s+"[^"]*"\s+"libifpm ([^"]*)"', text, re.M)
            if not match:
                self.problem('debian/ifpm-scene.1: no .TH line with "libifpm VERSION"')
            else:
                self.agree("debian/ifpm-scene.1 .TH", match.group(1))
        text = self.read(self.source, "debian/libifpm0.symbols")
        if text is not None:
            versions = re.findall(r"^\s+\S.*\s(\d+\.\d+\.\d+)\S*\s*$", text, re.M)
            if not versions:
                self.problem("debian/libifpm0.symbols: no symbol with a minimum version")
            for stated in versions:
                self.places += 1
                print(f"debian/libifpm0.symbols minimum version: {stated}")
                if release_tuple(stated) is None or release_tuple(stated) > release_tuple(self.release):
                    self.problem(f"debian/libifpm0.symbols: minimum version {stated} is newer than "
                                 f"the release {self.release}")

    def header_template(self):
        text = self.read(self.source, "include/ifpm/ifpm_version.h.in")
        if text is None:
            return
        for part in ("MAJOR", "MINOR", "PATCH", "STRING"):
            match = re.search(rf"^#define IFPM_VERSION_{part}\s+(\S+)", text, re.M)
            if not match:
                self.problem(f"include/ifpm/ifpm_version.h.in: no IFPM_VERSION_{part}")
            elif f"@IFPM_VERSION_{part}@" not in match.group(1):
                self.problem(f"include/ifpm/ifpm_version.h.in: IFPM_VERSION_{part} is {match.group(1)}, "
                             f"not meson's @IFPM_VERSION_{part}@")
        self.places += 1
        print("include/ifpm/ifpm_version.h.in: meson's placeholders")

    def packaging(self):
        text = self.read(self.source, "packaging/meson.build")
        if text is not None:
            match = re.search(r"write_basic_package_version_file\((.*?)\)\s*$", text, re.S | re.M)
            if not match or not re.search(r"\bversion\s*:\s*meson\.project_version\(\)", match.group(1)):
                self.problem("packaging/meson.build: CMake's version file is not written with "
                             "version : meson.project_version()")
            else:
                self.places += 1
                print("packaging/meson.build: CMake's version file from meson.project_version()")

    def news(self):
        text = self.read(self.source, "NEWS")
        if text is None:
            return
        latest = None
        later = None
        for line in text.splitlines():
            match = re.match(r"##\s+(?:next\s*:?\s*)(\S+)", line, re.I)
            if match and latest is None:
                later = match.group(1)
                continue
            match = re.match(r"##\s+(\d\S*)", line)
            if match:
                latest = match.group(1)
                break
        if latest is None:
            self.problem("NEWS: no release heading '## X.Y.Z'")
            return
        self.agree("NEWS latest release heading", latest)
        if later is not None:
            print(f"NEWS next release heading: {later}")
            if release_tuple(later) is None or release_tuple(later) <= release_tuple(self.release):
                self.problem(f"NEWS: the next release {later} is not after {self.release}")

    def find_package(self, name):
        text = self.read(self.source, name)
        if text is None:
            return
        wanted = ".".join(self.release.split(".")[:2])
        found = re.findall(r"find_package\(ifpm\s+(\d[\w.]*)", text)
        if not found:
            self.problem(f"{name}: no find_package(ifpm VERSION ...)")
        for stated in found:
            self.places += 1
            print(f"{name} find_package(ifpm {stated})")
            if stated != wanted:
                self.problem(f"{name}: find_package(ifpm {stated}), the release is {wanted} ({self.release})")

    def generated(self):
        text = self.read(self.build, "include/ifpm/ifpm_version.h")
        if text is not None:
            parts = {}
            for part in ("MAJOR", "MINOR", "PATCH"):
                match = re.search(rf"^#define IFPM_VERSION_{part}\s+(\d+)\b", text, re.M)
                parts[part] = match.group(1) if match else "?"
            string = re.search(r'^#define IFPM_VERSION_STRING\s+"([^"]*)"', text, re.M)
            self.agree("BUILD/include/ifpm/ifpm_version.h MAJOR.MINOR.PATCH",
                       f"{parts['MAJOR']}.{parts['MINOR']}.{parts['PATCH']}")
            self.agree("BUILD/include/ifpm/ifpm_version.h IFPM_VERSION_STRING", string.group(1) if string else "?")
        text = self.read(self.build, "meson-private/ifpmConfigVersion.cmake")
        if text is not None:
            match = re.search(r'^set\(PACKAGE_VERSION "([^"]*)"\)', text, re.M)
            self.agree("BUILD/meson-private/ifpmConfigVersion.cmake PACKAGE_VERSION", match.group(1) if match else "?")
        self.read(self.build, "meson-private/ifpm.pc")  # at least ifpm.pc
        for path in sorted(self.build.glob(BUILD_GLOBS[0])):
            match = re.search(r"^Version:\s*(\S+)", path.read_text(encoding="utf-8"), re.M)
            self.agree(f"BUILD/meson-private/{path.name} Version", match.group(1) if match else "?")
        doxyfile = self.build / "doc" / "Doxyfile"
        if doxyfile.exists():  # only where meson found doxygen
            match = re.search(r"^PROJECT_NUMBER\s*=\s*(\S+)", doxyfile.read_text(encoding="utf-8"), re.M)
            self.agree("BUILD/doc/Doxyfile PROJECT_NUMBER", match.group(1) if match else "?")

    def run(self):
        if self.meson():
            self.pyproject()
            self.debian()
            self.header_template()
            self.packaging()
            self.news()
            self.find_package("README.md")
            self.find_package("packaging/cmake/ifpmConfig.cmake.in")
            if self.build is not None:
                self.generated()
        for text in self.problems:
            print(f"check_versions: {text}")
        if self.problems:
            print(f"check_versions: {len(self.problems)} disagreements")
            return 1
        print(f"check_versions: {self.places} places agree on {self.release}")
        return 0


def main(argv):
    if len(argv) not in (2, 3):
        print(__doc__.split("\n\n")[1], file=sys.stderr)
        return 2
    source = pathlib.Path(argv[1])
    build = pathlib.Path(argv[2]) if len(argv) == 3 else None
    return Checker(source, build).run()


if __name__ == "__main__":
    sys.exit(main(sys.argv))
