#!/bin/sh
# Installs the build into a temporary prefix and builds and runs one C program with pkg-config
# and with CMake (find_package of this release's MAJOR.MINOR), one MPI program with CMake
# (ifpm::ifpm_mpi) under mpirun, one Fortran and one Python program against the installed copy
# only (pkg-config, the installed CMake configuration, module source and package), and runs the
# installed ifpm-scene without LD_LIBRARY_PATH: its relative run path finds the staged libraries,
# in a prefix other than the one the build was configured for.
#
#   test_install.sh BUILD SOURCE PYTHON FORTRAN_COMPILER PYTHON_TESTED MPI_BUILT
# FORTRAN_COMPILER is the build's (empty when it has no Fortran); PYTHON_TESTED is "python" when
# the build tests the Python package; MPI_BUILT is "mpi" when the build has libifpm_mpi. What
# the build has must run here: a failure otherwise.
set -eu
build=$1 source=$2 python=$3 fortran=$4 python_tested=$5 mpi_built=$6
ran="C"
not_configured=""
# The release (meson.build's project version): find_package asks for its MAJOR.MINOR.
version=$(sed -n "s/^  version : '\([^']*\)',$/\1/p" "$source/meson.build")
major=${version%%.*} minor=${version#*.}
minor=${minor%%.*}
[ -n "$version" ] && [ "$major.$minor" != "$version" ] || { echo "test_install: no MAJOR.MINOR.PATCH version in $source/meson.build"; exit 1; }
stage=$(mktemp -d)
trap 'rm -rf "$stage"' EXIT
meson install -C "$build" --destdir "$stage" --no-rebuild --quiet
header=$(find "$stage" -path '*/include/ifpm/ifpm.h' | head -n 1)
[ -n "$header" ] || { echo "test_install: no header installed under $stage"; exit 1; }
root=$(dirname "$(dirname "$(dirname "$header")")")  # the staged prefix
pcdir=$(dirname "$(find "$root" -name ifpm.pc | head -n 1)")
libdir=$(dirname "$(find "$root" -name 'libifpm.so.0' | head -n 1)")
[ -f "$pcdir/ifpm.pc" ] && [ -f "$libdir/libifpm.so.0" ] || { echo "test_install: nothing installed"; exit 1; }
export PKG_CONFIG_PATH="$pcdir" LD_LIBRARY_PATH="$libdir"

echo "== C against the installed headers and ifpm.pc"
cc -std=c11 -Wall -Werror "$source/examples/quickstart.c" -o "$stage/quickstart_c" \
  $(pkg-config --define-variable=prefix="$root" --cflags --libs ifpm)
"$stage/quickstart_c" > "$stage/c.out"
grep -q "0.3770   0.8977   1.0000" "$stage/c.out" || { cat "$stage/c.out"; exit 1; }

echo "== C with CMake: find_package(ifpm) and ifpm::ifpm from the installed configuration"
command -v cmake >/dev/null || { echo "test_install: cmake not found (make check installs it)"; exit 1; }
mkdir -p "$stage/cmake_user"
cat > "$stage/cmake_user/CMakeLists.txt" <<CMAKE
cmake_minimum_required(VERSION 3.13)
project(ifpm_cmake_user C)
find_package(ifpm $major.$minor REQUIRED)
add_executable(quickstart_cmake "$source/examples/quickstart.c")
target_link_libraries(quickstart_cmake PRIVATE ifpm::ifpm)
CMAKE
cmake -S "$stage/cmake_user" -B "$stage/cmake_build" -DCMAKE_PREFIX_PATH="$root" > "$stage/cmake.log" 2>&1 &&
  cmake --build "$stage/cmake_build" >> "$stage/cmake.log" 2>&1 || { cat "$stage/cmake.log"; exit 1; }
"$stage/cmake_build/quickstart_cmake" > "$stage/cmake.out"
grep -q "0.3770   0.8977   1.0000" "$stage/cmake.out" || { cat "$stage/cmake.out"; exit 1; }
# Versions this release does not provide are refused: the next minor release and the next major.
for refused in "$major.$((minor + 1))" "$((major + 1)).0"; do
  sed -i "s/find_package(ifpm [0-9.]* REQUIRED)/find_package(ifpm $refused REQUIRED)/" "$stage/cmake_user/CMakeLists.txt"
  if cmake -S "$stage/cmake_user" -B "$stage/cmake_build_$refused" -DCMAKE_PREFIX_PATH="$root" > "$stage/cmake_$refused.log" 2>&1; then
    echo "test_install: find_package(ifpm $refused) succeeded against $version in $(ls -d "$root"/lib*/*/cmake/ifpm "$root"/lib*/cmake/ifpm 2>/dev/null)"; exit 1
  fi
done
ran="$ran, CMake"

# A CMake project that only reports what find_package(ifpm ${1}) found.
probe_components() {
  rm -rf "$stage/cmake_probe" "$stage/cmake_probe_build"
  mkdir -p "$stage/cmake_probe"
  cat > "$stage/cmake_probe/CMakeLists.txt" <<CMAKE
cmake_minimum_required(VERSION 3.13)
project(ifpm_cmake_probe C)
find_package(ifpm $major.$minor $1)
foreach(variable ifpm_FOUND ifpm_mpi_FOUND)
  if(\${variable})
    message(STATUS "probe: \${variable} true")
  else()
    message(STATUS "probe: \${variable} false")
  endif()
endforeach()
if(TARGET ifpm::ifpm_mpi)
  message(STATUS "probe: ifpm::ifpm_mpi defined")
endif()
CMAKE
  cmake -S "$stage/cmake_probe" -B "$stage/cmake_probe_build" -DCMAKE_PREFIX_PATH="$root" > "$stage/probe.log" 2>&1 ||
    { cat "$stage/probe.log"; echo "test_install: find_package(ifpm $1) without REQUIRED stopped CMake"; exit 1; }
}
# Checks that the last probe's log has the line $1.
probe_says() {
  grep -qF -- "$1" "$stage/probe.log" || { cat "$stage/probe.log"; echo "test_install: expected '$1'"; exit 1; }
}
# A libifpm without MPI: COMPONENTS mpi is not found, with the reason; OPTIONAL_COMPONENTS mpi
# finds ifpm without ifpm::ifpm_mpi.
check_without_mpi_component() {
  probe_components "COMPONENTS mpi"
  probe_says "probe: ifpm_FOUND false"
  probe_says "libifpm was built without MPI"
  probe_components "OPTIONAL_COMPONENTS mpi"
  probe_says "probe: ifpm_FOUND true"
  probe_says "probe: ifpm_mpi_FOUND false"
  if grep -q "ifpm::ifpm_mpi defined" "$stage/probe.log"; then
    cat "$stage/probe.log"; echo "test_install: ifpm::ifpm_mpi defined without MPI"; exit 1
  fi
}

cmake_config=$(find "$root" -name ifpmConfig.cmake | head -n 1)
if [ "$mpi_built" = mpi ]; then
  echo "== MPI with CMake: find_package(ifpm COMPONENTS mpi) and ifpm::ifpm_mpi, under mpirun -np 2"
  [ -f "$libdir/libifpm_mpi.so.0" ] || { echo "test_install: libifpm_mpi not installed"; exit 1; }
  command -v mpirun >/dev/null || { echo "test_install: mpirun not found (make check installs openmpi-bin)"; exit 1; }
  mkdir -p "$stage/cmake_mpi_user"
  # SPH of f = 1 on quickstart.c's ten particles, split over the ranks; rank 0 gathers the
  # values, prints them as quickstart.c prints its SPH column, and compares them with the
  # serial SPH of the same particles.
  cat > "$stage/cmake_mpi_user/sph_mpi.c" <<'C'
#include <math.h>
#include <stdio.h>

#include <ifpm/ifpm.h>
#include <ifpm/ifpm_mpi.h>

#define N 10

int main(int argc, char **argv) {
  const double x[N] = {0.3770, 2.3160, 3.9550, 4.8890, 6.2410, 6.7910, 7.9620, 8.8520, 9.1330, 9.8800};
  const double f[N] = {1, 1, 1, 1, 1, 1, 1, 1, 1, 1};
  int rank, size, failed = 0;
  MPI_Init(&argc, &argv);
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  int counts[64], displs[64];
  for (int r = 0; r < size && r < 64; ++r) {
    displs[r] = N * r / size;
    counts[r] = N * (r + 1) / size - displs[r];
  }
  /* Every rank knows the union's Voronoi volumes on [0, 10], as quickstart.c uses. */
  ifpm_particles *p = ifpm_particles_alloc(1, N);
  ifpm_kernel *k = ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 1, 1.0);
  if (size > 64 || !p || !k || ifpm_particles_set_positions(p, x) || ifpm_particles_volumes_voronoi1d(p, 0.0, 10.0)) {
    fprintf(stderr, "rank %d: libifpm: %s\n", rank, ifpm_last_error());
    MPI_Abort(MPI_COMM_WORLD, 1);
  }
  const double *volumes = ifpm_particles_volumes(p);
  const size_t first = (size_t)displs[rank], n_local = (size_t)counts[rank];
  double local[N], distributed[N], serial[N];
  ifpm_mpi_approx *a = ifpm_mpi_approx_alloc(MPI_COMM_WORLD, ifpm_approx_sph, 1, k);
  /* Collective: every rank gets the same status. */
  if (!a || ifpm_mpi_approx_init(a, n_local, x + first, volumes + first) ||
      ifpm_mpi_approx_apply(a, f + first, local, NULL)) {
    if (rank == 0) fprintf(stderr, "libifpm_mpi: %s\n", ifpm_mpi_last_error());
    ifpm_mpi_approx_free(a);
    MPI_Finalize();
    return 1;
  }
  MPI_Gatherv(local, counts[rank], MPI_DOUBLE, distributed, counts, displs, MPI_DOUBLE, 0, MPI_COMM_WORLD);
  if (rank == 0) {
    ifpm_approx *a_serial = ifpm_approx_alloc(ifpm_approx_sph, 1, k);
    if (!a_serial || ifpm_approx_init(a_serial, p) || ifpm_approx_apply(a_serial, f, serial, NULL)) {
      fprintf(stderr, "libifpm: %s\n", ifpm_last_error());
      failed = 1;
    }
    printf("ranks %d\n", size);
    for (int i = 0; i < N && !failed; ++i) {
      printf("%6.4f  %7.4f\n", x[i], distributed[i]);
      /* ifpm_mpi.h promises the union's results to 1e-13 relative. */
      if (!(fabs(distributed[i] - serial[i]) <= 1e-13 * fabs(serial[i]))) {
        fprintf(stderr, "particle %d: distributed %.17g, serial %.17g\n", i, distributed[i], serial[i]);
        failed = 1;
      }
    }
    ifpm_approx_free(a_serial);
  }
  MPI_Bcast(&failed, 1, MPI_INT, 0, MPI_COMM_WORLD);
  ifpm_mpi_approx_free(a);
  ifpm_kernel_free(k);
  ifpm_particles_free(p);
  MPI_Finalize();
  return failed;
}
C
  cat > "$stage/cmake_mpi_user/CMakeLists.txt" <<CMAKE
