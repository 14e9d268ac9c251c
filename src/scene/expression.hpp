// Expressions of a scene (initial field, source, boundary value, exact solution) in x, y, z, t
// and pi, parsed and evaluated by muparser (Debian's libmuparser).
#ifndef IFPM_SCENE_EXPRESSION_HPP
#define IFPM_SCENE_EXPRESSION_HPP

#include <cstddef>
#include <string>
#include <vector>

#include <muParser.h>

namespace ifpm::scene {

// The problem with text as an expression in the coordinates of dim dimensions and t (a syntax
// error, an unknown name, or a coordinate beyond dim), or "" if it is a valid one.
std::string expression_problem(const std::string &text, std::size_t dim);

// One array per variable, so that muparser evaluates every point in one bulk call.
struct Coordinates {
  // The points positions[i*dim ...] for i in indices.
  Coordinates(const std::vector<double> &positions, std::size_t dim, const std::vector<std::size_t> &indices);
  // Every point of positions, in order.
  Coordinates(const std::vector<double> &positions, std::size_t dim);
  std::size_t size() const { return x.size(); }
  // Every point moved: positions has size() points (all of them, in order).
  void move_to(const std::vector<double> &positions);
  std::size_t dim;
  std::vector<double> x, y, z, t;  // y and z are 0 below their dimension; t is filled per evaluation
};

// An expression bound to a set of points. Values that do not depend on t are computed once.
class FieldExpression {
 public:
  // label names the expression in messages, e.g. "[effects] source". points must outlive this.
  FieldExpression(const std::string &text, const std::string &label, Coordinates &points);
  FieldExpression(const FieldExpression &) = delete;
  FieldExpression &operator=(const FieldExpression &) = delete;

  // The values at every point at time t (points.size() of them, owned by this object). Throws
  // SceneError (IFPM_EDOM) naming the first point where the value is NaN or Inf.
  const std::vector<double> &evaluate(double t);
  bool uses_time() const { return uses_time_; }
  // The points moved (Coordinates::move_to): the next evaluate() computes anew.
  void points_moved() { evaluated_ = false; }

 private:
  mu::Parser parser_;
  std::string label_;
  Coordinates &points_;
  std::vector<double> values_;
  bool uses_time_ = false;
  bool evaluated_ = false;
};

}  // namespace ifpm::scene

#endif
