#!/bin/sh
# meson install step: copies the compiled module MODULE.mod (ifpm.mod, ifpm_mpi.mod; meson writes
# it into the static library's private directory, which install_data cannot name) to its
# compiler-named directory.
#   install_module.sh PRIVATE_DIR DEST MODULE (PRIVATE_DIR absolute, DEST relative to the prefix)
set -eu
dest="${DESTDIR:-}${MESON_INSTALL_PREFIX}/$2"
mkdir -p "$dest"
cp "$1/$3.mod" "$dest/"
