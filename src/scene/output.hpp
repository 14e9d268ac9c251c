// The files a scene writes: VTK PolyData frames (.vtp, vtk_frame.hpp: Points, one vertex per
// particle; PointData "u", and "exact", "error" with an exact solution, "region" for a field
// scene; "velocity", "pressure", "density", "region" for a flow) with a .pvd index for
// ParaView's time axis, and one CSV row per output step.
#ifndef IFPM_SCENE_OUTPUT_HPP
#define IFPM_SCENE_OUTPUT_HPP

#include <cstddef>
#include <cstdio>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "engine.hpp"
#include "simulation.hpp"
#include "vtk_frame.hpp"

namespace ifpm::scene {

class FlowEngine;

class OutputWriter {
 public:
  // vtk_prefix "out/heat" gives out/heat_000010.vtp and out/heat.pvd; "" writes no frames.
  // csv_path "" writes no CSV. Nothing is opened before the first write().
  OutputWriter(std::string vtk_prefix, std::string csv_path, VtkEncoding encoding);

  // Writes the scene's current state; throws SceneError naming a file it cannot write.
  void write(Simulation &simulation);

 private:
  std::string frame_path(std::size_t step) const;
  void add_to_index(const std::string &path, std::size_t step, double t);
  void write_frame(Engine &engine, const std::vector<double> *exact);
  void write_flow_frame(FlowEngine &flow);
  void write_index() const;
  void open_csv(const char *header);
  void flush_csv();
  void write_csv_row(Engine &engine, const std::vector<double> *exact);
  void write_flow_csv_row(FlowEngine &flow);

  std::string vtk_prefix_, csv_path_;
  VtkEncoding encoding_;
  std::unique_ptr<std::FILE, int (*)(std::FILE *)> csv_{nullptr, std::fclose};
  std::vector<std::pair<std::string, double>> frames_;  // file name (relative to the .pvd), time
  std::size_t last_frame_step_ = static_cast<std::size_t>(-1);
};

// Creates the directories above path; throws SceneError if it cannot.
void create_parent_directories(const std::string &path);

// The columns of the CSV file, comma-separated, without a line end.
const char *csv_header();
// A flow's, with the error columns of the [exact] expressions it has.
const char *flow_csv_header(bool exact_velocity, bool exact_pressure);

}  // namespace ifpm::scene

#endif
