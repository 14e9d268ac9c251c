# Plots of the accuracy/cost report, from the data files examples/accuracy_cost writes into
# OUT/plot_data. accuracy_cost runs this itself; to redraw by hand:
#   gnuplot -e "outdir='out'" tools/plot_accuracy_cost.gp
# Variables (all optional): outdir, datadir (default outdir/plot_data), figures (a list of
# fig3 fig4 front operators), fig3_methods, front_methods, operators_methods (order 2's),
# laplacians (the Laplacian series, method_operator), fig4_slope and fig4_intercept (the fit of
# log10 MSE against log10 n; fitted here when not given), threads.

if (!exists("outdir")) outdir = "out"
if (!exists("datadir")) datadir = outdir . "/plot_data"
if (!exists("figures")) figures = "fig3 fig4 front operators"
if (!exists("fig3_methods")) fig3_methods = "sph fpm ifpm"
if (!exists("front_methods")) front_methods = "sph fpm ifpm"
if (!exists("operators_methods")) operators_methods = "fpm ifpm"
if (!exists("laplacians")) laplacians = "sph_laplacian_brookshaw fpm_laplacian_positive fpm_laplacian_trace ifpm_laplacian_positive ifpm_laplacian_trace"
if (!exists("threads")) threads = 1

# pngcairo draws antialiased lines; the libgd png terminal is the fallback.
if (strstrt(GPVAL_TERMINALS, "pngcairo") > 0) {
  set terminal pngcairo size 900,650 enhanced font "sans,11" linewidth 1.5
} else {
  set terminal png size 900,650 enhanced
}

set logscale xy
set format x "10^{%L}"
set format y "10^{%L}"
set grid xtics ytics mxtics mytics lc rgb "#dddddd"
set key top left box opaque
set pointsize 1.2
method_colour(m) = m eq "sph" ? "#d62728" : m eq "fpm" ? "#1f77b4" : "#2ca02c"
thread_text = threads == 1 ? "1 thread" : threads == 0 ? "OpenMP default threads" : sprintf("%d threads", threads)

# Fig. 3 of the paper, re-measured: 1D, f = x on [0,100], init + apply time against n.
if (strstrt(figures, "fig3") > 0) {
  set output outdir . "/fig3_time_vs_n.png"
  set title "1D, f = x on [0,100]: init + apply time (the paper's Fig. 3 re-measured, " . thread_text . ")"
  set xlabel "number of particles n"
  set ylabel "init + apply time [s]"
  # A dotted line of slope 1 through the middle of the first method's points: cost linear in n.
  stats sprintf("%s/fig3_%s.dat", datadir, word(fig3_methods, 1)) using (log10($1)):(log10($2)) nooutput
  plot for [m in fig3_methods] sprintf("%s/fig3_%s.dat", datadir, m) using 1:2 \
         with linespoints lw 2 pt 7 lc rgb method_colour(m) title m, \
       10**(STATS_mean_y - STATS_mean_x) * x with lines dt 3 lw 2 lc rgb "#777777" title "linear in n"
  unset output
}

# Fig. 4 of the paper, re-measured: IFPM's MSE for f = x^2 against n, with the fitted slope.
if (strstrt(figures, "fig4") > 0) {
  fig4_file = datadir . "/fig4_ifpm_x2.dat"
  if (!exists("fig4_slope")) {
    set fit quiet
    set fit nolog
    fit_line(x) = fig4_intercept + fig4_slope * x
    fig4_intercept = 1; fig4_slope = -4  # non-zero starting values: fit scales its steps by them
    unset logscale  # the fit is of the logarithms themselves
    fit fit_line(x) fig4_file using (log10($1)):(log10($2)) via fig4_intercept, fig4_slope
    set logscale xy
  }
  stats fig4_file using (log10($1)):(log10($2)) nooutput
  set output outdir . "/fig4_ifpm_mse_vs_n.png"
  set title "IFPM, f = x^2 on [0,100]: mean squared error against n (the paper's Fig. 4)"
  set xlabel "number of particles n"
  set ylabel "MSE of the value"
  set key top right
  plot fig4_file using 1:2 with points pt 7 ps 1.6 lc rgb method_colour("ifpm") title "IFPM, measured", \
       10**fig4_intercept * x**fig4_slope with lines lw 2 lc rgb "black" \
         title sprintf("least-squares fit: MSE = C n^{%.3f}", fig4_slope), \
       10**(STATS_mean_y + 4 * STATS_mean_x) * x**(-4) with lines dt 2 lw 2 lc rgb "#777777" \
         title "the paper's claim: MSE = C n^{-4}"
  set key top left
  unset output
}

