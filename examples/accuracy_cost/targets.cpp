// --targets: the speed targets of doc/benchmarks.md, measured in one run so that every ratio
// compares times taken under the same load. 2D random particles in the unit square,
// h = 1.2 dx (about 18 neighbours), value + gradient. Runs of the methods being compared are
// interleaved (run 1 of each, then run 2 of each, ...) so that a burst of load from elsewhere
// hits all of them alike; every figure is a median after one warm-up.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "options.hpp"

namespace accuracy_cost {
namespace {

const std::vector<std::string> all_methods = {"sph", "fpm", "ifpm"};

struct InitApply {
  double init_seconds = 0, apply_seconds = 0;
  double total() const { return init_seconds + apply_seconds; }
};

// A particle set with its field and thread count: what one timing is taken on.
struct Case {
  ParticleSetup setup;
  ParticlesPtr particles{nullptr, ifpm_particles_free};
  std::vector<double> f;
  int threads = 1;
  bool keep_plans = false;  // keep each method's last plan in `plans`
  std::map<std::string, ApproxPtr> plans;
  std::map<std::string, InitApply> times;  // medians
};

Case make_case(ParticleSetup setup, const TestFunction &function, int threads, bool keep_plans) {
  Case c;
  c.particles = make_particles(setup);
  c.f = sample(function, setup).values;
  c.setup = std::move(setup);
  c.threads = threads;
  c.keep_plans = keep_plans;
  return c;
}

// Init (fresh approximator) then one apply, for every case and method, warm-up + `repeats`
// times; runs interleaved (run 1 of every case and method, then run 2, ...), so that load from
// elsewhere and the allocator's history weigh on every case alike. Fills each case's medians.
void time_cases(std::vector<Case *> cases, int repeats) {
  std::map<std::pair<Case *, std::string>, std::vector<double>> init, apply;
  std::vector<Field> outs;
  for (Case *c : cases)
    outs.push_back({std::vector<double>(c->setup.n), std::vector<double>(c->setup.n * c->setup.dim)});
  for (int run = 0; run <= repeats; ++run)
    for (std::size_t k = 0; k < cases.size(); ++k)
      for (const std::string &method : all_methods) {
        Case &c = *cases[k];
        c.plans.erase(method);  // one plan per case and method alive at a time
        ApproxPtr approx = make_approx(method, c.setup.dim, c.setup.h, c.threads);
        int status = IFPM_SUCCESS;
        const double init_seconds =
            seconds([&] { status = ifpm_approx_init(approx.get(), c.particles.get()); });
        check(status, "ifpm_approx_init");
        const double apply_seconds = seconds([&] {
          status =
              ifpm_approx_apply(approx.get(), c.f.data(), outs[k].values.data(), outs[k].gradients.data());
        });
        check(status, "ifpm_approx_apply");
        if (run > 0) {
          init[{&c, method}].push_back(init_seconds);
          apply[{&c, method}].push_back(apply_seconds);
        }
        if (c.keep_plans && run == repeats) c.plans.insert_or_assign(method, std::move(approx));
      }
  for (Case *c : cases)
    for (const std::string &method : all_methods)
      c->times[method] = {median(init[{c, method}]), median(apply[{c, method}])};
}

// ---- the hand-written SPH reference: sum_j f_j W(x_i - x_j) V_j and its gradient --------------

// Neighbour lists in CSR form: the neighbours of i (itself included) are
// indices[offsets[i] .. offsets[i+1]), in increasing order.
struct NeighbourLists {
  std::vector<std::size_t> offsets;
  std::vector<std::uint32_t> indices;
};

// Square cells no smaller than `cell` over the particles' bounding box, with the particles
// counting-sorted by cell (row-major): the cell list of an SPH code.
struct CellGrid2d {
  CellGrid2d(const std::vector<double> &x, std::size_t n, double cell) : x_(x) {
    for (int d = 0; d < 2; ++d) lo_[d] = hi_[d] = x[d];
    for (std::size_t i = 0; i < n; ++i)
      for (int d = 0; d < 2; ++d) {
        lo_[d] = std::min(lo_[d], x[2 * i + d]);
        hi_[d] = std::max(hi_[d], x[2 * i + d]);
      }
    for (int d = 0; d < 2; ++d)
      cells[d] = std::max<std::size_t>(1, static_cast<std::size_t>((hi_[d] - lo_[d]) / cell));
    cell_start.assign(cells[0] * cells[1] + 1, 0);
    for (std::size_t i = 0; i < n; ++i) ++cell_start[cell_of(i) + 1];
    for (std::size_t c = 1; c < cell_start.size(); ++c) cell_start[c] += cell_start[c - 1];
    std::vector<std::size_t> fill(cell_start.begin(), cell_start.end() - 1);
    by_cell.resize(n);
    for (std::size_t i = 0; i < n; ++i) by_cell[fill[cell_of(i)]++] = i;
  }
  std::size_t coordinate_cell(std::size_t i, int d) const {
    const double t = hi_[d] > lo_[d] ? (x_[2 * i + d] - lo_[d]) / (hi_[d] - lo_[d]) : 0.0;
    return std::min(static_cast<std::size_t>(t * static_cast<double>(cells[d])), cells[d] - 1);
  }
  std::size_t cell_of(std::size_t i) const {
    return coordinate_cell(i, 1) * cells[0] + coordinate_cell(i, 0);
  }

