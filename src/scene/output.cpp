#include "output.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <system_error>

#include "scene_error.hpp"

namespace ifpm::scene {
namespace {

using FilePtr = std::unique_ptr<std::FILE, int (*)(std::FILE *)>;

FilePtr open_for_writing(const std::string &path) {
  create_parent_directories(path);
  FilePtr file(std::fopen(path.c_str(), "w"), std::fclose);
  if (!file) throw SceneError("cannot write '" + path + "': " + std::strerror(errno));
  return file;
}

void finish(FilePtr &file, const std::string &path) {
  const bool failed = std::ferror(file.get()) != 0;
  if (std::fclose(file.release()) != 0 || failed) throw SceneError("error writing '" + path + "'");
}

// 17 significant digits: every double of the frame reads back as itself (ParaView, VTK's readers).
void write_scalars(std::FILE *file, const char *name, const std::vector<double> &values) {
  std::fprintf(file, "        <DataArray type=\"Float64\" Name=\"%s\" format=\"ascii\">\n", name);
  for (std::size_t i = 0; i < values.size(); ++i)
    std::fprintf(file, "%s%.17g", i % 8 == 0 ? (i ? "\n          " : "          ") : " ", values[i]);
  std::fprintf(file, "\n        </DataArray>\n");
}

// Counts from 0 to n-1 (connectivity) or 1 to n (offsets), one vertex cell per particle.
void write_indices(std::FILE *file, const char *name, std::size_t n, std::size_t first) {
  std::fprintf(file, "        <DataArray type=\"Int64\" Name=\"%s\" format=\"ascii\">\n", name);
  for (std::size_t i = 0; i < n; ++i)
    std::fprintf(file, "%s%zu", i % 16 == 0 ? (i ? "\n          " : "          ") : " ", i + first);
  std::fprintf(file, "\n        </DataArray>\n");
}

std::string base_name(const std::string &path) {
  const std::size_t slash = path.find_last_of('/');
  return slash == std::string::npos ? path : path.substr(slash + 1);
}

}  // namespace

void create_parent_directories(const std::string &path) {
  const std::filesystem::path parent = std::filesystem::path(path).parent_path();
  if (parent.empty()) return;
  std::error_code error;
  std::filesystem::create_directories(parent, error);
  if (error) throw SceneError("cannot create directory '" + parent.string() + "': " + error.message());
}

const char *csv_header() {
  return "step,t,l2_error,linf_error,gradient_applications,laplacian_applications,"
         "next_to_boundary_linf_error,u_min,u_max";
}

OutputWriter::OutputWriter(std::string vtk_prefix, std::string csv_path)
    : vtk_prefix_(std::move(vtk_prefix)), csv_path_(std::move(csv_path)) {}

void OutputWriter::write(Engine &engine) {
  if (vtk_prefix_.empty() && csv_path_.empty()) return;
  const std::vector<double> *exact = engine.config().exact ? &engine.exact() : nullptr;
  if (!vtk_prefix_.empty()) {
    write_frame(engine, exact);
    write_index();
  }
  if (!csv_path_.empty()) write_csv_row(engine, exact);
}

void OutputWriter::write_frame(Engine &engine, const std::vector<double> *exact) {
  const ParticleLayout &layout = engine.layout();
  const std::size_t n = layout.n, dim = layout.dim, step = engine.steps_taken();
  char suffix[32];
  std::snprintf(suffix, sizeof suffix, "_%06zu.vtp", step);
  const std::string path = vtk_prefix_ + suffix;
  FilePtr file = open_for_writing(path);
  std::FILE *out = file.get();
  std::fprintf(out, "<?xml version=\"1.0\"?>\n");
  std::fprintf(out, "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n");
  std::fprintf(out, "  <PolyData>\n");
  std::fprintf(out, "    <Piece NumberOfPoints=\"%zu\" NumberOfVerts=\"%zu\" NumberOfLines=\"0\" "
                    "NumberOfStrips=\"0\" NumberOfPolys=\"0\">\n", n, n);
  std::fprintf(out, "      <PointData Scalars=\"u\">\n");
  write_scalars(out, "u", engine.field());
  if (exact) {
    std::vector<double> error(n);
    for (std::size_t i = 0; i < n; ++i) error[i] = engine.field()[i] - (*exact)[i];
    write_scalars(out, "exact", *exact);
    write_scalars(out, "error", error);
  }
  std::fprintf(out, "        <DataArray type=\"UInt8\" Name=\"region\" format=\"ascii\">\n");
  for (std::size_t i = 0; i < n; ++i)
    std::fprintf(out, "%s%u", i % 32 == 0 ? (i ? "\n          " : "          ") : " ", engine.regions().region[i]);
  std::fprintf(out, "\n        </DataArray>\n");
  std::fprintf(out, "      </PointData>\n");
  std::fprintf(out, "      <Points>\n");
  std::fprintf(out, "        <DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n");
  for (std::size_t i = 0; i < n; ++i) {
    double x[3] = {0, 0, 0};
    for (std::size_t d = 0; d < dim; ++d) x[d] = layout.positions[i * dim + d];
    std::fprintf(out, "          %.17g %.17g %.17g\n", x[0], x[1], x[2]);
  }
  std::fprintf(out, "        </DataArray>\n");
  std::fprintf(out, "      </Points>\n");
  std::fprintf(out, "      <Verts>\n");
  write_indices(out, "connectivity", n, 0);
  write_indices(out, "offsets", n, 1);
  std::fprintf(out, "      </Verts>\n");
  std::fprintf(out, "    </Piece>\n");
  std::fprintf(out, "  </PolyData>\n");
  std::fprintf(out, "</VTKFile>\n");
  finish(file, path);

  // Writing the same step again replaces its frame in the index.
  if (!frames_.empty() && last_frame_step_ == step) frames_.pop_back();
  frames_.emplace_back(base_name(path), engine.time());
  last_frame_step_ = step;
}

// The .pvd collection, rewritten at every frame so that it is complete whenever the run stops.
void OutputWriter::write_index() const {
  const std::string path = vtk_prefix_ + ".pvd";
  FilePtr file = open_for_writing(path);
  std::fprintf(file.get(), "<?xml version=\"1.0\"?>\n");
  std::fprintf(file.get(), "<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n");
  std::fprintf(file.get(), "  <Collection>\n");
  for (const auto &[name, t] : frames_)
    std::fprintf(file.get(), "    <DataSet timestep=\"%.17g\" group=\"\" part=\"0\" file=\"%s\"/>\n", t, name.c_str());
  std::fprintf(file.get(), "  </Collection>\n");
  std::fprintf(file.get(), "</VTKFile>\n");
  finish(file, path);
}

void OutputWriter::write_csv_row(Engine &engine, const std::vector<double> *exact) {
  if (!csv_) {
    csv_ = open_for_writing(csv_path_);
    std::fprintf(csv_.get(), "%s\n", csv_header());
  }
  const std::vector<double> &u = engine.field();
  double u_min = u[0], u_max = u[0];
  for (double value : u) u_min = std::min(u_min, value), u_max = std::max(u_max, value);
  const OperatorCounts counts = engine.total_counts();
  std::fprintf(csv_.get(), "%zu,%.10g,", engine.steps_taken(), engine.time());
  if (exact) {
    const ErrorNorms norms = engine.errors();
    std::fprintf(csv_.get(), "%.6e,%.6e,", norms.l2, norms.linf);
    std::fprintf(csv_.get(), "%zu,%zu,%.6e,", counts.gradient_applications, counts.laplacian_applications,
                 norms.next_to_boundary_linf);
  } else {
    std::fprintf(csv_.get(), ",,%zu,%zu,,", counts.gradient_applications, counts.laplacian_applications);
  }
  std::fprintf(csv_.get(), "%.10g,%.10g\n", u_min, u_max);
  if (std::fflush(csv_.get()) != 0 || std::ferror(csv_.get()))
    throw SceneError("error writing '" + csv_path_ + "': " + std::strerror(errno));
}

}  // namespace ifpm::scene