# The accuracy/cost front: 2D random particles, the smooth field, error against time.
# Each point is one particle count; solid: value, dashed: gradient.
if (strstrt(figures, "front") > 0) {
  set output outdir . "/accuracy_vs_time.png"
  set title "2D random particles, f = sin({/Symbol p}x) cos({/Symbol p}y): error against cost (" . thread_text . ")"
  set xlabel "init + apply time [s]"
  set ylabel "mean squared error"
  set key bottom left
  plot for [m in front_methods] sprintf("%s/front_%s.dat", datadir, m) using 1:2 \
         with linespoints lw 2 pt 7 lc rgb method_colour(m) title m . " value", \
       for [m in front_methods] sprintf("%s/front_%s.dat", datadir, m) using 1:3 \
         with linespoints lw 2 dt 2 pt 6 lc rgb method_colour(m) title m . " gradient"
  unset output
}

# Order 2 and the Laplacians: 2D random particles, the smooth field, error against cost.
# Left: gradient MSE at order 1 (solid) and order 2 (dashed) against init + apply time.
# Right: each Laplacian's RMS error over the interior against what a fresh plan costs for it
# (init + the stencil's build and one apply; order 2: init + apply). One point per n.
if (strstrt(figures, "operators") > 0) {
  if (strstrt(GPVAL_TERMINALS, "pngcairo") > 0) {
    set terminal pngcairo size 1500,650 enhanced font "sans,11" linewidth 1.5
  } else {
    set terminal png size 1500,650 enhanced
  }
  set output outdir . "/operators_vs_time.png"
  set multiplot layout 1,2 title "2D random particles, f = sin({/Symbol p}x) cos({/Symbol p}y) (" . thread_text . ")"
  set title "gradient: order 1 (solid) and order 2 (dashed)"
  set xlabel "init + apply time [s]"
  set ylabel "mean squared error of the gradient"
  set key bottom left
  if (strlen(operators_methods) > 0) {
    plot for [m in operators_methods] sprintf("%s/order2_%s.dat", datadir, m) using 1:2 \
           with linespoints lw 2 pt 7 lc rgb method_colour(m) title m . " order 1", \
         for [m in operators_methods] sprintf("%s/order2_%s.dat", datadir, m) using 3:4 \
           with linespoints lw 2 dt 2 pt 6 lc rgb method_colour(m) title m . " order 2"
  } else {
    unset key
    plot 1/0 notitle
  }
  set title "Laplacian: RMS error over the interior (2h inside the bounding box)"
  set xlabel "init + Laplacian build and apply [s]"
  set ylabel "RMS error of the Laplacian"
  set key bottom left noenhanced
  laplacian_method(s) = s[1:strstrt(s, "_") - 1]
  laplacian_dash(s) = strstrt(s, "trace") > 0 ? 2 : strstrt(s, "brookshaw") > 0 ? 3 : 1
  plot for [s in laplacians] sprintf("%s/laplacian_%s.dat", datadir, s) using 1:2 \
         with linespoints lw 2 dt laplacian_dash(s) pt 7 lc rgb method_colour(laplacian_method(s)) title s
  unset multiplot
  unset output
}
