#!/bin/sh
# Installs the build into a temporary prefix and builds and runs one C program with pkg-config
# and with CMake (find_package), one Fortran and one Python program against the installed copy
# only (pkg-config, the installed module source, the installed package).
#
#   test_install.sh BUILD SOURCE PYTHON FORTRAN_COMPILER PYTHON_TESTED
# FORTRAN_COMPILER is the build's (empty when it has no Fortran); PYTHON_TESTED is "python" when
# the build tests the Python package. What the build has must run here: a failure otherwise.
set -eu
build=$1 source=$2 python=$3 fortran=$4 python_tested=$5
ran="C"
not_configured=""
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
find_package(ifpm 0.1 REQUIRED)
add_executable(quickstart_cmake "$source/examples/quickstart.c")
target_link_libraries(quickstart_cmake PRIVATE ifpm::ifpm)
CMAKE
cmake -S "$stage/cmake_user" -B "$stage/cmake_build" -DCMAKE_PREFIX_PATH="$root" > "$stage/cmake.log" 2>&1 &&
  cmake --build "$stage/cmake_build" >> "$stage/cmake.log" 2>&1 || { cat "$stage/cmake.log"; exit 1; }
"$stage/cmake_build/quickstart_cmake" > "$stage/cmake.out"
grep -q "0.3770   0.8977   1.0000" "$stage/cmake.out" || { cat "$stage/cmake.out"; exit 1; }
# A version this release does not provide is refused.
sed -i 's/find_package(ifpm 0.1 REQUIRED)/find_package(ifpm 1.0 REQUIRED)/' "$stage/cmake_user/CMakeLists.txt"
if cmake -S "$stage/cmake_user" -B "$stage/cmake_build_1" -DCMAKE_PREFIX_PATH="$root" > "$stage/cmake1.log" 2>&1; then
  echo "test_install: find_package(ifpm 1.0) succeeded against $(ls "$root"/lib*/*/cmake/ifpm 2>/dev/null)"; exit 1
fi
ran="$ran, CMake"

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
echo "test_install: $ran ran against the installed copy${not_configured:+ (not in this build:$not_configured)}"
