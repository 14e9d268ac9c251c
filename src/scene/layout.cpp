// Grid particles include both faces of every axis, so that the particles a Dirichlet condition
// sets lie exactly on the boundary; each carries the volume of a lattice cell, prod_d dx_d (as
// the paper's Table 4 does). Random and file particles without volumes share the box volume
// equally: V = box volume / n, which misweighs a graded cloud; volumes = density gives each
// particle the volume its neighbourhood implies instead.
#include "layout.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <memory>
#include <string>

#include <gsl/gsl_rng.h>
#include <ifpm/ifpm_approx.h>
#include <ifpm/ifpm_errno.h>
#include <ifpm/ifpm_kernel.h>
#include <ifpm/ifpm_particles.h>

#include "config.hpp"
#include "scene_error.hpp"

namespace ifpm::scene {
namespace {

double box_volume(const Config &config) {
  double volume = 1;
  for (std::size_t d = 0; d < config.dim; ++d) volume *= config.hi[d] - config.lo[d];
  return volume;
}

void make_grid(const Config &config, ParticleLayout &layout) {
  const std::size_t dim = config.dim;
  double cell_volume = 1;
  for (std::size_t d = 0; d < dim; ++d) {
    const bool periodic = config.periodic_axes & (1u << d);
    const std::size_t cells = periodic ? config.grid_counts[d] : config.grid_counts[d] - 1;
    layout.spacing[d] = (config.hi[d] - config.lo[d]) / static_cast<double>(cells);
    cell_volume *= layout.spacing[d];
  }
  for (std::size_t i = 0; i < layout.n; ++i) {
    std::size_t rest = i;  // x runs fastest
    for (std::size_t d = 0; d < dim; ++d) {
      const std::size_t count = config.grid_counts[d], k = rest % count;
      rest /= count;
      // The last index lands on hi exactly, so the face is where the condition says. On a
      // periodic axis the particles are cell-centred: one on both faces would be one point twice.
      if (config.periodic_axes & (1u << d))
        layout.positions[i * dim + d] = config.lo[d] + (config.hi[d] - config.lo[d]) * (k + 0.5) / count;
      else
        layout.positions[i * dim + d] =
            k + 1 == count ? config.hi[d] : config.lo[d] + (config.hi[d] - config.lo[d]) * k / (count - 1);
    }
  }
  std::fill(layout.volumes.begin(), layout.volumes.end(), cell_volume);
}

void make_random(const Config &config, ParticleLayout &layout) {
  // The generator on state storage of our own (gsl_rng's fields are public): gsl_rng_alloc
  // reports a failed allocation through GSL's global error handler, which aborts by default.
  std::vector<unsigned char> state(gsl_rng_mt19937->size);
  gsl_rng rng{gsl_rng_mt19937, state.data()};
  gsl_rng_set(&rng, config.seed);
  for (std::size_t i = 0; i < layout.n; ++i)
    for (std::size_t d = 0; d < config.dim; ++d)
      layout.positions[i * config.dim + d] = config.lo[d] + (config.hi[d] - config.lo[d]) * gsl_rng_uniform(&rng);
  std::fill(layout.volumes.begin(), layout.volumes.end(), box_volume(config) / layout.n);
}

void make_from_file(const Config &config, ParticleLayout &layout) {
  layout.positions = config.file_positions;
  if (config.file_volumes.empty())
    std::fill(layout.volumes.begin(), layout.volumes.end(), box_volume(config) / layout.n);
  else
    layout.volumes = config.file_volumes;
}

// Moves every particle by a random offset in the ball of radius jitter x spacing (drawn by
// rejection from the cube), seeded by particles.seed but drawn from its own stream, so that a
// random layout's points stay the same with or without jitter. A periodic axis wraps the
// moved coordinate into the box; any other clamps it to the box.
void apply_jitter(const Config &config, ParticleLayout &layout) {
  std::vector<unsigned char> state(gsl_rng_mt19937->size);
  gsl_rng rng{gsl_rng_mt19937, state.data()};
  gsl_rng_set(&rng, config.seed + 0x9e3779b9UL);
  const std::size_t dim = layout.dim;
  for (std::size_t i = 0; i < layout.n; ++i) {
    std::array<double, 3> offset{};
    double norm2 = 0;
    do {
      norm2 = 0;
      for (std::size_t d = 0; d < dim; ++d) offset[d] = 2 * gsl_rng_uniform(&rng) - 1, norm2 += offset[d] * offset[d];
    } while (norm2 > 1);
    for (std::size_t d = 0; d < dim; ++d) {
      const double lo = config.lo[d], hi = config.hi[d];
      double x = layout.positions[i * dim + d] + config.jitter * layout.spacing[d] * offset[d];
      if (config.periodic_axes & (1u << d)) {
        if (x < lo) x += hi - lo;
        if (x >= hi) x -= hi - lo;
      } else {
        x = std::clamp(x, lo, hi);
      }
      layout.positions[i * dim + d] = x;
    }
  }
}

struct KernelFree {
  void operator()(ifpm_kernel *k) const { ifpm_kernel_free(k); }
};
struct ParticlesFree {
  void operator()(ifpm_particles *p) const { ifpm_particles_free(p); }
};
struct ApproxFree {
  void operator()(ifpm_approx *a) const { ifpm_approx_free(a); }
};

void check(bool ok, const std::string &where) {
  if (!ok)
    throw SceneError(where + ": " + ifpm_last_error(), ifpm_last_errno() ? ifpm_last_errno() : IFPM_EINVAL);
}

// V_i = 1 / sum_j W(x_i - x_j; h_i), i included, with the supports the scene's approximators
// use: the kernel's h = h_factor x spacing, or, with support_neighbours = k, those from the k-th
// neighbour. ifpm_particles_volumes_from_density takes the kernel's h (or lengths the set
// carries; the library does not give out the ones it derives from the k-th neighbour), so for
// k > 0 the same sum is taken as SPH's interpolant of f = 1 with unit volumes at those supports.
std::vector<double> density_volumes(const Config &config, const ParticleLayout &layout) {
  const std::string where = config.where("particles.volumes") + " = density";
  const std::size_t n = layout.n, dim = layout.dim;
  std::unique_ptr<ifpm_particles, ParticlesFree> particles(ifpm_particles_alloc(dim, n));
  check(particles != nullptr, where);
  check(ifpm_particles_set_positions(particles.get(), layout.positions.data()) == IFPM_SUCCESS, where);
  std::unique_ptr<ifpm_kernel, KernelFree> kernel(
      ifpm_kernel_alloc(config.kernel, dim, config.h_factor * layout.mean_spacing));
  check(kernel != nullptr, where);
  std::vector<double> volumes(n);
  if (config.support_neighbours == 0) {
    check(ifpm_particles_volumes_from_density(particles.get(), kernel.get()) == IFPM_SUCCESS, where);
    std::copy_n(ifpm_particles_volumes(particles.get()), n, volumes.begin());
    return volumes;
  }
  std::unique_ptr<ifpm_approx, ApproxFree> sph(ifpm_approx_alloc(ifpm_approx_sph, dim, kernel.get()));
  check(sph != nullptr, where);
  const double k = static_cast<double>(config.support_neighbours);
  check(ifpm_approx_set_param(sph.get(), IFPM_PARAM_SUPPORT_NEIGHBOURS, k) == IFPM_SUCCESS, where);
  check(ifpm_approx_set_param(sph.get(), IFPM_PARAM_SUPPORT_FACTOR, config.support_factor) == IFPM_SUCCESS, where);
  check(ifpm_approx_init(sph.get(), particles.get()) == IFPM_SUCCESS, where);
  const std::vector<double> ones(n, 1.0);
  std::vector<double> density(n);
  check(ifpm_approx_apply(sph.get(), ones.data(), density.data(), nullptr) == IFPM_SUCCESS, where);
  for (std::size_t i = 0; i < n; ++i) {
    volumes[i] = 1.0 / density[i];  // density >= W(0; h_i) > 0: i is its own neighbour
    if (!(std::isfinite(volumes[i]) && volumes[i] > 0))
      throw SceneError(where + ": the volume of particle " + std::to_string(i) + " is not finite", IFPM_EDOM);
  }
  return volumes;
}

std::vector<std::string> fields_of(const std::string &line) {
  std::vector<std::string> fields(1);
  for (char c : line) {
    if (c == ',')
      fields.emplace_back();
    else if (c != ' ' && c != '\t' && c != '\r')
      fields.back() += c;
  }
  return fields;
}

bool parse_number(const std::string &text, double &value) {
  const char *begin = text.data(), *end = begin + text.size();
  if (begin != end && *begin == '+') ++begin;
  const auto [stop, status] = std::from_chars(begin, end, value);
  return status == std::errc() && stop == end && !text.empty();
}

}  // namespace

ParticleLayout make_layout(const Config &config) {
  ParticleLayout layout;
  layout.dim = config.dim;
  layout.n = config.particle_count;
  layout.positions.assign(layout.n * layout.dim, 0.0);
  layout.volumes.assign(layout.n, 0.0);
  switch (config.layout) {
    case Layout::grid: make_grid(config, layout); break;
    case Layout::random: make_random(config, layout); break;
    case Layout::file: make_from_file(config, layout); break;
  }
  double total_volume = 0;
  for (double v : layout.volumes) total_volume += v;
  layout.mean_spacing = std::pow(total_volume / layout.n, 1.0 / layout.dim);
  if (config.layout != Layout::grid) layout.spacing.fill(layout.mean_spacing);
  if (config.jitter > 0) apply_jitter(config, layout);
  // Only the volumes change: h and the boundary band keep the layout's spacing.
  if (config.volumes == Volumes::density) layout.volumes = density_volumes(config, layout);
  return layout;
}

void read_particle_file(const std::string &path, std::size_t dim, std::vector<double> &positions,
                        std::vector<double> &volumes) {
  std::ifstream file(path);
  if (!file) throw SceneError("cannot open '" + path + "'");
  positions.clear();
  volumes.clear();
  std::size_t columns = 0;
  bool first_content = true;
  std::string line;
  for (int line_number = 1; std::getline(file, line); ++line_number) {
    const std::size_t start = line.find_first_not_of(" \t\r");
    if (start == std::string::npos || line[start] == '#') continue;
    const std::vector<std::string> fields = fields_of(line);
    std::vector<double> row(fields.size());
    bool numeric = true;
    for (std::size_t c = 0; c < fields.size(); ++c) numeric = numeric && parse_number(fields[c], row[c]);
    const std::string where = path + ":" + std::to_string(line_number) + ": ";
    if (first_content && !numeric) {  // a header line such as "x,y,volume"
      first_content = false;
      continue;
    }
    first_content = false;
    if (!numeric) throw SceneError(where + "'" + line + "' is not a row of numbers");
    if (columns == 0) {
      if (row.size() != dim && row.size() != dim + 1)
        throw SceneError(where + "expected " + std::to_string(dim) + " or " + std::to_string(dim + 1) +
                         " columns (coordinates, then an optional volume), found " + std::to_string(row.size()));
      columns = row.size();
    } else if (row.size() != columns) {
      throw SceneError(where + "expected " + std::to_string(columns) + " columns like the first row, found " +
                       std::to_string(row.size()));
    }
    for (double value : row)
      if (!std::isfinite(value)) throw SceneError(where + "a value is NaN or Inf");
    positions.insert(positions.end(), row.begin(), row.begin() + dim);
    if (columns == dim + 1) {
      if (!(row[dim] > 0)) throw SceneError(where + "the volume must be > 0");
      volumes.push_back(row[dim]);
    }
  }
  if (positions.empty()) throw SceneError("'" + path + "' has no particles");
}

bool bounding_box(const std::vector<double> &positions, std::size_t dim, std::array<double, 3> &lo,
                  std::array<double, 3> &hi) {
  const std::size_t n = positions.size() / dim;
  for (std::size_t d = 0; d < dim; ++d) {
    lo[d] = hi[d] = positions[d];
    for (std::size_t i = 1; i < n; ++i) {
      lo[d] = std::min(lo[d], positions[i * dim + d]);
      hi[d] = std::max(hi[d], positions[i * dim + d]);
    }
    if (!(hi[d] > lo[d])) return false;
  }
  return true;
}

std::size_t first_outside(const std::vector<double> &positions, std::size_t dim, const std::array<double, 3> &lo,
                          const std::array<double, 3> &hi) {
  const std::size_t n = positions.size() / dim;
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t d = 0; d < dim; ++d)
      if (positions[i * dim + d] < lo[d] || positions[i * dim + d] > hi[d]) return i;
  return n;
}

}  // namespace ifpm::scene