cmake_minimum_required(VERSION 3.13)
project(ifpm_cmake_mpi_user C)
find_package(ifpm $major.$minor REQUIRED COMPONENTS mpi)
add_executable(sph_mpi sph_mpi.c)
target_link_libraries(sph_mpi PRIVATE ifpm::ifpm_mpi m)
CMAKE
  cmake -S "$stage/cmake_mpi_user" -B "$stage/cmake_mpi_build" -DCMAKE_PREFIX_PATH="$root" > "$stage/cmake_mpi.log" 2>&1 &&
    cmake --build "$stage/cmake_mpi_build" >> "$stage/cmake_mpi.log" 2>&1 || { cat "$stage/cmake_mpi.log"; exit 1; }
  # OpenMPI refuses root without the two variables (containers run tests as root).
  env OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMP_NUM_THREADS=1 \
    mpirun -np 2 --oversubscribe "$stage/cmake_mpi_build/sph_mpi" > "$stage/mpi.out" ||
    { cat "$stage/mpi.out"; echo "test_install: sph_mpi failed under mpirun -np 2"; exit 1; }
  # Two ranks of one job (not two jobs of one rank each), and the values of quickstart.c's
  # SPH column (printed by the installed serial library above).
  [ "$(head -n 1 "$stage/mpi.out")" = "ranks 2" ] || { cat "$stage/mpi.out"; echo "test_install: not one job of 2 ranks"; exit 1; }
  awk 'NR > 1 { print $1, $2 }' "$stage/c.out" > "$stage/c_sph.out"
  awk 'NR > 1 { print $1, $2 }' "$stage/mpi.out" > "$stage/mpi_sph.out"
  [ "$(wc -l < "$stage/mpi_sph.out")" -eq 10 ] && cmp -s "$stage/c_sph.out" "$stage/mpi_sph.out" ||
    { diff "$stage/c_sph.out" "$stage/mpi_sph.out"; echo "test_install: distributed SPH differs from quickstart.c's"; exit 1; }
  # The same configuration as a libifpm without MPI installs it.
  probe_components "OPTIONAL_COMPONENTS mpi"
  probe_says "probe: ifpm_FOUND true"
  probe_says "probe: ifpm_mpi_FOUND true"
  probe_says "probe: ifpm::ifpm_mpi defined"
  sed -i 's/^set(_ifpm_has_mpi TRUE)$/set(_ifpm_has_mpi FALSE)/' "$cmake_config"
  grep -q '^set(_ifpm_has_mpi FALSE)$' "$cmake_config" || { echo "test_install: no _ifpm_has_mpi in $cmake_config"; exit 1; }
  check_without_mpi_component
  sed -i 's/^set(_ifpm_has_mpi FALSE)$/set(_ifpm_has_mpi TRUE)/' "$cmake_config"
  ran="$ran, MPI (CMake, mpirun -np 2)"
