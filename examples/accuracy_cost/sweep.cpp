// The accuracy/cost sweep: every method on every layout, size and test function, with the
// error of value and gradient against the exact ones and the time and memory it cost; on the
// unit-box sets up to --operator-max-n also order 2 (FPM, IFPM: value, gradient, Hessian) and
// each method's Laplacian at each order, against the exact Hessian and Laplacian.
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cfloat>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <new>
#include <optional>
#include <string>
#include <tuple>
#include <vector>

#include "options.hpp"

extern char **environ;

namespace accuracy_cost {
namespace {

// paper_1d: the paper's Table 4 / Fig. 3-4 setting on [0,100]; unit_box: [0,1]^dim.
enum class Series { paper_1d, unit_box };
const char *series_name(Series series) { return series == Series::paper_1d ? "paper_1d" : "unit_box"; }

// One particle set; every selected method runs on it.
struct Configuration {
  Series series;
  std::size_t dim;
  std::size_t size;  // particle count asked for (a uniform grid rounds it to m^dim)
  Layout layout;
  std::vector<const TestFunction *> functions;
  bool order2 = false;      // also order 2 (fpm, ifpm), with its Hessian and the Hessian's trace
  bool laplacians = false;  // also each method's Laplacian at order 1
};

// One line of the table and the CSV: one method on one particle set and one test function.
struct Row {
  Series series = Series::unit_box;
  std::size_t dim = 0, n = 0;
  Layout layout = Layout::uniform;
  std::string method, function;
  double h = 0;
  int threads = 0, runs = 0;  // timed runs per median
  Errors errors;
  double init_seconds = 0, apply_seconds = 0, plan_bytes = 0, maxrss_bytes = 0;
  std::size_t flagged = 0;
  double total_seconds() const { return init_seconds + apply_seconds; }
};

// What an operator row measures: order 2's Hessian (with its value and gradient), or a Laplacian
// (ifpm_approx_apply_laplacian()) of the method's default kind at order 1 or 2.
enum class Operator { hessian, laplacian_trace, laplacian_positive, laplacian_brookshaw };
const char *operator_name(Operator op) {
  switch (op) {
    case Operator::hessian: return "hessian";
    case Operator::laplacian_trace: return "laplacian_trace";
    case Operator::laplacian_positive: return "laplacian_positive";
    case Operator::laplacian_brookshaw: return "laplacian_brookshaw";
  }
  return "?";
}
// IFPM_LAPLACIAN_AUTO's choice: Brookshaw for SPH, the positive stencil for FPM and IFPM, the
// Hessian's trace at order 2. Brookshaw's form and the positive stencil over the kernel's
// neighbours depend on the kernel alone, so SPH's and FPM's plans cover both.
Operator order1_laplacian(const std::string &method) {
  return method == "sph" ? Operator::laplacian_brookshaw : Operator::laplacian_positive;
}
// The order in h of the operator's truncation error on a smooth field, where it is consistent:
// the positive stencil is exact for quadratics (error O(h) from the cubic terms, O(h^2) where the
// cubic moments vanish too), order 2's Hessian and its trace are O(h). Brookshaw's form has no
// order on these sets: with h a fixed multiple of the spacing its discrete moments stay off the
// continuous ones by a fixed amount (doc/methods.md).
int operator_order(Operator op) {
  return op == Operator::laplacian_brookshaw ? 0 : 1;
}

// One line of the operator table and CSV: one method, one operator, one particle set and field.
struct OperatorRow {
  Series series = Series::unit_box;
  std::size_t dim = 0, n = 0;
  Layout layout = Layout::uniform;
  std::string method, function;
  Operator op = Operator::hessian;
  int order = 1;
  double h = 0;
  int threads = 0, runs = 0;
  Errors errors;  // the order-2 plan's value and gradient (hessian rows only)
  OperatorErrors operator_errors;
  // The largest exact output (Frobenius norm of the Hessian, |Laplacian|), and what rounding alone
  // may cost an exact operator: weights of order 1/spacing^2 acting on values up to max|f|,
  // 100 eps max|f| / spacing^2.
  double exact_scale = 0, rounding = 0;
  double init_seconds = 0;      // the plan's init (order 1 or 2)
  double apply_seconds = 0;     // the plan's value + gradient apply
  double operator_seconds = 0;  // apply_hessian() or apply_laplacian(), median
  double build_seconds = 0;     // the first apply_laplacian(): stencil built, then applied (order 1)
  double plan_bytes = 0;
  std::size_t flagged = 0, inconsistent = 0;  // IFPM_FLAG_LAPLACIAN_INCONSISTENT rows
  std::optional<Row> order1;                  // the same method's order-1 row on the same set and field
  bool is_laplacian() const { return op != Operator::hessian; }
  // What a user pays for the operator on a fresh plan: init, the Laplacian's build, one apply.
  double cost_seconds() const {
    return init_seconds + (op == Operator::laplacian_positive || op == Operator::laplacian_brookshaw
                               ? build_seconds
                               : operator_seconds + (op == Operator::hessian ? apply_seconds : 0.0));
  }
};

bool contains(const std::vector<std::size_t> &list, std::size_t value) {
  for (std::size_t item : list)
    if (item == value) return true;
  return false;
}
bool contains(const std::vector<Layout> &list, Layout value) {
  for (Layout item : list)
    if (item == value) return true;
  return false;
}

// Powers of ten from 10^first_exponent up to max_n; the 1D series add one point (the paper's
// 11, 101, 1001, 10001, ...: dx = L/10^k) and count as 10^k against max_n.
std::vector<std::size_t> sizes(std::size_t dim, std::size_t max_n) {
  const int first_exponent = dim == 1 ? 1 : static_cast<int>(dim);
  std::vector<std::size_t> list;
  for (std::size_t decade = 1, k = 0; decade <= max_n; decade *= 10, ++k) {
    if (static_cast<int>(k) < first_exponent) continue;
    list.push_back(dim == 1 ? decade + 1 : decade);
    if (decade > max_n / 10) break;
  }
  return list;
}

std::vector<const TestFunction *> pick(const std::vector<TestFunction> &all,
                                       const std::vector<std::string> &ids) {
  std::vector<const TestFunction *> chosen;
  for (const TestFunction &function : all)
    for (const std::string &id : ids)
      if (id == function.id) chosen.push_back(&function);
  return chosen;
}

std::vector<const TestFunction *> every(const std::vector<TestFunction> &all) {
  std::vector<const TestFunction *> chosen;
  for (const TestFunction &function : all) chosen.push_back(&function);
  return chosen;
}

// --quick keeps what the figures need at small sizes: the paper's 1D series (f = x for time,
// x^2 for the MSE) and 2D random particles with the smooth field (and the quadratic, whose
// Hessian order 2 must reproduce), order 2 on the latter up to 10^3; and for the Laplacians,
// whose positive stencil costs some 200 plans' inits on 10^3 random 2D particles, a 1D uniform
// unit-box series (quadratic and smooth) up to 10^4 + 1 with order 2 and every Laplacian.
std::vector<Configuration> plan_configurations(const Options &options) {
  const std::size_t max_n = options.quick && !options.max_n_given ? 10000 : options.max_n;
  auto operator_max_n = [&](std::size_t dim) -> std::size_t {
    if (options.operator_max_n_given) return options.operator_max_n;
    if (options.quick) return dim == 1 ? max_n : 1000;
    return dim == 3 ? std::min<std::size_t>(options.operator_max_n, 10000) : options.operator_max_n;
  };
  std::vector<Configuration> configurations;
  if (contains(options.dims, 1) && contains(options.layouts, Layout::uniform)) {
    const auto functions = options.quick ? pick(paper_functions(), {"x", "x2"}) : every(paper_functions());
    for (std::size_t size : sizes(1, max_n))
      configurations.push_back({Series::paper_1d, 1, size, Layout::uniform, functions});
  }
  for (std::size_t dim : options.dims) {
    for (std::size_t size : sizes(dim, max_n))
      for (Layout layout : options.layouts) {
        // quick: 2D random, and 1D uniform for the Laplacians
        const bool quick_2d = dim == 2 && layout == Layout::random;
        const bool quick_1d = dim == 1 && layout == Layout::uniform && options.operators;
        if (options.quick && !quick_2d && !quick_1d) continue;
        const auto functions =
            options.quick ? pick(unit_box_functions(), {"quadratic", "smooth"}) : every(unit_box_functions());
        const bool operators = options.operators && (dim == 1 ? size - 1 : size) <= operator_max_n(dim);
        configurations.push_back({Series::unit_box, dim, size, layout, functions, operators,
                                  operators && (!options.quick || quick_1d)});
      }
  }
  return configurations;
}

// One line per configuration on stderr, or a counter rewritten in place when it is a terminal.
class Progress {
 public:
  explicit Progress(std::size_t total) : total_(total), tty_(isatty(STDERR_FILENO) != 0) {}
  void start(const std::string &label) {
    ++done_;
    label_ = label;
    started_ = Clock::now();
    show();
  }
  void finish() {
    if (tty_) return;
    const double elapsed = std::chrono::duration<double>(Clock::now() - started_).count();
    std::fprintf(stderr, "[%zu/%zu] %s: %.2f s\n", done_, total_, label_.c_str(), elapsed);
  }
  // Other output is about to be written: take the counter off the line first.
  void hide() const {
    if (tty_) std::fputs("\r\033[K", stderr);
  }
  void show() const {
    if (tty_) std::fprintf(stderr, "\r\033[K[%zu/%zu] %s", done_, total_, label_.c_str());
  }
  void close() const {
    hide();
    std::fflush(stderr);
  }

