#include "studies/pareto.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include "util/option_util.h"

namespace fringe {
namespace {

void CheckCoordinate(const char* what, size_t index, double value) {
  if (!(std::isfinite(value) && value >= 0.0)) {
    throw std::invalid_argument("ParetoFront: point " + std::to_string(index) + " " + what + " = " +
                                FormatValue(value) + ": must be finite and >= 0");
  }
}

}  // namespace

bool Dominates(const ParetoPoint& a,
               const ParetoPoint& b,
               double cost_tolerance,
               double error_tolerance) {
  if (!(a.cost <= b.cost && a.error <= b.error)) return false;
  return a.cost * (1.0 + cost_tolerance) < b.cost || a.error * (1.0 + error_tolerance) < b.error;
}

std::vector<bool> ParetoFront(const std::vector<ParetoPoint>& points,
                              double cost_tolerance,
                              double error_tolerance) {
  if (!(std::isfinite(cost_tolerance) && cost_tolerance >= 0.0)) {
    throw std::invalid_argument("ParetoFront: cost_tolerance = " + FormatValue(cost_tolerance) +
                                ": must be finite and >= 0");
  }
  if (!(std::isfinite(error_tolerance) && error_tolerance >= 0.0)) {
    throw std::invalid_argument("ParetoFront: error_tolerance = " + FormatValue(error_tolerance) +
                                ": must be finite and >= 0");
  }
  for (size_t i = 0; i < points.size(); ++i) {
    CheckCoordinate("cost", i, points[i].cost);
    CheckCoordinate("error", i, points[i].error);
  }
  std::vector<bool> front(points.size(), true);
  for (size_t i = 0; i < points.size(); ++i) {
    for (size_t j = 0; j < points.size() && front[i]; ++j) {
      if (j != i && Dominates(points[j], points[i], cost_tolerance, error_tolerance)) {
        front[i] = false;
      }
    }
  }
  return front;
}

}  // namespace fringe
