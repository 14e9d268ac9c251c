#!/bin/sh
# The Debian packages (debian/) built from the release tarball, used and removed again:
#   1. dist            meson dist of the committed tree (the source tree itself when it is not a
#                      git checkout, e.g. an extracted tarball), extracted into a fresh directory;
#   2. build_offline   dpkg-buildpackage -us -uc -b there with no network (unshare --net), with
#                      dh_auto_test (the release tests but suites slow, install and mpi);
#   3. lintian         on the .changes: any error fails;
#   4. install         apt-get install ./*.deb, installing nothing but these packages;
#   5. c_pkgconfig     quickstart.c built with only `pkg-config --cflags --libs ifpm`, run against
#                      the system's libifpm.so.0; the installed ifpm.pc requires nothing private;
#   6. fortran_pkgconfig  quickstart.f90 with only `pkg-config --cflags --libs ifpm-fortran`;
#   7. ifpm_scene      the installed ifpm-scene (no run path) runs the heat scene to its
#                      documented error;
#   8. python          quickstart.py with no PYTHONPATH or IFPM_LIBRARY: the system's package
#                      and library;
#   9. purge           the packages purged (also when a step fails), the installed package
#                      list as before, no file of theirs left.
# Each step prints a result line ([       OK ] name / [  FAILED  ] name) that tools/
# test_summary.py counts; the first failure stops the test (exit status 1).
#
#   test_debian.sh SOURCE BUILD
# SOURCE is the source tree, BUILD a configured build directory of it (meson dist needs one).
# Runs as root (it installs packages) and only when none of the packages is installed already,
# so that it leaves the machine as it found it.
set -eu
source=$1 build=$2
packages="libifpm0 libifpm-dev python3-ifpm ifpm-scene"
work=""
installed=no
current=""

passed() { echo "[       OK ] $current ($(($(date +%s) - began))s)"; }
# failed WHY: the current step failed; the test stops.
failed() {
  echo "test_debian: $current: $1" >&2
  echo "[  FAILED  ] $current"
  exit 1
}
step() { current=$1 began=$(date +%s); echo "== $1: $2"; }

purge_packages() {
  [ "$installed" = yes ] || return 0
  installed=no
  DEBIAN_FRONTEND=noninteractive apt-get purge -y -q -o DPkg::Lock::Timeout=300 $packages > "$work/purge.log" 2>&1
}

cleanup() {
  status=$?
  if [ "$installed" = yes ]; then
    purge_packages || { cat "$work/purge.log" >&2; echo "test_debian: purging $packages failed" >&2; status=1; }
  fi
  [ -z "$work" ] || rm -rf "$work"
  exit $status
}
# Interrupted (meson test's timeout sends SIGTERM to the whole process group, then SIGKILL half
# a second later): the purge runs in a session of its own, which neither signal reaches.
interrupted() {
  trap - EXIT
  if [ "$installed" = yes ]; then
    setsid -f sh -c "DEBIAN_FRONTEND=noninteractive apt-get purge -y -q -o DPkg::Lock::Timeout=300 \
      $packages > /dev/null 2>&1; rm -rf '$work'"
    echo "test_debian: interrupted; purging $packages in the background" >&2
  elif [ -n "$work" ]; then
    rm -rf "$work"
  fi
  exit 1
}
trap cleanup EXIT
trap interrupted INT TERM HUP

# What the package build must not inherit: a make jobserver, a build tree's library or package.
unset MAKEFLAGS MFLAGS MAKELEVEL PYTHONPATH IFPM_LIBRARY IFPM_BUILD_DIR PKG_CONFIG_PATH LD_LIBRARY_PATH

step dist "release tarball extracted into a fresh directory"
[ "$(id -u)" = 0 ] || failed "needs root (apt-get install of the built packages)"
for package in $packages; do
  case "$(dpkg-query -W -f='${db:Status-Status}' "$package" 2>/dev/null || true)" in
    '' | not-installed) ;;
    *) failed "$package is installed already; this test would replace it (apt-get purge $packages)" ;;
  esac
