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
  int threads = 1;  // one thread by default, so that ratios are per core
  int repeats = 0;  // 0: 5 below 10^5 particles, 3 above
  bool quick = false;
  bool plots = true;
  bool targets = false;
  bool check = false;       // compare the paper's 1D rows with Table 4 (exit status 1 if not)
  std::string plot_script;  // gnuplot script; default: the one next to the sources
};

// The accuracy/cost sweep: table on stdout, OUT/accuracy_cost.csv, PNG plots. Returns the exit
// status (1 if any configuration failed).
int run_sweep(const Options &options);

// The speed targets of doc/benchmarks.md, as a table on stdout. Returns the exit status.
int run_targets(const Options &options);

}  // namespace accuracy_cost

#endif
