#include "output.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <system_error>

#include "flow_engine.hpp"
#include "scene_error.hpp"
#include "vtk_frame.hpp"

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

const char *flow_csv_header(bool exact_velocity, bool exact_pressure) {
  if (exact_velocity && exact_pressure)
    return "step,t,kinetic_energy,max_speed,l1_velocity,linf_velocity,l1_pressure,exact_kinetic_energy";
  if (exact_velocity) return "step,t,kinetic_energy,max_speed,l1_velocity,linf_velocity,exact_kinetic_energy";
  if (exact_pressure) return "step,t,kinetic_energy,max_speed,l1_pressure";
  return "step,t,kinetic_energy,max_speed";
}

OutputWriter::OutputWriter(std::string vtk_prefix, std::string csv_path, VtkEncoding encoding)
    : vtk_prefix_(std::move(vtk_prefix)), csv_path_(std::move(csv_path)), encoding_(encoding) {}

void OutputWriter::write(Simulation &simulation) {
  if (vtk_prefix_.empty() && csv_path_.empty()) return;
  if (auto *flow = dynamic_cast<FlowEngine *>(&simulation)) {
    if (!vtk_prefix_.empty()) write_flow_frame(*flow);
    if (!csv_path_.empty()) write_flow_csv_row(*flow);
    return;
  }
  Engine &engine = dynamic_cast<Engine &>(simulation);
  const std::vector<double> *exact = engine.config().exact ? &engine.exact() : nullptr;
  if (!vtk_prefix_.empty()) write_frame(engine, exact);
  if (!csv_path_.empty()) write_csv_row(engine, exact);
}

std::string OutputWriter::frame_path(std::size_t step) const {
  char suffix[32];
  std::snprintf(suffix, sizeof suffix, "_%06zu.vtp", step);
  return vtk_prefix_ + suffix;
}

void OutputWriter::add_to_index(const std::string &path, std::size_t step, double t) {
  // Writing the same step again replaces its frame in the index.
  if (!frames_.empty() && last_frame_step_ == step) frames_.pop_back();
  frames_.emplace_back(base_name(path), t);
  last_frame_step_ = step;
  write_index();
}

namespace {
VtkArray region_array(const std::vector<unsigned> &regions) {
  VtkArray region{"region", 1, {}, {}};
  region.bytes.assign(regions.begin(), regions.end());
  return region;
}
}  // namespace

void OutputWriter::write_frame(Engine &engine, const std::vector<double> *exact) {
  const std::size_t n = engine.size(), step = engine.steps_taken();
  std::vector<VtkArray> arrays;
  arrays.push_back({"u", 1, engine.field(), {}});
  if (exact) {
    std::vector<double> error(n);
    for (std::size_t i = 0; i < n; ++i) error[i] = engine.field()[i] - (*exact)[i];
    arrays.push_back({"exact", 1, *exact, {}});
    arrays.push_back({"error", 1, std::move(error), {}});
  }
  arrays.push_back(region_array(engine.regions()));
  const std::string path = frame_path(step);
  write_vtk_frame(path, encoding_, engine.layout().dim, engine.positions(), arrays, "u");
  add_to_index(path, step, engine.time());
}

void OutputWriter::write_flow_frame(FlowEngine &flow) {
  const std::size_t n = flow.size(), dim = flow.dim(), step = flow.steps_taken();
  std::vector<double> velocity(3 * n, 0.0);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t d = 0; d < dim; ++d) velocity[3 * i + d] = flow.velocity()[i * dim + d];
  std::vector<VtkArray> arrays;
  arrays.push_back({"velocity", 3, std::move(velocity), {}});
  arrays.push_back({"pressure", 1, flow.pressure(), {}});
  arrays.push_back({"density", 1, flow.density(), {}});
  arrays.push_back(region_array(flow.regions()));
  const std::string path = frame_path(step);
  write_vtk_frame(path, encoding_, dim, flow.positions(), arrays, "pressure");
  add_to_index(path, step, flow.time());
}

void OutputWriter::open_csv(const char *header) {
  if (csv_) return;
  csv_ = open_for_writing(csv_path_);
  std::fprintf(csv_.get(), "%s\n", header);
}

void OutputWriter::flush_csv() {
  if (std::fflush(csv_.get()) != 0 || std::ferror(csv_.get()))
    throw SceneError("error writing '" + csv_path_ + "': " + std::strerror(errno));
}

void OutputWriter::write_flow_csv_row(FlowEngine &flow) {
  const bool velocity = flow.has_exact_velocity(), pressure = flow.has_exact_pressure();
  open_csv(flow_csv_header(velocity, pressure));
  std::fprintf(csv_.get(), "%zu,%.10g,%.10e,%.10e", flow.steps_taken(), flow.time(), flow.kinetic_energy(),
               flow.max_speed());
  if (velocity || pressure) {
    const FlowErrors errors = flow.errors();
    if (velocity) std::fprintf(csv_.get(), ",%.6e,%.6e", errors.l1_velocity, errors.linf_velocity);
    if (pressure) std::fprintf(csv_.get(), ",%.6e", errors.l1_pressure);
    if (velocity) std::fprintf(csv_.get(), ",%.10e", errors.exact_kinetic_energy);
  }
  std::fprintf(csv_.get(), "\n");
  flush_csv();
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
  open_csv(csv_header());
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
  flush_csv();
}

}  // namespace ifpm::scene