done
work=$(mktemp -d /tmp/ifpm-debian.XXXXXX)
chmod 755 "$work"  # apt's unprivileged download user reads the .debs from here
version=$(sed -n "s/^  version : '\([^']*\)',$/\1/p" "$source/meson.build")
[ -n "$version" ] || failed "no project version in $source/meson.build"
# A git checkout of its own (not a tarball extracted inside some other repository).
if [ "$(git -C "$source" rev-parse --show-toplevel 2>/dev/null)" = "$(cd "$source" && pwd -P)" ]; then
  rm -f "$build/meson-dist/libifpm-$version.tar.xz"
  meson dist -C "$build" --formats xztar --no-tests --allow-dirty > "$work/dist.log" 2>&1 ||
    { cat "$work/dist.log"; failed "meson dist failed"; }
  tarball="$build/meson-dist/libifpm-$version.tar.xz"
  [ -f "$tarball" ] || failed "meson dist wrote no $tarball"
  tar -xJf "$tarball" -C "$work"
  echo "$(basename "$tarball"): $(wc -c < "$tarball") bytes, $(tar -tJf "$tarball" | grep -vc '/$') files"
else
  # Not a git checkout (an extracted tarball): the tree itself, without its build directories.
  mkdir "$work/libifpm-$version"
  (cd "$source" && find . -mindepth 1 -maxdepth 1 ! -name 'build*' ! -name out ! -name 'obj-*' \
     -exec cp -a {} "$work/libifpm-$version/" \;)
  echo "$source is not a git checkout: its tree (without build*/, out/) stands for the tarball"
fi
tree="$work/libifpm-$version"
[ -f "$tree/debian/control" ] || failed "no debian/ in the tarball"
passed

step build_offline "dpkg-buildpackage -us -uc -b with no network"
unshare --net true 2> "$work/unshare.log" || { cat "$work/unshare.log"; failed "unshare --net does not work here"; }
# noddebs: no debug symbol packages. Not nodoc: the packages build no documentation, and
# nodoc would only drop ifpm-scene's man page.
if ! (cd "$tree" && DEB_BUILD_OPTIONS="parallel=2 noddebs" \
        unshare --net dpkg-buildpackage -us -uc -b) > "$work/build.log" 2>&1; then
  tail -n 80 "$work/build.log"
  failed "the package build failed (last lines above)"
fi
grep -E "^(Ok|Fail|Skipped|Timeout|Expected Fail|Unexpected Pass): " "$work/build.log" | tr '\n' ' '
echo
for package in $packages; do
  ls "$work/${package}_"*.deb > /dev/null 2>&1 || failed "no ${package} .deb built"
done
# The packages' version is debian/changelog's top entry: its upstream part the release.
deb_version=$(dpkg-deb -f "$(ls "$work"/libifpm0_*.deb | head -n 1)" Version)
[ "${deb_version%-*}" = "$version" ] || failed "libifpm0 is version $deb_version, the release $version"
passed

step lintian "lintian on the .changes (errors fail)"
changes=$(ls "$work"/libifpm_*.changes)
lintian --fail-on error --tag-display-limit 0 "$changes" > "$work/lintian.log" 2>&1 ||
  { cat "$work/lintian.log"; failed "lintian reports errors"; }
cat "$work/lintian.log"
echo "lintian: $(grep -c '^E: ' "$work/lintian.log" || true) errors, $(grep -c '^W: ' "$work/lintian.log" || true) warnings"
passed

step install "apt-get install ./*.deb"
dpkg-query -W -f='${Package}:${Architecture} ${Version} ${Status}\n' | sort > "$work/before.list"
installed=yes  # from here on the trap purges, whatever apt-get did
(cd "$work" && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends -o DPkg::Lock::Timeout=300 \
   $(for package in $packages; do echo ./"${package}"_*.deb; done)) > "$work/install.log" 2>&1 ||
  { cat "$work/install.log"; failed "apt-get install failed"; }
dpkg-query -W -f='${Package}:${Architecture} ${Version} ${Status}\n' | sort > "$work/installed.list"
# Only the four packages are new: everything they depend on is in the build's dependencies.
added=$(comm -13 "$work/before.list" "$work/installed.list" | cut -d' ' -f1 | sed 's/:.*//' | sort | tr '\n' ' ')
[ "$added" = "$(echo $packages | tr ' ' '\n' | sort | tr '\n' ' ')" ] || failed "apt-get installed: $added"
passed

step c_pkgconfig "quickstart.c with pkg-config ifpm alone"
[ -z "$(pkg-config --print-requires-private ifpm)" ] ||
  failed "ifpm.pc requires private packages: $(pkg-config --print-requires-private ifpm)"
flags=$(pkg-config --cflags --libs ifpm) || failed "pkg-config ifpm failed"
cc -std=c11 -Wall -Werror "$source/examples/quickstart.c" -o "$work/quickstart_c" $flags ||
  failed "quickstart.c does not build with: $flags"
