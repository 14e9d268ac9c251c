// accuracy_cost: how accurate SPH, FPM and IFPM are and what they cost, measured through the
// public C API only. `accuracy_cost --help` lists the options; doc/accuracy_cost.md reads the
// results and doc/benchmarks.md the speed targets (--targets).
#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <string>

#include "options.hpp"

namespace {

using accuracy_cost::Layout;
using accuracy_cost::Options;

const char *usage_text =
    "usage: accuracy_cost [options]\n"
    "  Sweeps SPH, FPM and IFPM over dimension, particle count, layout and test function;\n"
    "  prints a table, writes OUT/accuracy_cost.csv (order 1: value and gradient),\n"
    "  OUT/accuracy_cost_operators.csv (order 2: Hessian; the Laplacians) and, with gnuplot,\n"
    "  OUT/fig3_time_vs_n.png, OUT/fig4_ifpm_mse_vs_n.png, OUT/accuracy_vs_time.png and\n"
    "  OUT/operators_vs_time.png.\n"
    "options:\n"
    "  --out DIR          output directory (default out)\n"
    "  --method M         sph, fpm or ifpm; repeat for several (default all three)\n"
    "  --dim D            1, 2 or 3; repeat for several (default all three)\n"
    "  --max-n N          largest particle count (default 1000000; 1D uses 10^k + 1 points)\n"
    "  --layout L         uniform or random; repeat for both (default both)\n"
    "  --threads T        OpenMP threads of the library, 0 = OpenMP default (default 1)\n"
    "  --repeats R        timed runs per median, after one warm-up (default: 5 below 10^5\n"
    "                     particles, 3 above; --targets: 5)\n"
    "  --operator-max-n N largest particle count of the order-2 and Laplacian cases (default\n"
    "                     10^5 in 1D and 2D, 10^4 in 3D; --quick: 10^4 in 1D, 10^3 in 2D)\n"
    "  --no-operators     order 1 value and gradient only: no order-2 or Laplacian cases\n"
    "  --quick            the short version, in about a second: the paper's 1D series and 2D\n"
    "                     random particles (smooth and quadratic fields) up to 10^4, order 2 on\n"
    "                     the latter up to 10^3; order 2 and the Laplacians on 1D uniform\n"
    "                     particles up to 10^4 + 1 (their times: one run each)\n"
    "  --no-plots         write the CSV only\n"
    "  --plot-script F    gnuplot script (default tools/plot_accuracy_cost.gp)\n"
    "  --check            compare the paper's 1D rows with its Table 4 and the Fig. 4 slope\n"
    "                     with -4, and check order 2 and the Laplacians (exact Hessian of the\n"
    "                     quadratic, order 2's gradient below order 1's, errors falling with n);\n"
    "                     exit status 1 if any differs (a comparison with no rows in this\n"
    "                     run, e.g. Table 4 without 1D, is reported as not run)\n"
    "  --targets          measure the speed targets of doc/benchmarks.md instead of the sweep\n"
    "                     (uses --threads, --repeats and --max-n)\n"
    "  --help             this text\n";

[[noreturn]] void usage_error(const std::string &message) {
  std::fprintf(stderr, "accuracy_cost: %s\n%s", message.c_str(), usage_text);
  std::exit(2);
}

// A whole decimal number in [low, high]; "1e6" is accepted for convenience.
long long parse_count(const std::string &option, const char *text, long long low, long long high) {
  errno = 0;
  char *end = nullptr;
  const double value = std::strtod(text, &end);
  if (errno != 0 || end == text || *end != '\0' ||
      value != static_cast<double>(static_cast<long long>(value)) || value < static_cast<double>(low) ||
      value > static_cast<double>(high))
    usage_error(option + " needs a whole number in [" + std::to_string(low) + ", " + std::to_string(high) +
                "], got \"" + text + "\"");
  return static_cast<long long>(value);
}

Options parse(int argc, char **argv) {
  Options options;
  bool methods_given = false, dims_given = false, layouts_given = false;
  for (int i = 1; i < argc; ++i) {
    const std::string option = argv[i];
    auto value = [&]() -> const char * {
      if (i + 1 >= argc) usage_error(option + " needs a value");
      return argv[++i];
    };
    if (option == "--help" || option == "-h") {
      std::fputs(usage_text, stdout);
      std::exit(0);
    } else if (option == "--out") {
      options.out_dir = value();
      if (options.out_dir.empty()) usage_error("--out needs a directory");
    } else if (option == "--method") {
      const std::string method = value();
      if (method != "sph" && method != "fpm" && method != "ifpm")
        usage_error("--method is sph, fpm or ifpm, got \"" + method + "\"");
      if (!methods_given) options.methods.clear();
      methods_given = true;
      if (std::find(options.methods.begin(), options.methods.end(), method) == options.methods.end())
        options.methods.push_back(method);
    } else if (option == "--dim") {
      const auto dim = static_cast<std::size_t>(parse_count(option, value(), 1, 3));
      if (!dims_given) options.dims.clear();
      dims_given = true;
      if (std::find(options.dims.begin(), options.dims.end(), dim) == options.dims.end())
        options.dims.push_back(dim);
    } else if (option == "--max-n") {
      options.max_n = static_cast<std::size_t>(parse_count(option, value(), 10, 100000000));
      options.max_n_given = true;
    } else if (option == "--operator-max-n") {
      options.operator_max_n = static_cast<std::size_t>(parse_count(option, value(), 10, 100000000));
      options.operator_max_n_given = true;
    } else if (option == "--no-operators") {
      options.operators = false;
    } else if (option == "--layout") {
      const std::string layout = value();
      if (layout != "uniform" && layout != "random")
        usage_error("--layout is uniform or random, got \"" + layout + "\"");
      if (!layouts_given) options.layouts.clear();
      layouts_given = true;
      const Layout chosen = layout == "uniform" ? Layout::uniform : Layout::random;
      if (std::find(options.layouts.begin(), options.layouts.end(), chosen) == options.layouts.end())
        options.layouts.push_back(chosen);
    } else if (option == "--threads") {
      options.threads = static_cast<int>(parse_count(option, value(), 0, 1024));
    } else if (option == "--repeats") {
      options.repeats = static_cast<int>(parse_count(option, value(), 1, 1000));
    } else if (option == "--quick") {
      options.quick = true;
    } else if (option == "--no-plots") {
      options.plots = false;
    } else if (option == "--plot-script") {
      options.plot_script = value();
    } else if (option == "--check") {
      options.check = true;
    } else if (option == "--targets") {
      options.targets = true;
    } else {
      usage_error("unknown option \"" + option + "\"");
    }
  }
  return options;
}

}  // namespace

int main(int argc, char **argv) {
  const Options options = parse(argc, argv);
  try {
    return options.targets ? accuracy_cost::run_targets(options) : accuracy_cost::run_sweep(options);
  } catch (const std::exception &error) {  // the benchmark's own failures (disk, memory)
    std::fprintf(stderr, "accuracy_cost: %s\n", error.what());
    return 1;
  }
}