  std::size_t cells[2];
  std::vector<std::size_t> cell_start;  // particles of cell c: by_cell[cell_start[c] .. cell_start[c+1])
  std::vector<std::size_t> by_cell;     // particle indices in cell order

 private:
  const std::vector<double> &x_;
  double lo_[2], hi_[2];
};

NeighbourLists build_neighbour_lists_2d(const std::vector<double> &x, std::size_t n, double radius) {
  const CellGrid2d grid(x, n, radius);
  NeighbourLists lists;
  lists.offsets.reserve(n + 1);
  lists.offsets.push_back(0);
  const double radius2 = radius * radius;
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t cx = grid.coordinate_cell(i, 0), cy = grid.coordinate_cell(i, 1);
    const std::size_t row_start = lists.indices.size();
    for (std::size_t y = cy > 0 ? cy - 1 : 0; y <= std::min(cy + 1, grid.cells[1] - 1); ++y)
      for (std::size_t xc = cx > 0 ? cx - 1 : 0; xc <= std::min(cx + 1, grid.cells[0] - 1); ++xc) {
        const std::size_t c = y * grid.cells[0] + xc;
        for (std::size_t s = grid.cell_start[c]; s < grid.cell_start[c + 1]; ++s) {
          const std::size_t j = grid.by_cell[s];
          const double rx = x[2 * i] - x[2 * j], ry = x[2 * i + 1] - x[2 * j + 1];
          if (rx * rx + ry * ry < radius2) lists.indices.push_back(static_cast<std::uint32_t>(j));
        }
      }
    std::sort(lists.indices.begin() + static_cast<std::ptrdiff_t>(row_start), lists.indices.end());
    lists.offsets.push_back(lists.indices.size());
  }
  return lists;
}

// The same particles renumbered cell by cell (cells of the support radius), the order an SPH
// code that sorts its particles would hold them in: neighbours then sit close in memory.
ParticleSetup renumbered_by_cell(const ParticleSetup &set) {
  const CellGrid2d grid(set.positions, set.n, 2.0 * set.h);
  ParticleSetup sorted = set;
  for (std::size_t k = 0; k < set.n; ++k)
    for (std::size_t d = 0; d < 2; ++d) sorted.positions[2 * k + d] = set.positions[2 * grid.by_cell[k] + d];
  return sorted;
}

// The cubic spline (Monaghan 1992) in 2D, support 2h, and its gradient with respect to r,
// written branch-free as SPH codes do: W = a/4 [(2-q)^3 - 4 max(0, 1-q)^3] for q < 2.
struct CubicSpline2d {
  double inverse_h, quarter_norm;
  explicit CubicSpline2d(double h)
      : inverse_h(1.0 / h), quarter_norm(0.25 * 10.0 / (7.0 * 3.14159265358979323846 * h * h)) {}
  double eval(double rx, double ry, double &gx, double &gy) const {
    const double r = std::sqrt(rx * rx + ry * ry), q = r * inverse_h;
    const double outer = std::max(0.0, 2.0 - q), inner = std::max(0.0, 1.0 - q);
    const double w = quarter_norm * (outer * outer * outer - 4.0 * inner * inner * inner);
    const double dw_dq = quarter_norm * (12.0 * inner * inner - 3.0 * outer * outer);
    const double scale = r > 0 ? dw_dq * inverse_h / r : 0.0;
    gx = scale * rx;
    gy = scale * ry;
    return w;
  }
};

// The loop an SPH code would write by hand: kernel evaluated on the fly over the lists.
void sph_kernel_sum_2d(const NeighbourLists &lists, const std::vector<double> &x,
                       const std::vector<double> &volumes, const CubicSpline2d &kernel,
                       const std::vector<double> &f, Field &out) {
  const std::size_t n = volumes.size();
  for (std::size_t i = 0; i < n; ++i) {
    double value = 0, grad_x = 0, grad_y = 0;
    const double xi = x[2 * i], yi = x[2 * i + 1];
    for (std::size_t e = lists.offsets[i]; e < lists.offsets[i + 1]; ++e) {
      const std::uint32_t j = lists.indices[e];
      double gx, gy;
      const double w = kernel.eval(xi - x[2 * j], yi - x[2 * j + 1], gx, gy);
      const double weight = f[j] * volumes[j];
      value += weight * w;
      grad_x += weight * gx;
      grad_y += weight * gy;
    }
    out.values[i] = value;
    out.gradients[2 * i] = grad_x;
    out.gradients[2 * i + 1] = grad_y;
  }
}

// The hand-written kernel must be the library's: compare at a few offsets (support 2h).
double kernel_mismatch(const CubicSpline2d &mine, double h) {
  KernelPtr theirs(ifpm_kernel_alloc(ifpm_kernel_cubic_spline, 2, h), ifpm_kernel_free);
  if (!theirs) throw IfpmError(std::string("ifpm_kernel_alloc failed: ") + ifpm_last_error());
  double worst = 0;
  for (double q : {0.0, 0.3, 0.99, 1.0, 1.5, 1.99, 2.5})
    for (double angle : {0.0, 0.7, 2.0}) {
      const double r[2] = {q * h * std::cos(angle), q * h * std::sin(angle)};
      double w = 0, grad[2] = {0, 0}, gx = 0, gy = 0;
      check(ifpm_kernel_eval(theirs.get(), r, &w, grad), "ifpm_kernel_eval");
      const double my_w = mine.eval(r[0], r[1], gx, gy);
      worst = std::max({worst, std::fabs(my_w - w) * h * h, std::fabs(gx - grad[0]) * h * h * h,
                        std::fabs(gy - grad[1]) * h * h * h});
    }
  return worst;
}

double largest_difference(const Field &a, const Field &b) {
  double scale = 0, worst = 0;
  for (std::size_t i = 0; i < a.values.size(); ++i) {
    scale = std::max(scale, std::fabs(b.values[i]));
    worst = std::max(worst, std::fabs(a.values[i] - b.values[i]));
  }
  for (std::size_t i = 0; i < a.gradients.size(); ++i)
    worst = std::max(worst, std::fabs(a.gradients[i] - b.gradients[i]));
  return scale > 0 ? worst / scale : worst;
}

// Apply alone with each kept plan on a second field g, and the hand-written SPH kernel sum on the
// same particles (its neighbour lists built first, not timed), runs interleaved.
struct ApplyAlone {
  double reference_seconds = 0;
  std::map<std::string, double> library_seconds;
  double fpm_three_fields_seconds = 0;  // ifpm_approx_apply_many, k = 3, on the FPM plan
  double agreement = 0;        // hand-written against the library's SPH, relative
  double kernel_mismatch = 0;  // hand-written kernel against ifpm_kernel_eval
  std::size_t entries = 0;     // of the neighbour lists
};
ApplyAlone time_apply_alone(const ParticleSetup &set, const std::map<std::string, ApproxPtr> &plans,
                            const std::vector<double> &g, int repeats) {
  const NeighbourLists lists = build_neighbour_lists_2d(set.positions, set.n, 2.0 * set.h);
  const std::vector<double> volumes(set.n, set.volume);
  const CubicSpline2d kernel(set.h);
  Field reference_out{std::vector<double>(set.n), std::vector<double>(set.n * 2)};
  Field sph_out = reference_out, other_out = reference_out;
  std::map<std::string, std::vector<double>> library_samples;
  std::vector<double> reference_samples, three_field_samples;
  // Three fields interleaved particle-major (g, 2g, g + 1), for apply_many against one apply.
  std::vector<double> three_fields(3 * set.n), three_values(3 * set.n), three_gradients(3 * set.n * 2);
  for (std::size_t i = 0; i < set.n; ++i)
    three_fields[3 * i] = g[i], three_fields[3 * i + 1] = 2 * g[i], three_fields[3 * i + 2] = g[i] + 1;
  for (int run = 0; run <= repeats; ++run) {
    const double elapsed =
        seconds([&] { sph_kernel_sum_2d(lists, set.positions, volumes, kernel, g, reference_out); });
    if (run > 0) reference_samples.push_back(elapsed);
    for (const std::string &method : all_methods) {
      Field &out = method == "sph" ? sph_out : other_out;
      int status = IFPM_SUCCESS;
      const double apply_seconds = seconds([&] {
        status = ifpm_approx_apply(plans.at(method).get(), g.data(), out.values.data(), out.gradients.data());
      });
      check(status, "ifpm_approx_apply");
      if (run > 0) library_samples[method].push_back(apply_seconds);
    }
    int status = IFPM_SUCCESS;
    const double many_seconds = seconds([&] {
      status = ifpm_approx_apply_many(plans.at("fpm").get(), 3, three_fields.data(), three_values.data(),
                                      three_gradients.data());
    });
    check(status, "ifpm_approx_apply_many");
    if (run > 0) three_field_samples.push_back(many_seconds);
  }
  ApplyAlone result;
  result.reference_seconds = median(reference_samples);
  for (const std::string &method : all_methods)
    result.library_seconds[method] = median(library_samples[method]);
  result.fpm_three_fields_seconds = median(three_field_samples);
  result.agreement = largest_difference(reference_out, sph_out);
  result.kernel_mismatch = kernel_mismatch(kernel, set.h);
  result.entries = lists.indices.size();
  return result;
}

// ---- STREAM-like triad ---------------------------------------------------------------------------

// Best-of-`runs` bandwidth of a[i] = b[i] + s*c[i] over three arrays of `length` doubles each,
// counting 24 bytes per element, split over `threads` threads.
double triad_bandwidth(std::size_t length, int runs, int threads) {
  std::vector<double> a(length), b(length), c(length);
  auto fill = [&](std::size_t begin, std::size_t end) {  // first touch by the thread that uses it
    for (std::size_t i = begin; i < end; ++i) {
      a[i] = 0.0;
      b[i] = 1.0;
      c[i] = 2.0;
    }
  };
  const double scalar = 3.0;
  auto triad = [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) a[i] = b[i] + scalar * c[i];
  };
  auto in_parallel = [&](auto &&work) {
    std::vector<std::thread> workers;
    for (int t = 0; t < threads; ++t)
      workers.emplace_back(work, length * static_cast<std::size_t>(t) / static_cast<std::size_t>(threads),
                           length * static_cast<std::size_t>(t + 1) / static_cast<std::size_t>(threads));
    for (std::thread &worker : workers) worker.join();
  };
  in_parallel(fill);
  double best = 0;
  for (int run = 0; run < runs; ++run) {
    const double elapsed = seconds([&] { in_parallel(triad); });
    best = std::max(best, 24.0 * static_cast<double>(length) / elapsed);
  }
  if (a[length / 2] != 1.0 + scalar * 2.0) throw std::runtime_error("triad computed a wrong value");
  return best;
}

