#!/bin/sh
# Draws the two figures of doc/scenes.md from runs of heat2d.ini (gnuplot, pngcairo):
#   doc/images/heat2d_error_vs_time.png  l2 error against time for SPH, FPM and IFPM
#   doc/images/heat2d_field.png          the FPM field at t_end on the particles
# usage: tools/scene_figures.sh [BUILD_DIR]   (default build; run from the source tree)
set -eu
build=${1:-build}
scene=examples/scenes/heat2d.ini
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

for method in sph fpm ifpm; do
  "$build/src/cli/ifpm-scene" "$scene" --quiet --set scene.method=$method --set output.every=5 \
    --set output.csv="$work/$method.csv" --set output.vtk="$work/$method"
done

# The last FPM frame's points and u, as "x y u" rows (ASCII VTK PolyData written by the engine).
last=$(ls "$work"/fpm_*.vtp | sort | tail -n 1)
/usr/bin/python3 - "$last" "$work/field.dat" <<'PY'
import sys
import xml.etree.ElementTree as ET
piece = ET.parse(sys.argv[1]).getroot().find("./PolyData/Piece")
points = [float(v) for v in piece.find("./Points/DataArray").text.split()]
u = [float(v) for v in piece.find("./PointData/DataArray[@Name='u']").text.split()]
with open(sys.argv[2], "w") as out:
    for k, value in enumerate(u):
        out.write(f"{points[3 * k]} {points[3 * k + 1]} {value}\n")
PY

gnuplot <<GP
set terminal pngcairo size 800,500
set output 'doc/images/heat2d_error_vs_time.png'
set datafile separator ','
set title 'heat2d.ini (33 x 33 grid, RK4): error against time'
set xlabel 't'
set ylabel 'l2 error / max |exact|'
set logscale y
set format y '%.0e'
set key bottom right
set yrange [1e-5:3e-2]
plot '$work/sph.csv' every ::1 using 2:3 with lines lw 2 title 'SPH (Brookshaw)', \
     '$work/fpm.csv' every ::1 using 2:3 with lines lw 2 title 'FPM (positive stencils)', \
     '$work/ifpm.csv' every ::1 using 2:3 with lines lw 2 title 'IFPM (positive stencils)', \
     '$work/sph.csv' every ::1 using 2:7 with lines dt 2 lc 1 title 'SPH, next to the boundary (linf)', \
     '$work/fpm.csv' every ::1 using 2:7 with lines dt 2 lc 2 title 'FPM, next to the boundary (linf)', \
     '$work/ifpm.csv' every ::1 using 2:7 with lines dt 2 lc 3 title 'IFPM, next to the boundary (linf)'
set output 'doc/images/heat2d_field.png'
set datafile separator whitespace
# The error plot's y range must not carry over: the field is drawn on the unit square.
set terminal pngcairo size 700,640
unset logscale
set xrange [0:1]
set yrange [0:1]
set format x '%.1f'
set format y '%.1f'
set xtics 0.2
set ytics 0.2
set title 'heat2d.ini, FPM: u at t = 0.05 (exact: exp(-2 pi^2 t) sin(pi x) sin(pi y))'
set xlabel 'x'
set ylabel 'y'
set cblabel 'u'
set format cb '%.2f'
set size ratio -1
set palette rgb 33,13,10
plot '$work/field.dat' using 1:2:3 with points pt 5 ps 1.4 palette notitle
GP
echo "wrote doc/images/heat2d_error_vs_time.png and doc/images/heat2d_field.png"