 private:
  std::size_t total_, done_ = 0;
  bool tty_;
  std::string label_;
  Clock::time_point started_;
};

const char *csv_header =
    "series,dim,layout,n,method,function,h,threads,runs,mse_value,max_err_value,mse_grad,"
    "max_err_grad,init_s,apply_s,total_s,ns_per_particle,plan_bytes,maxrss_bytes,flagged";

void write_csv_row(std::FILE *csv, const Row &row) {
  std::fprintf(csv, "%s,%zu,%s,%zu,%s,%s,%.6e,%d,%d,%.6e,%.6e,%.6e,%.6e,%.6e,%.6e,%.6e,%.1f,%.0f,%.0f,%zu\n",
               series_name(row.series), row.dim, layout_name(row.layout), row.n, row.method.c_str(),
               row.function.c_str(), row.h, row.threads, row.runs, row.errors.mse_value, row.errors.max_value,
               row.errors.mse_grad, row.errors.max_grad, row.init_seconds, row.apply_seconds,
               row.total_seconds(), row.total_seconds() / static_cast<double>(row.n) * 1e9, row.plan_bytes,
               row.maxrss_bytes, row.flagged);
  std::fflush(csv);
}

void print_table_header() {
  std::printf("%-8s %3s %-7s %8s %-4s %-9s %10s %10s %10s %10s %9s %9s %8s %8s %7s\n", "series", "dim",
              "layout", "n", "meth", "function", "mse_value", "max_value", "mse_grad", "max_grad", "init_ms",
              "apply_ms", "ns/part", "plan_MB", "flagged");
}

void print_table_row(const Row &row) {
  std::printf("%-8s %3zu %-7s %8zu %-4s %-9s %10.3e %10.3e %10.3e %10.3e %9.3f %9.3f %8.1f %8.1f %7zu\n",
              row.series == Series::paper_1d ? "paper1d" : "unitbox", row.dim, layout_name(row.layout), row.n,
              row.method.c_str(), row.function.c_str(), row.errors.mse_value, row.errors.max_value,
              row.errors.mse_grad, row.errors.max_grad, row.init_seconds * 1e3, row.apply_seconds * 1e3,
              row.total_seconds() / static_cast<double>(row.n) * 1e9, row.plan_bytes / 1e6, row.flagged);
  std::fflush(stdout);
}

// The second CSV: order 2 and the Laplacians. A file of its own, so that accuracy_cost.csv keeps
// one row per set, method and field (its readers key on that) and these rows need no empty
// order-1 columns. The fields an operator does not have (value and gradient of a Laplacian row,
// ratios to order 1 of an order-1 row) are left empty.
const char *operator_csv_header =
    "series,dim,layout,n,method,function,h,threads,runs,order,operator,mse_value,max_err_value,mse_grad,"
    "max_err_grad,rms_err_interior,max_err_interior,rms_err,max_err,interior,init_s,apply_s,operator_s,"
    "build_s,plan_bytes,flagged,inconsistent,init_ratio_order1,apply_ratio_order1,mse_grad_ratio_order1";

// The ratio of two measurements, as a CSV field ("" when the reference is missing or zero).
std::string csv_ratio(double value, double reference) {
  if (!(reference > 0)) return "";
  char text[32];
  std::snprintf(text, sizeof text, "%.6e", value / reference);
  return text;
}

void write_operator_csv_row(std::FILE *csv, const OperatorRow &row) {
  std::fprintf(csv, "%s,%zu,%s,%zu,%s,%s,%.6e,%d,%d,%d,%s,", series_name(row.series), row.dim,
               layout_name(row.layout), row.n, row.method.c_str(), row.function.c_str(), row.h, row.threads,
               row.runs, row.order, operator_name(row.op));
  if (row.is_laplacian())
    std::fputs(",,,,", csv);
  else
    std::fprintf(csv, "%.6e,%.6e,%.6e,%.6e,", row.errors.mse_value, row.errors.max_value, row.errors.mse_grad,
                 row.errors.max_grad);
  const OperatorErrors &e = row.operator_errors;
  std::fprintf(csv, "%.6e,%.6e,%.6e,%.6e,%zu,%.6e,%.6e,%.6e,%.6e,%.0f,%zu,%zu,", e.rms_interior,
               e.max_interior, e.rms, e.max, e.interior, row.init_seconds, row.apply_seconds,
               row.operator_seconds, row.build_seconds, row.plan_bytes, row.flagged, row.inconsistent);
  // init and apply against order 1's: order 2's plan against order 1's, a Laplacian's apply
  // against the order-1 value + gradient apply.
  const Row *o1 = row.order1 ? &*row.order1 : nullptr;
  if (o1 && row.order == 2)
    std::fprintf(csv, "%s,", csv_ratio(row.init_seconds, o1->init_seconds).c_str());
  else
    std::fputs(",", csv);
  if (o1)
    std::fprintf(
        csv, "%s,",
        csv_ratio(row.is_laplacian() ? row.operator_seconds : row.apply_seconds, o1->apply_seconds).c_str());
  else
    std::fputs(",", csv);
  std::fprintf(csv, "%s\n",
               o1 && !row.is_laplacian() ? csv_ratio(row.errors.mse_grad, o1->errors.mse_grad).c_str() : "");
  std::fflush(csv);
}

void print_operator_table_header() {
  std::printf(
      "\nOrder 2 and the Laplacians (errors: RMS and largest over the interior, 2h inside the bounding box, "
      "and over all particles)\n");
  std::printf("%-8s %3s %-7s %8s %-4s %-9s %2s %-19s %10s %10s %10s %10s %9s %9s %9s %9s %8s %7s %6s\n",
              "series", "dim", "layout", "n", "meth", "function", "or", "operator", "rms_int", "max_int",
              "rms", "max", "init_ms", "apply_ms", "oper_ms", "build_ms", "plan_MB", "flagged", "incons");
}

void print_operator_table_row(const OperatorRow &row) {
  const OperatorErrors &e = row.operator_errors;
  std::printf(
      "%-8s %3zu %-7s %8zu %-4s %-9s %2d %-19s %10.3e %10.3e %10.3e %10.3e %9.3f %9.3f %9.3f %9.3f %8.1f "
      "%7zu %6zu\n",
      row.series == Series::paper_1d ? "paper1d" : "unitbox", row.dim, layout_name(row.layout), row.n,
      row.method.c_str(), row.function.c_str(), row.order, operator_name(row.op), e.rms_interior,
      e.max_interior, e.rms, e.max, row.init_seconds * 1e3, row.apply_seconds * 1e3,
      row.operator_seconds * 1e3, row.build_seconds * 1e3, row.plan_bytes / 1e6, row.flagged,
      row.inconsistent);
}

std::string configuration_label(const Configuration &configuration, const ParticleSetup &setup,
                                const std::string &method) {
  char label[160];
  std::snprintf(label, sizeof label, "%s %zuD %s n=%zu %s", series_name(configuration.series),
                configuration.dim, layout_name(configuration.layout), setup.n, method.c_str());
  return label;
}

// Where the rows go: both CSVs and both lists.
struct Output {
  std::FILE *csv, *operator_csv;
  std::vector<Row> &rows;
  std::vector<OperatorRow> &operator_rows;
};

// The exact fields and second derivatives of one particle set, and its interior.
struct ExactData {
  std::vector<Field> fields;
  std::vector<SecondDerivatives> second;  // with order 2 or the Laplacians only
  std::vector<char> interior;
  std::vector<double> rounding;  // per field: 100 eps max|f| / spacing^2
};

OperatorRow operator_row(const Row &order1, Operator op, int order, Repeats repeats) {
  OperatorRow row;
  row.series = order1.series;
  row.dim = order1.dim;
  row.n = order1.n;
  row.layout = order1.layout;
  row.method = order1.method;
  row.function = order1.function;
  row.h = order1.h;
  row.threads = order1.threads;
  row.runs = repeats.runs;
  row.op = op;
  row.order = order;
  row.order1 = order1;
  return row;
}

void emit(Output &out, const OperatorRow &row) {
  out.operator_rows.push_back(row);
  write_operator_csv_row(out.operator_csv, row);
}

// The Laplacian of `plan` on every field: the first call (which builds an order-1 plan's stencil)
// timed alone, then the median of the applies. `order1_rows` are the method's order-1 rows of
// the fields, in the same order.
void measure_laplacian(const ifpm_approx &plan, Operator op, int order, const ExactData &exact,
                       const std::vector<Row> &order1_rows, double init_seconds, double apply_seconds,
                       double bytes, Repeats repeats, Output &out) {
  const std::size_t n = exact.interior.size();
  std::vector<double> lap(n);
  int status = IFPM_SUCCESS;
  const double first_call = seconds(
      [&] { status = ifpm_approx_apply_laplacian(&plan, exact.fields[0].values.data(), lap.data()); });
  check(status, "ifpm_approx_apply_laplacian");
  std::vector<unsigned> flags(n);
  check(ifpm_approx_laplacian_diagnostics(&plan, nullptr, flags.data()), "ifpm_approx_laplacian_diagnostics");
  std::size_t inconsistent = 0;
  for (unsigned flag : flags)
    if (flag & IFPM_FLAG_LAPLACIAN_INCONSISTENT) ++inconsistent;
  for (std::size_t f = 0; f < exact.fields.size(); ++f) {
    OperatorRow row = operator_row(order1_rows[f], op, order, repeats);
    row.init_seconds = init_seconds;
    row.apply_seconds = apply_seconds;
    row.build_seconds = order == 1 ? first_call : 0.0;
    row.operator_seconds = time_operation(
        [&] { return ifpm_approx_apply_laplacian(&plan, exact.fields[f].values.data(), lap.data()); },
        "ifpm_approx_apply_laplacian", repeats);
    row.operator_errors = compare_laplacians(lap, exact.second[f].laplacians, exact.interior);
    for (double value : exact.second[f].laplacians)
      row.exact_scale = std::max(row.exact_scale, std::fabs(value));
    row.rounding = exact.rounding[f];
    row.plan_bytes = bytes;
    row.flagged = ifpm_approx_count_flagged(&plan);
    row.inconsistent = inconsistent;
    emit(out, row);
  }
}

// Order 2 of `method` (fpm, ifpm) on every field: value, gradient and Hessian against the exact
// ones, and the Hessian's trace as the Laplacian.
void measure_order2(const std::string &method, const ParticleSetup &setup, const ifpm_particles &particles,
                    const ExactData &exact, const std::vector<Row> &order1_rows, int threads, Repeats repeats,
                    Output &out) {
  TimedPlan plan = time_init(method, setup, particles, threads, repeats, {2, IFPM_LAPLACIAN_AUTO});
  Field approximation{std::vector<double>(setup.n), std::vector<double>(setup.n * setup.dim)};
  std::vector<double> hess(setup.n * hessian_components(setup.dim));
  const double bytes = plan_bytes(*plan.approx, setup.dim, 2);
  double apply_seconds = 0;
  for (std::size_t f = 0; f < exact.fields.size(); ++f) {
    OperatorRow row = operator_row(order1_rows[f], Operator::hessian, 2, repeats);
    row.init_seconds = plan.init_seconds;
    row.apply_seconds = time_apply(*plan.approx, exact.fields[f].values, approximation, repeats);
    row.errors = compare(approximation, exact.fields[f], setup.dim);
    row.operator_seconds = time_operation(
        [&] {
          return ifpm_approx_apply_hessian(plan.approx.get(), exact.fields[f].values.data(), hess.data());
        },
        "ifpm_approx_apply_hessian", repeats);
    row.operator_errors = compare_hessians(hess, exact.second[f].hessians, setup.dim, exact.interior);
    row.exact_scale = largest_hessian_norm(exact.second[f].hessians, setup.dim);
    row.rounding = exact.rounding[f];
    row.plan_bytes = bytes;
    row.flagged = ifpm_approx_count_flagged(plan.approx.get());
    if (f == 0) apply_seconds = row.apply_seconds;
    emit(out, row);
  }
  measure_laplacian(*plan.approx, Operator::laplacian_trace, 2, exact, order1_rows, plan.init_seconds,
                    apply_seconds, bytes, repeats, out);
}

// Runs every method on one particle set; appends the rows; returns the number of failures.
int run_configuration(const Configuration &configuration, const Options &options, Progress &progress,
                      Output &out) {
  const ParticleSetup setup =
      configuration.series == Series::paper_1d
          ? make_paper_1d_set(configuration.size)
          : make_unit_box_set(configuration.dim, configuration.size, configuration.layout);
  const Repeats repeats = repeats_for(setup.n, options.repeats);
  // --quick checks the operators' errors; one timed run each is enough for its table.
  const Repeats operator_repeats = options.quick && options.repeats == 0 ? Repeats{0, 1} : repeats;
  const bool with_operators = configuration.order2 || configuration.laplacians;
  int failures = 0;
  ParticlesPtr particles(nullptr, ifpm_particles_free);
  ExactData exact;
  for (const std::string &method : options.methods) {
    const std::string label = configuration_label(configuration, setup, method);
    progress.start(label);
    try {
      if (!particles) {
        particles = make_particles(setup);
        for (const TestFunction *function : configuration.functions) {
          exact.fields.push_back(sample(*function, setup));
          if (!with_operators) continue;
          exact.second.push_back(sample_second_derivatives(*function, setup));
          double largest = 0;
          for (double value : exact.fields.back().values) largest = std::max(largest, std::fabs(value));
          exact.rounding.push_back(100.0 * DBL_EPSILON * largest / (setup.spacing * setup.spacing));
        }
        if (with_operators) exact.interior = interior_mask(setup);
      }
      std::vector<Row> order1_rows;
      {
        TimedPlan plan = time_init(method, setup, *particles, options.threads, repeats);
        Field approximation{std::vector<double>(setup.n), std::vector<double>(setup.n * setup.dim)};
        for (std::size_t f = 0; f < configuration.functions.size(); ++f) {
          Row row;
          row.series = configuration.series;
          row.dim = setup.dim;
          row.n = setup.n;
          row.layout = setup.layout;
          row.method = method;
          row.function = configuration.functions[f]->id;
          row.h = setup.h;
          row.threads = options.threads;
          row.runs = repeats.runs;
          row.init_seconds = plan.init_seconds;
          row.apply_seconds = time_apply(*plan.approx, exact.fields[f].values, approximation, repeats);
          row.errors = compare(approximation, exact.fields[f], setup.dim);
          row.plan_bytes = plan_bytes(*plan.approx, setup.dim);
          row.maxrss_bytes = peak_rss_bytes();
          row.flagged = ifpm_approx_count_flagged(plan.approx.get());
          out.rows.push_back(row);
          order1_rows.push_back(row);
          write_csv_row(out.csv, row);
          progress.hide();
          print_table_row(row);
          progress.show();
        }
        if (configuration.laplacians)
          measure_laplacian(*plan.approx, order1_laplacian(method), 1, exact, order1_rows, plan.init_seconds,
                            order1_rows[0].apply_seconds, order1_rows[0].plan_bytes, operator_repeats, out);
      }  // the order-1 plan is freed before order 2's is built
      if (configuration.order2 && method != "sph")
        measure_order2(method, setup, *particles, exact, order1_rows, options.threads, operator_repeats, out);
    } catch (const IfpmError &error) {
      progress.hide();
      std::fprintf(stderr, "accuracy_cost: %s: %s\n", label.c_str(), error.what());
      ++failures;
    } catch (const std::bad_alloc &) {
      progress.hide();
      std::fprintf(stderr, "accuracy_cost: %s: out of memory in the benchmark itself\n", label.c_str());
      ++failures;
    }
    progress.finish();
  }
  return failures;
}

// Least-squares line through (log10 n, log10 mse).
struct LogLogFit {
  double slope = 0, intercept = 0;
  bool valid = false;
};
LogLogFit fit_log_log(const std::vector<std::pair<double, double>> &points) {
  LogLogFit fit;
  if (points.size() < 2) return fit;
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (const auto &[n, mse] : points) {
    const double x = std::log10(n), y = std::log10(mse);
    sx += x;
    sy += y;
    sxx += x * x;
    sxy += x * y;
  }
  const double count = static_cast<double>(points.size());
  const double denominator = count * sxx - sx * sx;
  if (!(denominator > 0)) return fit;
  fit.slope = (count * sxy - sx * sy) / denominator;
  fit.intercept = (sy - fit.slope * sx) / count;
  fit.valid = std::isfinite(fit.slope) && std::isfinite(fit.intercept);
  return fit;
}

bool is_fig3_row(const Row &row) { return row.series == Series::paper_1d && row.function == "x"; }
bool is_fig4_row(const Row &row) {
  return row.series == Series::paper_1d && row.method == "ifpm" && row.function == "x2" &&
         row.errors.mse_value > 0;
}
bool is_front_row(const Row &row) {
  return row.series == Series::unit_box && row.dim == 2 && row.layout == Layout::random &&
         row.function == "smooth";
}

void print_summaries(const std::vector<Row> &rows, const Options &options, const LogLogFit &fig4) {
  std::map<std::size_t, std::map<std::string, double>> fig3;
  for (const Row &row : rows)
    if (is_fig3_row(row)) fig3[row.n][row.method] = row.total_seconds();
  if (!fig3.empty()) {
    std::printf("\nFig. 3 re-measured: 1D, f = x on [0,100], init + apply [ms], %d thread(s)\n",
                options.threads);
    std::printf("%9s", "n");
    for (const std::string &method : options.methods) std::printf(" %10s", method.c_str());
    std::printf("\n");
    for (const auto &[n, times] : fig3) {
      std::printf("%9zu", n);
      for (const std::string &method : options.methods) {
        const auto found = times.find(method);
        if (found == times.end())
          std::printf(" %10s", "-");
        else
          std::printf(" %10.4f", found->second * 1e3);
      }
      std::printf("\n");
    }
  }
  if (fig4.valid)
    std::printf(
        "\nFig. 4 re-measured: IFPM, f = x^2 on [0,100]: MSE ~ n^%.3f (least squares in log-log; "
        "the paper: n^-4)\n",
        fig4.slope);
}

// The paper's Table 4 as the paper_1d settings reproduce it, to the printed
// digits: the tolerance is half a unit of the last printed digit.
struct PrintedMse {
  std::size_t n;
  const char *method, *function;
  double mse, half_unit;
};
const PrintedMse table4[] = {
    {11, "sph", "one", 0.0089, 0.00005},
    {11, "sph", "x", 54.6845, 0.00005},
    {11, "sph", "x2", 6.3848e5, 5.0},
    {11, "fpm", "x2", 1.8257e3, 0.05},
    {11, "ifpm", "x2", 1.5455e4, 0.5},
    {10001, "sph", "one", 1.3038e-5, 5e-10},
    {10001, "sph", "x", 0.0598, 0.00005},
    {10001, "sph", "x2", 554.8744, 0.00005},
    {10001, "fpm", "x2", 2.2677e-9, 5e-14},
    // The paper prints 1.0068e-8; these settings give 1.0006e-8: interior error dx^2, the two
    // end particles -2 dx^2, so MSE = dx^4 (n + 6)/n.
    {10001, "ifpm", "x2", 1.0006e-8, 5e-13},
};

// The tally of --check: comparisons made, those that differ, and the comparisons that had no
// rows in this run (a --dim, --method, --max-n or --quick selection without them), which are
// reported as not run and do not fail.
struct CheckTally {
  int compared = 0, failed = 0, not_run = 0;
  const char *verdict(bool agrees) {
    ++compared;
    if (!agrees) ++failed;
    return agrees ? "ok" : "DIFFERS";
  }
  void report_not_run(const char *what, const char *why) {
    ++not_run;
    std::printf("check: %s: not run (%s)\n", what, why);
  }
};

// --check: the paper's 1D rows against Table 4, FPM and IFPM exact for 1 and x up to rounding
// (MSE <= 1e-24, as the paper's ~1e-28 entries are noise), and the Fig. 4 slope within 0.15 of -4.
void check_against_paper(const std::vector<Row> &rows, const LogLogFit &fig4, CheckTally &tally) {
  std::printf("\n");
  std::size_t table4_found = 0;
  for (const PrintedMse &expected : table4)
    for (const Row &row : rows)
      if (row.series == Series::paper_1d && row.n == expected.n && row.method == expected.method &&
          row.function == expected.function) {
        ++table4_found;
        std::printf("check: n = %zu, %s, f = %s: MSE %.6g, Table 4 %.6g: %s\n", row.n, row.method.c_str(),
                    row.function.c_str(), row.errors.mse_value, expected.mse,
                    tally.verdict(std::fabs(row.errors.mse_value - expected.mse) <= expected.half_unit));
      }
  const std::size_t table4_size = std::size(table4);
  if (table4_found == 0) {
    tally.report_not_run("Table 4", "the paper's 1D series is not in this run");
  } else if (table4_found < table4_size) {
    // Each entry has one row at most: the rest are sizes, methods or functions left out.
    char what[64];
    std::snprintf(what, sizeof what, "Table 4, %zu of its %zu entries", table4_size - table4_found,
                  table4_size);
    tally.report_not_run(what, "their n, method or f is not in this run");
  }
  int exact_found = 0;
  for (const Row &row : rows)
    if (row.series == Series::paper_1d && row.n <= 10001 && row.method != "sph" &&
        (row.function == "one" || row.function == "x")) {
      ++exact_found;
      std::printf("check: n = %zu, %s, f = %s: MSE %.3g, rounding noise (<= 1e-24): %s\n", row.n,
                  row.method.c_str(), row.function.c_str(), row.errors.mse_value,
                  tally.verdict(row.errors.mse_value <= 1e-24));
    }
  if (exact_found == 0)
    tally.report_not_run("FPM and IFPM exact for 1 and x", "no FPM or IFPM row of the paper's 1D series");
  // The slope needs two sizes. Rows whose MSE is not positive are left out of the fit
  // (is_fig4_row): with two or more sizes present, a fit that cannot be made differs.
  int fig4_sizes = 0;
  for (const Row &row : rows)
    if (row.series == Series::paper_1d && row.method == "ifpm" && row.function == "x2") ++fig4_sizes;
  if (fig4_sizes >= 2)
    std::printf("check: Fig. 4 slope %.3f, the paper's -4 within 0.15: %s\n", fig4.slope,
                tally.verdict(fig4.valid && std::fabs(fig4.slope + 4.0) <= 0.15));
  else
    tally.report_not_run("Fig. 4 slope", "fewer than two sizes of IFPM on x^2 in the paper's 1D series");
}

// A series of operator rows: one method and operator on one kind of particle set and field, n varying.
struct SeriesKey {
  std::size_t dim;
  Layout layout;
  std::string method;
  Operator op;
  bool operator<(const SeriesKey &other) const {
    return std::tie(dim, layout, method, op) < std::tie(other.dim, other.layout, other.method, other.op);
  }
};
// The rows of the smooth field by series, in increasing n (the order they were run in).
std::map<SeriesKey, std::vector<const OperatorRow *>> smooth_series(const std::vector<OperatorRow> &rows) {
  std::map<SeriesKey, std::vector<const OperatorRow *>> series;
  for (const OperatorRow &row : rows)
    if (row.series == Series::unit_box && row.function == "smooth")
      series[{row.dim, row.layout, row.method, row.op}].push_back(&row);
  return series;
}
// Least-squares slope of log RMS interior error against log n (points with an error > 0).
LogLogFit interior_slope(const std::vector<const OperatorRow *> &rows) {
  std::vector<std::pair<double, double>> points;
  for (const OperatorRow *row : rows)
    if (row->operator_errors.interior > 0 && row->operator_errors.rms_interior > 0)
      points.emplace_back(static_cast<double>(row->n), row->operator_errors.rms_interior);
  return fit_log_log(points);
}

// --check on order 2 and the Laplacians:
// - order 2 reproduces the Hessian and its trace of every quadratic (the unit box's quadratic,
//   the paper's x^2) at every particle, boundary included, to 1e-9 relative, plus the rounding
//   of weights of order 1/spacing^2 (OperatorRow::rounding);
// - on the smooth field and random particles order 2's gradient MSE is below order 1's at the
//   largest n of a series (on grids the symmetric stencils make order 1's gradient second order
//   already: order 2 changes it little there, either way);
// - each consistent Laplacian's interior RMS error on the smooth field falls with n at least at
//   half the rate of its order p in h (slope <= -p / (2 dim) in log-log against n: the smallest
//   sizes are not yet asymptotic; a series needs two sizes with interior particles). Brookshaw's
//   form has no order here (operator_order()): its errors are printed, not asserted.
// Each of the three that has no rows in this run is reported as not run.
void check_operators(const std::vector<OperatorRow> &rows, CheckTally &tally) {
  int exact_found = 0, gradient_found = 0, slope_found = 0;
  for (const OperatorRow &row : rows) {
    if (row.order != 2 || (row.function != "quadratic" && row.function != "x2")) continue;
    ++exact_found;
    const double tolerance = 1e-9 * row.exact_scale + row.rounding;
    std::printf(
        "check: %s %zuD %s n = %zu, %s order 2, f = %s: %s largest error %.3g (exact %.3g), "
        "exact within %.3g: %s\n",
        series_name(row.series), row.dim, layout_name(row.layout), row.n, row.method.c_str(),
        row.function.c_str(), operator_name(row.op), row.operator_errors.max, row.exact_scale, tolerance,
        tally.verdict(row.operator_errors.max <= tolerance));
  }
  for (const auto &[key, series] : smooth_series(rows)) {
    if (key.op == Operator::hessian) {
      const OperatorRow &largest = *series.back();
      if (!largest.order1 || key.layout != Layout::random) continue;
      ++gradient_found;
      std::printf("check: %zuD %s n = %zu, %s, smooth: gradient MSE order 2 %.3g, order 1 %.3g, lower: %s\n",
                  key.dim, layout_name(key.layout), largest.n, key.method.c_str(), largest.errors.mse_grad,
                  largest.order1->errors.mse_grad,
                  tally.verdict(largest.errors.mse_grad < largest.order1->errors.mse_grad));
      continue;
    }
    // A slope needs two sizes with interior particles; with those present, an error that is not
    // positive and finite leaves no fit and differs.
    const auto sizes_with_interior = std::count_if(series.begin(), series.end(), [](const OperatorRow *row) {
      return row->operator_errors.interior > 0;
    });
    if (sizes_with_interior < 2) continue;
    const LogLogFit fit = interior_slope(series);
    const int order = operator_order(key.op);
    const double bound = -static_cast<double>(order) / (2.0 * static_cast<double>(key.dim));
    if (order == 0) {
      if (!fit.valid) continue;
      std::printf(
          "check: %zuD %s, %s %s, smooth: interior RMS error ~ n^%.2f (no order with h a fixed "
          "multiple of the spacing: not asserted)\n",
          key.dim, layout_name(key.layout), key.method.c_str(), operator_name(key.op), fit.slope);
      continue;
    }
    ++slope_found;
    std::printf(
        "check: %zuD %s, %s %s, smooth: interior RMS error ~ n^%.2f over n = %zu..%zu, order %d "
        "(at most n^%.2f): %s\n",
        key.dim, layout_name(key.layout), key.method.c_str(), operator_name(key.op), fit.slope,
        series.front()->n, series.back()->n, order, bound, tally.verdict(fit.valid && fit.slope <= bound));
  }
  if (exact_found == 0) tally.report_not_run("order 2 exact on quadratics", "no order-2 row of a quadratic");
  if (gradient_found == 0)
    tally.report_not_run("order 2's gradient below order 1's",
                         "no order-2 series of the smooth field on random particles");
  if (slope_found == 0)
    tally.report_not_run("the Laplacians' order in n", "no series of a consistent Laplacian over two sizes");
}

// A number for the markdown tables: two significant digits.
std::string brief(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.2g", value);
  return text;
}
std::string ratio_text(double value, double reference) {
  if (!(reference > 0)) return "-";
  char text[32];
  std::snprintf(text, sizeof text, "%.3g", value / reference);
  return text;
}
std::string slope_text(const LogLogFit &fit) {
  if (!fit.valid) return "-";
  char text[32];
  std::snprintf(text, sizeof text, "%.2f", fit.slope);
  return text;
}

// One row of the order-1 table: the series' largest n, slopes over all of its sizes.
void print_order1_summary_row(std::size_t dim, Layout layout, const std::string &method,
                              const std::vector<const Row *> &list) {
  std::vector<std::pair<double, double>> value_points, grad_points;
  for (const Row *row : list) {
    if (row->errors.mse_value > 0)
      value_points.emplace_back(static_cast<double>(row->n), row->errors.mse_value);
    if (row->errors.mse_grad > 0) grad_points.emplace_back(static_cast<double>(row->n), row->errors.mse_grad);
  }
  const Row &row = *list.back();
  const double per_particle_us = row.total_seconds() / static_cast<double>(row.n) * 1e6;
  const double plan_mb = row.plan_bytes / 1e6;
  char plan[32];
  if (plan_mb >= 1000)
    std::snprintf(plan, sizeof plan, "%.1f GB", plan_mb / 1e3);
  else
    std::snprintf(plan, sizeof plan, "%.0f MB", plan_mb);
  std::printf("| %zu | %s | %s | %zu | %s | %s | %s | %s | %s | %.2g us | %s | %zu |\n", dim,
              layout_name(layout), method.c_str(), row.n, brief(row.errors.mse_value).c_str(),
              slope_text(fit_log_log(value_points)).c_str(), brief(row.errors.mse_grad).c_str(),
              slope_text(fit_log_log(grad_points)).c_str(), brief(row.errors.max_grad).c_str(),
              per_particle_us, plan, row.flagged);
}

// The order-1 table of doc/accuracy_cost.md ("What the sweep shows"): the smooth field at the
// largest n of each unit-box series; "slope" is the least-squares slope of log10 MSE against
// log10 n over all sizes of the series.
void print_order1_summary(const std::vector<Row> &rows, const Options &options) {
  // by (dim, layout), then method
  std::map<std::pair<std::size_t, Layout>, std::map<std::string, std::vector<const Row *>>> sets;
  for (const Row &row : rows)
    if (row.series == Series::unit_box && row.function == "smooth")
      sets[{row.dim, row.layout}][row.method].push_back(&row);
  if (sets.empty()) return;
  std::printf("\nOrder 1: smooth field, the largest n of each series, %d thread(s), medians\n\n",
              options.threads);
  std::printf(
      "| dim | layout | method | n | value MSE | slope | gradient MSE | slope | max grad error | init + "
      "apply per "
      "particle | plan | flagged |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (const auto &[set, by_method] : sets)
    for (const std::string &method : options.methods) {
      const auto found = by_method.find(method);
      if (found == by_method.end()) continue;
      print_order1_summary_row(set.first, set.second, method, found->second);
    }
}

// The markdown tables of doc/accuracy_cost.md: order 2 against order 1, and the Laplacians, on
// the smooth field at the largest n of each series; every ratio compares two measurements of
// this run. "slope" is the least-squares slope of log10 RMS interior error against log10 n.
void print_operator_summaries(const std::vector<OperatorRow> &operator_rows, const Options &options) {
  const auto series = smooth_series(operator_rows);
  if (series.empty()) return;
  std::printf(
      "\nOrder 2 against order 1: smooth field, the largest n of each series, %d thread(s); o2/o1 are "
      "ratios of this run's medians\n\n",
      options.threads);
  std::printf(
      "| dim | layout | method | n | value MSE o1 | o2 | gradient MSE o1 | o2 | o2/o1 | Hessian RMS "
      "(interior) | "
      "slope | init o2/o1 | apply o2/o1 | plan o2/o1 | flagged o1, o2 |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (const auto &[key, rows] : series) {
    if (key.op != Operator::hessian) continue;
    const OperatorRow &row = *rows.back();
    if (!row.order1) continue;
    const Row &o1 = *row.order1;
    std::printf("| %zu | %s | %s | %zu | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %zu, %zu |\n",
                key.dim, layout_name(key.layout), key.method.c_str(), row.n,
                brief(o1.errors.mse_value).c_str(), brief(row.errors.mse_value).c_str(),
                brief(o1.errors.mse_grad).c_str(), brief(row.errors.mse_grad).c_str(),
                ratio_text(row.errors.mse_grad, o1.errors.mse_grad).c_str(),
                brief(row.operator_errors.rms_interior).c_str(), slope_text(interior_slope(rows)).c_str(),
                ratio_text(row.init_seconds, o1.init_seconds).c_str(),
                ratio_text(row.apply_seconds, o1.apply_seconds).c_str(),
                ratio_text(row.plan_bytes, o1.plan_bytes).c_str(), o1.flagged, row.flagged);
  }
  std::printf(
      "\nThe Laplacians: smooth field, the largest n of each series, %d thread(s); interior = 2h inside the "
      "bounding box; build = the first apply_laplacian() (stencil and one apply), apply = a later one; "
      "fresh plan = init + build (order 2: init + apply), against order 1's init + value/gradient apply\n\n",
      options.threads);
  std::printf(
      "| dim | layout | method | Laplacian | n | RMS (interior) | slope | largest (all) | inconsistent rows "
      "| "
      "build [ms] | apply [ms] | apply / gradient apply | fresh plan / order-1 init+apply |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (const auto &[key, rows] : series) {
    if (key.op == Operator::hessian) continue;
    const OperatorRow &row = *rows.back();
    const Row *o1 = row.order1 ? &*row.order1 : nullptr;
    const char *kind = key.op == Operator::laplacian_trace      ? "order-2 trace"
                       : key.op == Operator::laplacian_positive ? "positive"
                                                                : "Brookshaw";
    char build[32] = "-";
    if (row.order == 1) std::snprintf(build, sizeof build, "%.3g", row.build_seconds * 1e3);
    const std::string inconsistent = row.order == 1 ? std::to_string(row.inconsistent) : "-";
    std::printf("| %zu | %s | %s | %s | %zu | %s | %s | %s | %s | %s | %.3g | %s | %s |\n", key.dim,
                layout_name(key.layout), key.method.c_str(), kind, row.n,
                brief(row.operator_errors.rms_interior).c_str(), slope_text(interior_slope(rows)).c_str(),
                brief(row.operator_errors.max).c_str(), inconsistent.c_str(), build,
                row.operator_seconds * 1e3,
                o1 ? ratio_text(row.operator_seconds, o1->apply_seconds).c_str() : "-",
                o1 ? ratio_text(row.cost_seconds(), o1->total_seconds()).c_str() : "-");
  }
}

// Writes the small whitespace-separated files the gnuplot script reads; returns, per figure,
// the methods that have data.
std::map<std::string, std::string> write_plot_data(const std::vector<Row> &rows,
                                                   const std::vector<OperatorRow> &operator_rows,
                                                   const Options &options,
                                                   const std::filesystem::path &data_dir) {
  std::map<std::string, std::string> methods_by_figure;
  std::filesystem::create_directories(data_dir);
  for (const std::string &method : options.methods) {
    std::vector<const Row *> fig3, front;
    for (const Row &row : rows) {
      if (row.method != method) continue;
      if (is_fig3_row(row)) fig3.push_back(&row);
      if (is_front_row(row)) front.push_back(&row);
    }
    if (!fig3.empty()) {
      std::ofstream file(data_dir / ("fig3_" + method + ".dat"));
      file << "# n  init+apply_s  init_s  apply_s   (1D, f = x on [0,100], " << method << ")\n";
      for (const Row *row : fig3)
        file << row->n << ' ' << row->total_seconds() << ' ' << row->init_seconds << ' ' << row->apply_seconds
             << '\n';
      methods_by_figure["fig3"] += (methods_by_figure["fig3"].empty() ? "" : " ") + method;
    }
    if (!front.empty()) {
      std::ofstream file(data_dir / ("front_" + method + ".dat"));
      file << "# init+apply_s  mse_value  mse_grad  n   (2D random, smooth, " << method << ")\n";
      for (const Row *row : front)
        file << row->total_seconds() << ' ' << row->errors.mse_value << ' ' << row->errors.mse_grad << ' '
             << row->n << '\n';
      methods_by_figure["front"] += (methods_by_figure["front"].empty() ? "" : " ") + method;
    }
  }
  std::vector<const Row *> fig4;
  for (const Row &row : rows)
    if (is_fig4_row(row)) fig4.push_back(&row);
  if (fig4.size() >= 2) {
    std::ofstream file(data_dir / "fig4_ifpm_x2.dat");
    file << "# n  mse_value   (IFPM, f = x^2 on [0,100])\n";
    for (const Row *row : fig4) file << row->n << ' ' << row->errors.mse_value << '\n';
    methods_by_figure["fig4"] = "ifpm";
  }
  // The operators figure: 2D random particles, smooth field. Order 2 against order 1 per method,
  // and one file per Laplacian series ("method_operator" in the list `laplacians`).
  std::string laplacians;
  for (const auto &[key, series] : smooth_series(operator_rows)) {
    if (key.dim != 2 || key.layout != Layout::random) continue;
    if (key.op == Operator::hessian) {
      std::ofstream file(data_dir / ("order2_" + key.method + ".dat"));
      file << "# order1_init+apply_s  order1_mse_grad  order2_init+apply_s  order2_mse_grad  n   (2D random, "
              "smooth, "
           << key.method << ")\n";
      for (const OperatorRow *row : series)
        if (row->order1)
          file << row->order1->total_seconds() << ' ' << row->order1->errors.mse_grad << ' '
               << row->init_seconds + row->apply_seconds << ' ' << row->errors.mse_grad << ' ' << row->n
               << '\n';
      methods_by_figure["operators"] += (methods_by_figure["operators"].empty() ? "" : " ") + key.method;
    } else {
      const std::string name = key.method + "_" + operator_name(key.op);
      std::ofstream file(data_dir / ("laplacian_" + name + ".dat"));
      file << "# fresh-plan_cost_s  rms_err_interior  n   (2D random, smooth, " << name << ")\n";
      for (const OperatorRow *row : series)
        file << row->cost_seconds() << ' ' << row->operator_errors.rms_interior << ' ' << row->n << '\n';
      laplacians += (laplacians.empty() ? "" : " ") + name;
    }
  }
  if (!laplacians.empty()) {
    methods_by_figure["operators"];  // the figure exists even without order 2
    methods_by_figure["laplacians"] = laplacians;
  }
  return methods_by_figure;
}

// A string as a gnuplot single-quoted literal (a quote is written twice).
std::string gnuplot_string(const std::string &text) {
  std::string quoted = "'";
  for (char c : text) quoted += c == '\'' ? std::string("''") : std::string(1, c);
  return quoted + "'";
}

std::string find_plot_script(const Options &options) {
  if (!options.plot_script.empty()) return options.plot_script;
#ifdef ACCURACY_COST_PLOT_SCRIPT
  if (std::filesystem::exists(ACCURACY_COST_PLOT_SCRIPT)) return ACCURACY_COST_PLOT_SCRIPT;
#endif
  const char *relative = "tools/plot_accuracy_cost.gp";
  return std::filesystem::exists(relative) ? relative : "";
}

// Runs gnuplot without a shell; returns false (with the reason on stderr) if it could not.
bool run_gnuplot(const std::string &script, const std::string &settings) {
  std::vector<std::string> arguments = {"gnuplot", "-e", settings, script};
  std::vector<char *> argv;
  for (std::string &argument : arguments) argv.push_back(argument.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  const int spawned = posix_spawnp(&pid, "gnuplot", nullptr, nullptr, argv.data(), environ);
  if (spawned != 0) {
    std::fprintf(stderr,
                 "accuracy_cost: gnuplot could not be started (%s): install Debian's gnuplot-nox; "
                 "no plots written\n",
                 std::strerror(spawned));
    return false;
  }
  int status = 0;
  while (waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) return false;
  if (WIFEXITED(status) && WEXITSTATUS(status) == 127) {
    std::fprintf(stderr,
                 "accuracy_cost: gnuplot not found: install Debian's gnuplot-nox; no plots written\n");
    return false;
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::fprintf(stderr, "accuracy_cost: gnuplot failed (status %d)\n", status);
    return false;
  }
  return true;
}

void draw_plots(const std::map<std::string, std::string> &methods_by_figure, const LogLogFit &fig4,
                const std::filesystem::path &out_dir, const std::filesystem::path &data_dir,
                const Options &options) {
  const std::map<std::string, std::string> png_by_figure = {{"fig3", "fig3_time_vs_n.png"},
                                                            {"fig4", "fig4_ifpm_mse_vs_n.png"},
                                                            {"front", "accuracy_vs_time.png"},
                                                            {"operators", "operators_vs_time.png"}};
  std::string figures;
  for (const auto &[figure, methods] : methods_by_figure)
    if (png_by_figure.count(figure)) figures += (figures.empty() ? "" : " ") + figure;
  if (figures.empty()) {
    std::fprintf(stderr, "accuracy_cost: the selection has no data for any figure: no plots\n");
    return;
  }
  const std::string script = find_plot_script(options);
  if (script.empty()) {
    std::fprintf(stderr,
                 "accuracy_cost: tools/plot_accuracy_cost.gp not found (use --plot-script): no plots\n");
    return;
  }
  std::string settings =
      "outdir=" + gnuplot_string(out_dir.string()) + "; datadir=" + gnuplot_string(data_dir.string()) +
      "; figures=" + gnuplot_string(figures) + "; threads=" + std::to_string(options.threads);
  for (const auto &[figure, methods] : methods_by_figure)
    settings += "; " + figure + "_methods=" + gnuplot_string(methods);
  if (fig4.valid) {
    char fit[96];
    std::snprintf(fit, sizeof fit, "; fig4_slope=%.17g; fig4_intercept=%.17g", fig4.slope, fig4.intercept);
    settings += fit;
  }
  if (!run_gnuplot(script, settings)) return;
  for (const auto &[figure, methods] : methods_by_figure) {
    if (!png_by_figure.count(figure)) continue;  // a list for another figure
    const std::filesystem::path png = out_dir / png_by_figure.at(figure);
    if (std::filesystem::exists(png))
      std::fprintf(stderr, "accuracy_cost: wrote %s\n", png.string().c_str());
    else
      std::fprintf(stderr, "accuracy_cost: gnuplot did not write %s\n", png.string().c_str());
  }
}

}  // namespace

int run_sweep(const Options &options) {
  const std::vector<Configuration> configurations = plan_configurations(options);
  if (configurations.empty()) {
    std::fprintf(stderr,
                 "accuracy_cost: nothing to run for this selection (check --dim, --layout, --max-n)\n");
    return 2;
  }
  const std::filesystem::path out_dir(options.out_dir);
  std::error_code made;
  std::filesystem::create_directories(out_dir, made);
  const std::filesystem::path csv_path = out_dir / "accuracy_cost.csv";
  std::unique_ptr<std::FILE, int (*)(std::FILE *)> csv(std::fopen(csv_path.string().c_str(), "w"),
                                                       std::fclose);
  if (!csv) {
    std::fprintf(stderr, "accuracy_cost: cannot write %s: %s\n", csv_path.string().c_str(),
                 std::strerror(errno));
    return 1;
  }
  std::fprintf(csv.get(), "%s\n", csv_header);
  const std::filesystem::path operator_csv_path = out_dir / "accuracy_cost_operators.csv";
  std::unique_ptr<std::FILE, int (*)(std::FILE *)> operator_csv(
      std::fopen(operator_csv_path.string().c_str(), "w"), std::fclose);
  if (!operator_csv) {
    std::fprintf(stderr, "accuracy_cost: cannot write %s: %s\n", operator_csv_path.string().c_str(),
                 std::strerror(errno));
    return 1;
  }
  std::fprintf(operator_csv.get(), "%s\n", operator_csv_header);

  std::printf(
      "libifpm %s accuracy/cost: cubic spline, h = %.1f * mean spacing, V = box volume / n, "
      "%d thread(s); times are medians\n",
      ifpm_version(), h_over_spacing, options.threads);
  print_table_header();
  Progress progress(configurations.size() * options.methods.size());
  std::vector<Row> rows;
  std::vector<OperatorRow> operator_rows;
  Output out{csv.get(), operator_csv.get(), rows, operator_rows};
  int failures = 0;
  const double elapsed = seconds([&] {
    for (const Configuration &configuration : configurations)
      failures += run_configuration(configuration, options, progress, out);
  });
  progress.close();
  csv.reset();
  operator_csv.reset();
  if (!operator_rows.empty()) {
    print_operator_table_header();
    for (const OperatorRow &row : operator_rows) print_operator_table_row(row);
  }
  std::fprintf(stderr, "accuracy_cost: %zu + %zu rows in %.1f s, written to %s and %s\n", rows.size(),
               operator_rows.size(), elapsed, csv_path.string().c_str(), operator_csv_path.string().c_str());
  if (failures) std::fprintf(stderr, "accuracy_cost: %d configuration(s) failed (see above)\n", failures);

  std::vector<std::pair<double, double>> fig4_points;
  for (const Row &row : rows)
    if (is_fig4_row(row)) fig4_points.emplace_back(static_cast<double>(row.n), row.errors.mse_value);
  const LogLogFit fig4 = fit_log_log(fig4_points);
  print_summaries(rows, options, fig4);
  print_order1_summary(rows, options);
  print_operator_summaries(operator_rows, options);
  int check_status = 0;
  if (options.check) {
    CheckTally tally;
    check_against_paper(rows, fig4, tally);
    check_operators(operator_rows, tally);
    std::printf("check: %d of %d agree", tally.compared - tally.failed, tally.compared);
    if (tally.not_run) std::printf("; %d not run (see above)", tally.not_run);
    std::printf("\n");
    check_status = tally.failed ? 1 : 0;
  }

  if (options.plots) {
    const std::filesystem::path data_dir = out_dir / "plot_data";
    draw_plots(write_plot_data(rows, operator_rows, options, data_dir), fig4, out_dir, data_dir, options);
  }
  return failures || check_status ? 1 : 0;
}

}  // namespace accuracy_cost
