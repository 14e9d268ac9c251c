#!/bin/sh
# Installs the build into a temporary prefix and builds and runs one C, one Fortran and one
# Python program against the installed copy only (pkg-config, the installed module source,
# the installed package).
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

if [ -n "$fortran" ]; then
  echo "== Fortran against the installed module source"
  [ -f "$root/include/ifpm/fortran/ifpm.f90" ] || { echo "test_install: no Fortran module installed"; exit 1; }
  # $fortran unquoted: the compiler's command may be several words (a launcher first).
  (cd "$stage" && $fortran -std=f2008 "$root/include/ifpm/fortran/ifpm.f90" "$source/examples/quickstart.f90" \
    -L"$libdir" -lifpm -o quickstart_f)
  "$stage/quickstart_f" > "$stage/f.out"
  grep -q "0.8977" "$stage/f.out" || { cat "$stage/f.out"; exit 1; }
  ran="$ran, Fortran"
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
