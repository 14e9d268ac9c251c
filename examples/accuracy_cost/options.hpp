// Command-line options of accuracy_cost and the two things it can run with them.
#ifndef ACCURACY_COST_OPTIONS_HPP
#define ACCURACY_COST_OPTIONS_HPP

#include <cstddef>
#include <string>
#include <vector>

#include "common.hpp"

namespace accuracy_cost {

struct Options {
  std::string out_dir = "out";
  std::vector<std::string> methods = {"sph", "fpm", "ifpm"};
  std::vector<std::size_t> dims = {1, 2, 3};
  std::vector<Layout> layouts = {Layout::uniform, Layout::random};
  std::size_t max_n = 1000000;  // the 1D series of 10^k + 1 points count as 10^k
  bool max_n_given = false;
  // Order 2 (fpm, ifpm) and the Laplacians run on the unit-box sets up to this size (1D: 10^k + 1
  // counts as 10^k). Without --operator-max-n: 10^5 in 1D and 2D, 10^4 in 3D, where the positive
  // stencil costs some 3.5 ms a row (37 s for FPM's on 10^4 grid points) and 10^5 would add half
  // an hour to the sweep; --quick: see plan_configurations().
  std::size_t operator_max_n = 100000;
  bool operator_max_n_given = false;
  bool operators = true;  // --no-operators: order 1 value and gradient only
  int threads = 1;        // one thread by default, so that ratios are per core
  int repeats = 0;        // 0: 5 below 10^5 particles, 3 above
  bool quick = false;
  bool plots = true;
  bool targets = false;
  bool check = false;       // compare with Table 4 and check order 2 (exit status 1 if any differs)
  std::string plot_script;  // gnuplot script; default: the one next to the sources
};

// The accuracy/cost sweep: tables on stdout, OUT/accuracy_cost.csv (order 1, value and
// gradient), OUT/accuracy_cost_operators.csv (order 2 and the Laplacians), PNG plots. Returns the
// exit status (1 if any configuration failed or a --check differed).
int run_sweep(const Options &options);

// The speed targets of doc/benchmarks.md, as a table on stdout. Returns the exit status.
int run_targets(const Options &options);

}  // namespace accuracy_cost

#endif
