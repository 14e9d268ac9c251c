#!/bin/sh
# Regenerates tests/data/plate_with_hole.nodes from tests/data/plate_with_hole.geo with gmsh
# (Debian: apt-get install gmsh; the file committed was made by gmsh 4.8.4). The tests read
# the committed file and do not need gmsh.
#
# Output: the node count, then "x y" per node with 17 significant digits, every node of the
# 2D triangle mesh (the boundary's included) once, in gmsh's node order.
#
#   sh tools/make_graded_cloud.sh [GEO [NODES]]
set -eu
top=$(cd "$(dirname "$0")/.." && pwd)
geo=${1:-$top/tests/data/plate_with_hole.geo}
nodes=${2:-$top/tests/data/plate_with_hole.nodes}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
gmsh -2 "$geo" -format msh2 -o "$work/mesh.msh" >"$work/gmsh.log" 2>&1 || { cat "$work/gmsh.log" >&2; exit 1; }
# msh2: $Nodes (count, then "id x y z"), $Elements ("id type ntags tags... nodes...", type 2 is
# a 3-node triangle). Only nodes of triangles are kept: geometry points that no triangle uses
# (the hole's centre) are dropped.
/usr/bin/python3 - "$work/mesh.msh" "$work/out.nodes" <<'PY'
import sys
lines = open(sys.argv[1]).read().split("\n")
start = lines.index("$Nodes")
coordinates = {}
for line in lines[start + 2:start + 2 + int(lines[start + 1])]:
    fields = line.split()
    coordinates[int(fields[0])] = (float(fields[1]), float(fields[2]))
start = lines.index("$Elements")
used = set()
for line in lines[start + 2:start + 2 + int(lines[start + 1])]:
    fields = [int(v) for v in line.split()]
    if fields[1] == 2:
        used.update(fields[3 + fields[2]:])
points = [coordinates[k] for k in sorted(used)]
if len(set(points)) != len(points):
    sys.exit("make_graded_cloud: the mesh has duplicate nodes")
with open(sys.argv[2], "w") as out:
    out.write("%d\n" % len(points))
    for x, y in points:
        out.write("%.17g %.17g\n" % (x, y))
PY
mv "$work/out.nodes" "$nodes"
echo "make_graded_cloud: $(head -n 1 "$nodes") nodes -> $nodes"