// ---- report ------------------------------------------------------------------------------------

struct TargetRow {
  std::string what, measured, reference, ratio, goal, met;
};

std::string format(const char *pattern, double value) {
  char text[64];
  std::snprintf(text, sizeof text, pattern, value);
  return text;
}
std::string ms(double seconds_value) { return format("%.3f ms", seconds_value * 1e3); }
std::string s_or_ms(double seconds_value) {
  return seconds_value >= 1.0 ? format("%.3f s", seconds_value) : ms(seconds_value);
}
std::string verdict(bool met) { return met ? "yes" : "**no**"; }

void print_markdown(const std::vector<TargetRow> &rows) {
  std::printf("| target | measured | reference | ratio | goal | met |\n|---|---|---|---|---|---|\n");
  for (const TargetRow &row : rows)
    std::printf("| %s | %s | %s | %s | %s | %s |\n", row.what.c_str(), row.measured.c_str(),
                row.reference.c_str(), row.ratio.c_str(), row.goal.c_str(), row.met.c_str());
  std::fflush(stdout);
}

void note(const char *text) { std::fprintf(stderr, "accuracy_cost --targets: %s\n", text); }

const TestFunction &unit_box_function(const char *id) {
  for (const TestFunction &function : unit_box_functions())
    if (std::string(id) == function.id) return function;
  throw std::logic_error("no test function " + std::string(id));
}

}  // namespace

