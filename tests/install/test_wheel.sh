#!/bin/sh
# pip install . as a Python user does it (pyproject.toml, meson-python): a virtual environment
# that sees Debian's numpy, the wheel built offline from this source tree, then the quickstart
# run with no environment variable telling the package where the library is.
#   test_wheel.sh SOURCE PYTHON
set -eu
source=$1 python=$2
stage=$(mktemp -d)
trap 'rm -rf "$stage"' EXIT
"$python" -c "import mesonpy" 2>/dev/null || { echo "test_wheel: $python has no mesonpy (make check installs python3-mesonpy)"; exit 1; }
"$python" -m venv --system-site-packages "$stage/env"
# A copy of the tree: pip builds in place, and meson-python leaves files where it builds.
mkdir "$stage/src"
if git -C "$source" rev-parse --git-dir > /dev/null 2>&1; then
  (cd "$source" && git ls-files -z | xargs -0 cp --parents -t "$stage/src")
else  # an unpacked tarball: everything but the build directories
  cp -r "$source"/. "$stage/src"
  rm -rf "$stage/src"/build "$stage/src"/build-* "$stage/src"/out
fi
"$stage/env/bin/pip" install --no-build-isolation --no-index --quiet "$stage/src" > "$stage/pip.log" 2>&1 ||
  { cat "$stage/pip.log"; exit 1; }
cd "$stage"
env -u IFPM_LIBRARY -u IFPM_BUILD_DIR -u PYTHONPATH "$stage/env/bin/python" "$source/examples/quickstart.py" > py.out
grep -q "0.8977" py.out || { cat py.out; exit 1; }
env -u IFPM_LIBRARY -u IFPM_BUILD_DIR -u PYTHONPATH "$stage/env/bin/python" -c "
import sys, ifpm
where = ifpm.library_path
sys.exit(0 if where.startswith('$stage/env/') and '.ifpm.mesonpy.libs' in where else 'loaded ' + where)"
echo "test_wheel: pip install . built a wheel; import ifpm loads $(cd "$stage" && env -u IFPM_LIBRARY -u PYTHONPATH env/bin/python -c 'import ifpm; print(ifpm.library_path.split("site-packages/")[1])')"
