// Where the particles of a scene are: a grid including the box faces, uniform random points
// (GSL's mt19937), or a CSV file; their volumes, and the spacing that sets h and the boundary band.
#ifndef IFPM_SCENE_LAYOUT_HPP
#define IFPM_SCENE_LAYOUT_HPP

#include <array>
#include <cstddef>
#include <string>
#include <vector>

namespace ifpm::scene {

struct Config;

struct ParticleLayout {
  std::size_t dim = 0, n = 0;
  std::vector<double> positions;  // n*dim, point-major
  std::vector<double> volumes;    // n
  std::array<double, 3> spacing{};  // per axis: the grid step, else the mean spacing
  double mean_spacing = 0;        // (mean volume)^(1/dim); h = h_factor * mean_spacing
};

// Builds the particles of a checked configuration.
ParticleLayout make_layout(const Config &config);

// Reads "x,y[,z][,volume]" rows (dim or dim+1 columns; an optional header line, blank lines
// and lines starting with '#' are skipped). Throws SceneError naming the file and line.
void read_particle_file(const std::string &path, std::size_t dim, std::vector<double> &positions,
                        std::vector<double> &volumes);

// The smallest box around the points; false if it is flat along an axis.
bool bounding_box(const std::vector<double> &positions, std::size_t dim, std::array<double, 3> &lo,
                  std::array<double, 3> &hi);

// Index of the first point outside [lo, hi], or the number of points if none is.
std::size_t first_outside(const std::vector<double> &positions, std::size_t dim, const std::array<double, 3> &lo,
                          const std::array<double, 3> &hi);

}  // namespace ifpm::scene

#endif