int run_targets(const Options &options) {
  const int repeats = options.repeats > 0 ? options.repeats : 5;
  const int threads = options.threads;
  // Without --max-n the scaling target goes up to 4x10^6 particles.
  const std::size_t max_n = options.max_n_given ? options.max_n : 4000000;
  const std::size_t n_main = std::min<std::size_t>(1000000, max_n);
  const std::size_t n_large = std::min<std::size_t>(4000000, max_n);
  const std::size_t n_small = std::max<std::size_t>(n_large / 4, 1000);
  if (repeats < 5) note("fewer than 5 repeats: the medians are not the documented ones");
  const TestFunction &smooth = unit_box_function("smooth"), &quadratic = unit_box_function("quadratic");

  std::printf(
      "libifpm %s speed targets: 2D random particles in [0,1]^2, h = %.1f dx, cubic spline, value + "
      "gradient; %d thread(s) unless stated; medians of %d runs after one warm-up\n\n",
      ifpm_version(), h_over_spacing, threads, repeats);
  std::vector<TargetRow> rows;
  std::vector<std::string> details;
  auto detail = [&](const std::string &text) { details.push_back(text); };

  // Init + apply at n_main, interleaved with the same particles renumbered cell by cell (not a
  // target: it shows how much of the cost is memory locality). Plans are kept for apply alone.
  note(("init + apply of sph, fpm, ifpm at n = " + std::to_string(n_main) +
        ", particles in random order and renumbered cell by cell")
           .c_str());
  Case main_case = make_case(make_unit_box_set(2, n_main, Layout::random), smooth, threads, true);
  Case sorted_case = make_case(renumbered_by_cell(main_case.setup), smooth, threads, true);
  time_cases({&main_case, &sorted_case}, repeats);
  const ParticleSetup &set = main_case.setup;
  for (const std::string &method : all_methods) {
    const InitApply &t = main_case.times.at(method);
    const ifpm_approx *plan = main_case.plans.at(method).get();
    char text[220];
    std::snprintf(
        text, sizeof text,
        "%s n=%zu: init %s, apply %s, init+apply %s, %zu stencil entries (%.1f per particle), %zu flagged",
        method.c_str(), set.n, s_or_ms(t.init_seconds).c_str(), s_or_ms(t.apply_seconds).c_str(),
        s_or_ms(t.total()).c_str(), ifpm_approx_stencil_entries(plan),
        static_cast<double>(ifpm_approx_stencil_entries(plan)) / static_cast<double>(set.n),
        ifpm_approx_count_flagged(plan));
    detail(text);
  }
  const double sph_total = main_case.times.at("sph").total();
  for (const auto &[method, goal] :
       std::vector<std::pair<std::string, double>>{{"fpm", 2.0}, {"ifpm", 1.0}}) {
    const double ratio = main_case.times.at(method).total() / sph_total;
    rows.push_back({method + " init+apply vs sph init+apply, n = " + std::to_string(set.n),
                    s_or_ms(main_case.times.at(method).total()), s_or_ms(sph_total), format("%.2f", ratio),
                    format("<= %.0fx", goal), verdict(ratio <= goal)});
  }

  // Apply alone on a second field, against the hand-written SPH kernel sum.
  note("apply alone against the hand-written SPH kernel sum");
  const ApplyAlone alone = time_apply_alone(set, main_case.plans, sample(quadratic, set).values, repeats);
  const ApplyAlone sorted_alone = time_apply_alone(sorted_case.setup, sorted_case.plans,
                                                   sample(quadratic, sorted_case.setup).values, repeats);
  {
    char text[240];
    std::snprintf(
        text, sizeof text,
        "hand-written SPH kernel sum: %s over %zu CSR entries; its kernel matches ifpm_kernel_eval to %.1e "
        "(scaled), its result the library's SPH to %.1e (relative)",
        s_or_ms(alone.reference_seconds).c_str(), alone.entries, alone.kernel_mismatch, alone.agreement);
    detail(text);
  }
  const std::map<std::string, double> &apply_alone = alone.library_seconds;
  for (const std::string &method : {std::string("fpm"), std::string("sph")}) {
    const double ratio = apply_alone.at(method) / alone.reference_seconds;
    rows.push_back(
        {method + " apply (plan reused) vs hand-written SPH kernel sum, n = " + std::to_string(set.n),
         ms(apply_alone.at(method)), ms(alone.reference_seconds), format("%.2f", ratio), "<= 1.3x",
         verdict(ratio <= 1.3)});
  }
  {
    const double ratio = alone.fpm_three_fields_seconds / apply_alone.at("fpm");
    rows.push_back({"fpm apply_many, k = 3 fields, vs one apply, n = " + std::to_string(set.n),
                    ms(alone.fpm_three_fields_seconds), ms(apply_alone.at("fpm")), format("%.2f", ratio),
                    "<= 1.6x", verdict(ratio <= 1.6)});
  }
  {
    std::string text =
        "locality, the same particles renumbered cell by cell (random order in brackets): init+apply";
    for (const std::string &method : all_methods)
      text += " " + method + " " + s_or_ms(sorted_case.times.at(method).total()) + " (" +
              s_or_ms(main_case.times.at(method).total()) + ")";
    text += "; apply alone";
    for (const std::string &method : all_methods)
      text += " " + method + " " + ms(sorted_alone.library_seconds.at(method)) + " (" +
              ms(apply_alone.at(method)) + ")";
    text += "; hand-written SPH kernel sum " + ms(sorted_alone.reference_seconds) + " (" +
            ms(alone.reference_seconds) + ")";
    detail(text);
  }

  // Streaming bandwidth and FPM apply's memory bound (measured now, while the plans are alive).
  note("STREAM-like triad, 3 x 80 MB");
  const std::size_t triad_length = 10000000;  // 80 MB per array
  const double bandwidth = triad_bandwidth(triad_length, 10, 1);
  const double bandwidth_two = triad_bandwidth(triad_length, 10, 2);
  detail(format("triad bandwidth: %.2f GB/s with 1 thread, ", bandwidth / 1e9) +
         format("%.2f GB/s with 2 threads (best of 10, 24 bytes per element)", bandwidth_two / 1e9));
  // Bytes apply must move at least: per entry a 4-byte index and (dim+1) weights; per particle
  // f read, value and dim gradient components written.
  auto apply_bytes = [&](const ifpm_approx *plan) {
    return static_cast<double>(ifpm_approx_stencil_entries(plan)) * (4.0 + 8.0 * 3.0) +
           static_cast<double>(set.n) * 8.0 * (1.0 + 1.0 + 2.0);
  };
  for (const std::string &method : all_methods) {
    const double bytes = apply_bytes(main_case.plans.at(method).get());
    const double bound = bytes / bandwidth;
    const double ratio = apply_alone.at(method) / bound;
    if (method == "fpm")
      rows.push_back({"fpm apply vs its memory bound (" + format("%.0f MB", bytes / 1e6) + " at " +
                          format("%.2f GB/s", bandwidth / 1e9) + ")",
                      ms(apply_alone.at(method)), ms(bound), format("%.2f", ratio), "<= 3x",
                      verdict(ratio <= 3.0)});
    else
      detail(method + " apply vs its memory bound: " + ms(apply_alone.at(method)) + " / " + ms(bound) +
             " = " + format("%.2f", ratio));
  }
  for (const std::string &method : all_methods)
    detail(method + " apply vs its memory bound, cell-ordered: " +
           format("%.2f", sorted_alone.library_seconds.at(method) /
                              (apply_bytes(sorted_case.plans.at(method).get()) / bandwidth)));
  main_case.plans.clear();  // free the plans before the next sets
  sorted_case.plans.clear();

  // Two threads against one, init and apply separately, interleaved.
  note(("two threads vs one at n = " + std::to_string(set.n)).c_str());
  {
    Case one = make_case(set, smooth, 1, false), two = make_case(set, smooth, 2, false);
    time_cases({&one, &two}, repeats);
    for (const std::string &method : all_methods)
      for (const std::string phase : {"init", "apply"}) {
        auto pick = [&](const Case &c) {
          return phase == "init" ? c.times.at(method).init_seconds : c.times.at(method).apply_seconds;
        };
        const double speedup = pick(one) / pick(two);
        rows.push_back({method + " " + phase + ", 2 threads vs 1, n = " + std::to_string(set.n),
                        s_or_ms(pick(two)), s_or_ms(pick(one)), format("%.2fx faster", speedup), ">= 1.7x",
                        verdict(speedup >= 1.7)});
      }
  }

  // The paper's 1D case: f = x on [0,100], n = 10001 (more runs: one takes milliseconds).
  note("1D, f = x on [0,100], n = 10001");
  {
    Case paper = make_case(make_paper_1d_set(10001), paper_functions()[1], threads, false);
    time_cases({&paper}, std::max(repeats, 5) * 5);
    for (const auto &[method, goal] :
         std::vector<std::pair<std::string, double>>{{"ifpm", 1e-3}, {"fpm", 2e-3}}) {
      const double total = paper.times.at(method).total();
      rows.push_back({method + " init+apply, 1D f = x on [0,100], n = 10001", ms(total), "-", "-",
                      "< " + ms(goal), verdict(total < goal)});
    }
    detail("1D n=10001: sph init+apply " + ms(paper.times.at("sph").total()) + " (for comparison)");
  }

  // Linear scaling n_small -> n_large, interleaved (last: the largest sets).
  if (n_large > n_small) {
    note(("linear scaling " + std::to_string(n_small) + " -> " + std::to_string(n_large)).c_str());
    Case small = make_case(make_unit_box_set(2, n_small, Layout::random), smooth, threads, false);
    Case large = make_case(make_unit_box_set(2, n_large, Layout::random), smooth, threads, false);
    time_cases({&small, &large}, repeats);
    const double size_ratio = static_cast<double>(large.setup.n) / static_cast<double>(small.setup.n);
    const double goal = 4.5 * size_ratio / 4.0;
    for (const std::string &method : all_methods) {
      const double ratio = large.times.at(method).total() / small.times.at(method).total();
      rows.push_back({method + " init+apply, n = " + std::to_string(large.setup.n) + " vs " +
                          std::to_string(small.setup.n),
                      s_or_ms(large.times.at(method).total()), s_or_ms(small.times.at(method).total()),
                      format("%.2f", ratio), format("<= %.2f", goal), verdict(ratio <= goal)});
      detail(method + " at n=" + std::to_string(large.setup.n) + ": init " +
             s_or_ms(large.times.at(method).init_seconds) + ", apply " +
             s_or_ms(large.times.at(method).apply_seconds) + "; init time ratio " +
             format("%.2f", large.times.at(method).init_seconds / small.times.at(method).init_seconds) +
             ", apply time ratio " +
             format("%.2f", large.times.at(method).apply_seconds / small.times.at(method).apply_seconds));
    }
  }

  print_markdown(rows);
  std::printf("\nDetails:\n");
  for (const std::string &text : details) std::printf("- %s\n", text.c_str());
  return 0;
}

}  // namespace accuracy_cost
