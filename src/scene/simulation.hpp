// What the C API asks of a running scene, whichever kind it is: a field scene (Engine, a
// scalar field on fixed particles) or a flow (FlowEngine, particles that move with the fluid).
#ifndef IFPM_SCENE_SIMULATION_HPP
#define IFPM_SCENE_SIMULATION_HPP

#include <cstddef>
#include <vector>

#include <ifpm/ifpm_scene.h>

namespace ifpm::scene {

struct OperatorCounts {
  std::size_t gradient_applications = 0;   // gradients of a whole field, one field each
  std::size_t laplacian_applications = 0;  // of either form
  std::size_t stencil_applications = 0;    // of the pair-form Laplacian
  std::size_t exchanged_bytes = 0;         // received from the other processes' blocks
};

struct EffectStats {
  OperatorCounts counts;
  std::size_t evaluations = 0;  // the effect's term computed for a whole stage (or imposed)
  double seconds = 0;
};

class Simulation {
 public:
  virtual ~Simulation() = default;
  // One step; throws SceneError leaving everything as it was.
  virtual void step() = 0;
  virtual double time() const = 0;
  virtual double dt() const = 0;
  virtual std::size_t steps_taken() const = 0;
  virtual std::size_t total_steps() const = 0;
  virtual std::size_t size() const = 0;
  virtual const std::vector<double> &positions() const = 0;  // n*dim, point-major
  virtual const std::vector<unsigned> &regions() const = 0;  // n
  virtual EffectStats stats(ifpm_scene_effect effect) const = 0;
  virtual ifpm_scene_counts operation_counts() const = 0;
  virtual double step_seconds() const = 0;
  virtual double setup_seconds() const = 0;
  // Bytes received from the other processes while starting, and in the steps and rhs since.
  virtual std::size_t setup_bytes() const = 0;
  virtual std::size_t step_bytes() const = 0;
};

}  // namespace ifpm::scene

#endif
