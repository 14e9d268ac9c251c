#include "expression.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "scene_error.hpp"

namespace ifpm::scene {
namespace {

constexpr double pi = 3.14159265358979323846;
const char *const coordinate_names[3] = {"x", "y", "z"};

void define_variables(mu::Parser &parser, double *x, double *y, double *z, double *t) {
  parser.DefineVar("x", x);
  parser.DefineVar("y", y);
  parser.DefineVar("z", z);
  parser.DefineVar("t", t);
  parser.DefineConst("pi", pi);
}

std::string describe(const mu::Parser::exception_type &error) {
  std::string message = error.GetMsg();
  if (error.GetPos() >= 0 && message.find("position") == std::string::npos)
    message += " at position " + std::to_string(error.GetPos());
  return message;
}

}  // namespace

std::string expression_problem(const std::string &text, std::size_t dim) {
  double x = 0.5, y = 0.5, z = 0.5, t = 0.0;
  mu::Parser parser;
  try {
    define_variables(parser, &x, &y, &z, &t);
    parser.SetExpr(text);
    for (const auto &used : parser.GetUsedVar())
      for (std::size_t d = dim; d < 3; ++d)
        if (used.first == coordinate_names[d])
          return "'" + text + "' uses " + used.first + ", but the scene has dim = " + std::to_string(dim);
    parser.Eval();
  } catch (const mu::Parser::exception_type &error) {
    return "bad expression '" + text + "': " + describe(error);
  }
  return "";
}

Coordinates::Coordinates(const std::vector<double> &positions, std::size_t dim_,
                         const std::vector<std::size_t> &indices)
    : dim(dim_), x(indices.size(), 0.0), y(indices.size(), 0.0), z(indices.size(), 0.0), t(indices.size(), 0.0) {
  std::vector<double> *axes[3] = {&x, &y, &z};
  for (std::size_t k = 0; k < indices.size(); ++k)
    for (std::size_t d = 0; d < dim; ++d) (*axes[d])[k] = positions[indices[k] * dim + d];
}

Coordinates::Coordinates(const std::vector<double> &positions, std::size_t dim_)
    : dim(dim_), x(positions.size() / dim_, 0.0), y(x.size(), 0.0), z(x.size(), 0.0), t(x.size(), 0.0) {
  move_to(positions);
}

void Coordinates::move_to(const std::vector<double> &positions) {
  std::vector<double> *axes[3] = {&x, &y, &z};
  for (std::size_t k = 0; k < size(); ++k)
    for (std::size_t d = 0; d < dim; ++d) (*axes[d])[k] = positions[k * dim + d];
}

FieldExpression::FieldExpression(const std::string &text, const std::string &label, Coordinates &points)
    : label_(label), points_(points), values_(points.size(), 0.0) {
  try {
    define_variables(parser_, points.x.data(), points.y.data(), points.z.data(), points.t.data());
    parser_.SetExpr(text);
    const auto &used = parser_.GetUsedVar();
    uses_time_ = used.find("t") != used.end();
  } catch (const mu::Parser::exception_type &error) {
    throw SceneError(label + ": bad expression '" + text + "': " + describe(error));
  }
}

const std::vector<double> &FieldExpression::evaluate(double t) {
  if (evaluated_ && !uses_time_) return values_;
  const std::size_t n = points_.size();
  if (n == 0) return values_;
  std::fill(points_.t.begin(), points_.t.end(), t);
  try {
    parser_.Eval(values_.data(), static_cast<int>(n));
  } catch (const mu::Parser::exception_type &error) {
    throw SceneError(label_ + ": " + describe(error));
  }
  for (std::size_t k = 0; k < n; ++k)
    if (!std::isfinite(values_[k])) {
      const double coordinates[3] = {points_.x[k], points_.y[k], points_.z[k]};
      std::string where = " at (";
      for (std::size_t d = 0; d < points_.dim; ++d) {
        char number[32];
        std::snprintf(number, sizeof number, "%s%.6g", d ? ", " : "", coordinates[d]);
        where += number;
      }
      char time[48];
      std::snprintf(time, sizeof time, "), t = %.6g", t);
      throw SceneError(label_ + " is " + (std::isnan(values_[k]) ? "NaN" : "Inf") + where + time, IFPM_EDOM);
    }
  evaluated_ = true;
  return values_;
}

}  // namespace ifpm::scene
