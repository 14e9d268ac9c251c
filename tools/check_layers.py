#!/usr/bin/env python3
"""Checks that src/'s includes point down only (README.md, "Layout": the layers of src/).

    check_layers.py [SRC_DIR]      (default: the repository's src/)

Every file under SRC_DIR (*.cpp, *.hpp, *.h, *.c) belongs to the layer named by its first
directory (src/approx/fpm.cpp is in approx). Each #include "..." (and each #include <...> that
names a file under SRC_DIR) is resolved as the compiler does: first beside the including file,
then under SRC_DIR. An include of another layer's file is an edge; an edge that ALLOWED does not
list is printed, one line each,

    src/kernels/shape_lanes.hpp:12: layer kernels includes layer neighbours (neighbours/search.hpp)

and the exit status is 1. An entry of ALLOWED that names a header ("approx/ifpm_reach.hpp")
allows that header alone, not its layer. Includes that resolve outside SRC_DIR (the public <ifpm/...> headers,
the system's, third parties') are no edges. A file or header in a directory ALLOWED does not
know is reported too: a new layer needs its line in the table. Exit 0: every edge is allowed.
"""
import os
import re
import sys

# Which layers (or single headers, "layer/file.hpp") each layer may include, lowest layers first;
# a layer may only name layers above it in this table (checked below), so the table itself has
# no cycle.
ALLOWED = {
    # errors and status codes, argument checks, the try/catch guard, particles, large memory,
    # SIMD dispatch: the ground floor, includes no other layer.
    "core": (),
    # small dense solves (fixed-size LU, Jacobi SVD) and condition estimates.
    "linalg": ("core",),
    # the kernel types (one file per kernel), their shapes and lanes, number densities.
    "kernels": ("core",),
    # neighbour search: cell grids, kd-tree, sorted line, nearest sets, spatial order.
    "neighbours": ("core",),
    # the methods (sph.cpp, fpm.cpp, ifpm.cpp) and their shared front end: plans, supports, apply.
    "approx": ("core", "linalg", "kernels", "neighbours"),
    # what is built on the methods' weights: Laplacians (positive stencil, Brookshaw), order-2 outputs.
    "operators": ("core", "linalg", "kernels", "neighbours", "approx"),
    # the extern "C" layer of libifpm: handles, argument checks, try/catch, status codes.
    "capi": ("core", "linalg", "kernels", "neighbours", "approx", "operators"),
    # Engines above libifpm: the public headers <ifpm/...> only, plus their own layer.
    # the scene engine (field and flow scenes), libifpm_scene's C API.
    "scene": (),
    # the ifpm-scene command line program.
    "cli": (),
    # libifpm_mpi: decomposition, halos, the distributed approximator and scene. Its halos must
    # hold every particle a row reads, which the methods' headers state (IFPM's reach, FPM's
    # widest support) so that no copy of the numbers drifts; it finds the particles with
    # libifpm's neighbour search (compiled into it) and its IndexList (core).
    "mpi": ("core", "neighbours", "approx/ifpm_reach.hpp", "approx/support_repair.hpp"),
}

SOURCE_SUFFIXES = (".cpp", ".hpp", ".h", ".c")
INCLUDE = re.compile(r'^\s*#\s*include\s*(?:"([^"]+)"|<([^>]+)>)')


def check_table():
    """Each layer names only layers above it in ALLOWED (so no cycle); raises if not."""
    seen = []
    for layer, allowed in ALLOWED.items():
        for lower in allowed:
            if lower.split("/")[0] not in seen:
                raise SystemExit(f"check_layers.py: ALLOWED: {layer} may include {lower}, "
                                 f"which is not a layer listed before it")
        seen.append(layer)


def strip_comments(text):
    """text with its comments blanked (newlines kept, so line numbers hold); string and character
    literals are kept as they are, so a "/*" inside one opens no comment."""
    out, i, n = [], 0, len(text)
    while i < n:
        c = text[i]
        if c == "/" and text.startswith("//", i):
            j = text.find("\n", i)
            i = n if j < 0 else j
        elif c == "/" and text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append("\n" * text.count("\n", i, j))
            i = j
        elif c in "\"'":
            j = i + 1
            while j < n and text[j] != c and text[j] != "\n":
                j += 2 if text[j] == "\\" else 1
            out.append(text[i:j + 1])
            i = j + 1
        else:
            out.append(c)
            i += 1
    return "".join(out)


def layer_of(relative):
    """The layer of a path relative to SRC_DIR: its first directory (None at the top of src/)."""
    parts = relative.split("/")
    return parts[0] if len(parts) > 1 else None


def resolve(src, including, name, quoted):
    """The header `name` included from `including` (relative to src) as a path relative to src,
    or None when it is no file of src/ (public, system or third-party headers)."""
    candidates = []
    if quoted:
        candidates.append(os.path.join(os.path.dirname(including), name))
    candidates.append(name)
    for candidate in candidates:
        relative = os.path.normpath(candidate).replace(os.sep, "/")
        if not relative.startswith("../") and os.path.isfile(os.path.join(src, relative)):
            return relative
    # A quoted include of a file that is not there but names a layer ("approx/x.hpp") is still
    # that layer's: the edge is what the line asks for, whether or not the file exists yet.
    first = name.split("/")[0]
    if quoted and "/" in name and first in ALLOWED:
        return os.path.normpath(name).replace(os.sep, "/")
    return None


def sources(src):
    for directory, subdirectories, files in os.walk(src):
        subdirectories.sort()
        for file in sorted(files):
            if file.endswith(SOURCE_SUFFIXES):
                yield os.path.relpath(os.path.join(directory, file), src).replace(os.sep, "/")


def violations(src):
    """One line per include edge ALLOWED does not list, in path and line order."""
    shown = os.path.basename(os.path.normpath(src))
    found = []
    for relative in sources(src):
        layer = layer_of(relative)
        if layer not in ALLOWED:
            found.append(f"{shown}/{relative}:1: not in a known layer ({layer or 'top of src'}): "
                         f"add it to ALLOWED in check_layers.py")
            continue
        with open(os.path.join(src, relative), encoding="utf-8", errors="replace") as f:
            text = strip_comments(f.read())
        for number, line in enumerate(text.split("\n"), start=1):
            match = INCLUDE.match(line)
            if not match:
                continue
            quoted = match.group(1) is not None
            header = resolve(src, relative, match.group(1) or match.group(2), quoted)
            if header is None:
                continue
            target = layer_of(header)
            if target == layer:
                continue
            if target not in ALLOWED:
                found.append(f"{shown}/{relative}:{number}: layer {layer} includes a header in no "
                             f"known layer ({header})")
            elif target not in ALLOWED[layer] and header not in ALLOWED[layer]:
                found.append(f"{shown}/{relative}:{number}: layer {layer} includes layer {target} "
                             f"({header})")
    return found


def main(argv):
    check_table()
    if len(argv) > 2:
        print("usage: check_layers.py [SRC_DIR]", file=sys.stderr)
        return 2
    src = argv[1] if len(argv) == 2 else os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                                      os.pardir, "src")
    if not os.path.isdir(src):
        print(f"check_layers.py: {src}: no such directory", file=sys.stderr)
        return 2
    found = violations(src)
    for line in found:
        print(line)
    if found:
        print(f"check_layers.py: {len(found)} include(s) against the layering", file=sys.stderr)
        return 1
    print(f"check_layers.py: {os.path.normpath(src)}: every include points down")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