else
  echo "== CMake without MPI: find_package(ifpm COMPONENTS mpi) is refused with the reason"
  [ ! -e "$libdir/libifpm_mpi.so.0" ] || { echo "test_install: libifpm_mpi installed by a build without MPI"; exit 1; }
  check_without_mpi_component
  not_configured="$not_configured MPI"
fi
# A component libifpm does not have is refused by name.
probe_components "COMPONENTS nosuch"
probe_says "probe: ifpm_FOUND false"
probe_says "libifpm has no component 'nosuch'"

if [ -n "$fortran" ]; then
  echo "== Fortran against the installed module source"
  [ -f "$root/include/ifpm/fortran/ifpm.f90" ] || { echo "test_install: no Fortran module installed"; exit 1; }
  # $fortran unquoted: the compiler's command may be several words (a launcher first).
  (cd "$stage" && $fortran -std=f2008 "$root/include/ifpm/fortran/ifpm.f90" "$source/examples/quickstart.f90" \
    -L"$libdir" -lifpm -o quickstart_f)
  "$stage/quickstart_f" > "$stage/f.out"
  grep -q "0.8977" "$stage/f.out" || { cat "$stage/f.out"; exit 1; }
  echo "== Fortran against the installed compiled module, with only pkg-config ifpm-fortran's flags"
  pkg-config --exists ifpm-fortran || { echo "test_install: no ifpm-fortran.pc installed"; exit 1; }
  mkdir -p "$stage/fortran_pc"
  (cd "$stage/fortran_pc" && $fortran -std=f2008 "$source/examples/quickstart.f90" -o quickstart_f \
    $(pkg-config --define-variable=prefix="$root" --cflags --libs ifpm-fortran))
  "$stage/fortran_pc/quickstart_f" > "$stage/fpc.out"
  grep -q "0.8977" "$stage/fpc.out" || { cat "$stage/fpc.out"; exit 1; }
  ran="$ran, Fortran (source and compiled module)"
