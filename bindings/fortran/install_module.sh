#!/bin/sh
# meson install step: copies the compiled module ifpm.mod (meson writes it into the static
# library's private directory, which install_data cannot name) to its compiler-named directory.
#   install_module.sh PRIVATE_DIR DEST (PRIVATE_DIR absolute, DEST relative to the prefix)
set -eu
dest="${DESTDIR:-}${MESON_INSTALL_PREFIX}/$2"
mkdir -p "$dest"
cp "$1/ifpm.mod" "$dest/"