"$work/quickstart_c" > "$work/c.out" || { cat "$work/c.out"; failed "quickstart_c failed"; }
grep -q "0.3770   0.8977   1.0000" "$work/c.out" || { cat "$work/c.out"; failed "quickstart_c printed the wrong table"; }
# The loader's libifpm.so.0 is libifpm0's file (/lib may be a link to /usr/lib).
library=$(ldd "$work/quickstart_c" | sed -n 's/^\s*libifpm\.so\.0 => \(\S*\) .*/\1/p')
owner=$(dpkg-query -S "$(readlink -f "${library:-/nonexistent}")" 2>/dev/null | cut -d: -f1)
[ "$owner" = libifpm0 ] || failed "quickstart_c loads libifpm.so.0 from '$library', not libifpm0's"
passed

step fortran_pkgconfig "quickstart.f90 with pkg-config ifpm-fortran alone"
flags=$(pkg-config --cflags --libs ifpm-fortran) || failed "pkg-config ifpm-fortran failed"
(cd "$work" && gfortran -std=f2008 "$source/examples/quickstart.f90" -o quickstart_f $flags) ||
  failed "quickstart.f90 does not build with: $flags"
"$work/quickstart_f" > "$work/f.out" || { cat "$work/f.out"; failed "quickstart_f failed"; }
grep -q "0.8977" "$work/f.out" || { cat "$work/f.out"; failed "quickstart_f printed the wrong table"; }
passed

step ifpm_scene "ifpm-scene runs a shipped scene"
[ "$(command -v ifpm-scene)" = /usr/bin/ifpm-scene ] || failed "ifpm-scene is not /usr/bin/ifpm-scene"
ifpm-scene --version | grep -qF "libifpm $version" || failed "ifpm-scene --version: $(ifpm-scene --version)"
# No run path in /usr/bin (Debian forbids one to the system's directories; src/cli/meson.build
# sets none for prefix /usr), so the loader's libifpm0 is the one found.
! readelf -d /usr/bin/ifpm-scene | grep -qE '\((RPATH|RUNPATH)\)' ||
  failed "/usr/bin/ifpm-scene has a run path: $(readelf -d /usr/bin/ifpm-scene | grep -E 'RPATH|RUNPATH')"
(cd "$work" && OMP_NUM_THREADS=1 ifpm-scene "$source/examples/scenes/heat2d.ini" \
   --set output.vtk= --set output.csv=) > "$work/scene.out" 2>&1 ||
  { cat "$work/scene.out"; failed "ifpm-scene heat2d.ini failed"; }
# The heat scene's FPM error at t = 0.05 (README.md, "Scenes": 1.4e-3) after its 410 steps.
grep -q "410 steps" "$work/scene.out" && grep -q "l2 = 1\.36[0-9]*e-03 " "$work/scene.out" ||
  { cat "$work/scene.out"; failed "ifpm-scene heat2d.ini: not 410 steps to l2 = 1.36e-03"; }
passed

step python "quickstart.py with no PYTHONPATH or IFPM_LIBRARY"
(cd "$work" && /usr/bin/python3 "$source/examples/quickstart.py") > "$work/py.out" 2>&1 ||
  { cat "$work/py.out"; failed "quickstart.py failed"; }
grep -q "0.8977" "$work/py.out" || { cat "$work/py.out"; failed "quickstart.py printed the wrong table"; }
(cd "$work" && /usr/bin/python3 -c "import ifpm; print(ifpm.__file__, ifpm.library_path)") > "$work/where.out" ||
  failed "import ifpm failed"
multiarch=$(dpkg-architecture -qDEB_HOST_MULTIARCH)
[ "$(cat "$work/where.out")" = "/usr/lib/python3/dist-packages/ifpm/__init__.py /usr/lib/$multiarch/libifpm.so.0" ] ||
  failed "ifpm and its library from: $(cat "$work/where.out")"
passed

step purge "apt-get purge, and the machine as before"
purge_packages || { cat "$work/purge.log"; failed "apt-get purge failed"; }
dpkg-query -W -f='${Package}:${Architecture} ${Version} ${Status}\n' | sort > "$work/after.list"
cmp -s "$work/before.list" "$work/after.list" ||
  { diff "$work/before.list" "$work/after.list"; failed "the installed packages differ from before"; }
for path in /usr/include/ifpm /usr/lib/python3/dist-packages/ifpm /usr/bin/ifpm-scene \
            "/usr/lib/$multiarch/libifpm.so.0" "/usr/lib/$multiarch/pkgconfig/ifpm.pc"; do
  [ ! -e "$path" ] || failed "$path left behind"
done
passed