else
  not_configured="$not_configured Fortran"
fi

if [ "$python_tested" = python ]; then
  echo "== Python against the installed package"
  package=$(find "$root" -type d -name ifpm -path '*python3*' | head -n 1)
  [ -n "$package" ] || { echo "test_install: no Python package installed"; exit 1; }
  env -u IFPM_LIBRARY -u IFPM_BUILD_DIR PYTHONPATH="$(dirname "$package")" \
    "$python" "$source/examples/quickstart.py" > "$stage/py.out"
  grep -q "0.8977" "$stage/py.out" || { cat "$stage/py.out"; exit 1; }
  env -u IFPM_LIBRARY PYTHONPATH="$(dirname "$package")" "$python" -c \
    "import ifpm, sys; sys.exit(0 if ifpm.library_path.startswith('$stage') else 'loaded ' + ifpm.library_path)"
  ran="$ran, Python"
else
  not_configured="$not_configured Python"
fi
echo "== ifpm-scene from the staged prefix, without LD_LIBRARY_PATH"
# The build was configured for its own prefix (/usr/local by default), not for the stage: the
# command finds libifpm (and libifpm_mpi) through its run path $ORIGIN/<bindir to libdir>
# (src/cli/meson.build), those of the stage and not a system-wide copy.
scene=$(find "$root" -name ifpm-scene -type f | head -n 1)
[ -n "$scene" ] && [ -x "$scene" ] || { echo "test_install: no ifpm-scene installed under $root"; exit 1; }
scene_libraries="libifpm.so.0"
[ "$mpi_built" != mpi ] || scene_libraries="$scene_libraries libifpm_mpi.so.0"
env -u LD_LIBRARY_PATH ldd "$scene" > "$stage/scene.ldd" 2>&1 || { cat "$stage/scene.ldd"; echo "test_install: ldd $scene failed"; exit 1; }
for library in $scene_libraries; do
  found=$(sed -n "s/^\s*$library => \(\S*\) .*/\1/p" "$stage/scene.ldd")
  case "$found" in
    "$stage"/*) [ "$(readlink -f "$found")" = "$(readlink -f "$libdir/$library")" ] ||
                  { cat "$stage/scene.ldd"; echo "test_install: ifpm-scene loads $found, not $libdir/$library"; exit 1; } ;;
    *) cat "$stage/scene.ldd"; readelf -d "$scene" | grep -i path
       echo "test_install: without LD_LIBRARY_PATH ifpm-scene loads $library from '${found:-nowhere}', not from the stage"; exit 1 ;;
  esac
done
env -u LD_LIBRARY_PATH "$scene" --version > "$stage/scene_version.out" 2>&1 &&
  grep -qxF "ifpm-scene (libifpm $version)" "$stage/scene_version.out" ||
  { cat "$stage/scene_version.out"; echo "test_install: ifpm-scene --version does not say libifpm $version"; exit 1; }
# The heat scene to its documented error (README.md, "Scenes": FPM l2 1.4e-3 at t = 0.05).
(cd "$stage" && env -u LD_LIBRARY_PATH OMP_NUM_THREADS=1 "$scene" "$source/examples/scenes/heat2d.ini" \
   --set output.vtk= --set output.csv=) > "$stage/scene.out" 2>&1 ||
  { cat "$stage/scene.out"; echo "test_install: the installed ifpm-scene failed on heat2d.ini"; exit 1; }
grep -q "410 steps" "$stage/scene.out" && grep -q "l2 = 1\.36[0-9]*e-03 " "$stage/scene.out" ||
  { cat "$stage/scene.out"; echo "test_install: ifpm-scene heat2d.ini: not 410 steps to l2 = 1.36e-03"; exit 1; }
ran="$ran, ifpm-scene (no LD_LIBRARY_PATH)"

echo "test_install: $ran ran against the installed copy${not_configured:+ (not in this build:$not_configured)}"
