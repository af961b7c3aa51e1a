// The Pareto front of (cost, error) points, both to be minimised: what `fringe bench accuracy`
// marks in its tables and plots.
//
// Point j dominates point i when it is no worse on both axes and better on at least one:
//   cost_j <= cost_i and error_j <= error_i and
//   (cost_j (1 + cost_tolerance) < cost_i or error_j (1 + error_tolerance) < error_i).
// With both tolerances 0 this is the usual strict dominance (equal points do not dominate each
// other, so both stay on the front). A tolerance t > 0 demands that the better axis be better by
// more than the factor 1 + t: timings on a shared machine jitter by some percent, so a point
// within that jitter of the front is "on the front within the timing noise". Costs and errors
// must be finite and >= 0.
#ifndef FRINGE_STUDIES_PARETO_H_
#define FRINGE_STUDIES_PARETO_H_

#include <vector>

namespace fringe {

struct ParetoPoint {
  double cost = 0.0;   // e.g. median time, s, >= 0
  double error = 0.0;  // e.g. RMS error, >= 0
};

// True if `a` dominates `b` (see the file comment).
bool Dominates(const ParetoPoint& a,
               const ParetoPoint& b,
               double cost_tolerance = 0.0,
               double error_tolerance = 0.0);

// One flag per point: true when no other point dominates it. O(n^2), for sweeps of at most a
// few hundred rows. Throws std::invalid_argument for a negative or non-finite coordinate or
// tolerance.
std::vector<bool> ParetoFront(const std::vector<ParetoPoint>& points,
                              double cost_tolerance = 0.0,
                              double error_tolerance = 0.0);

}  // namespace fringe

#endif  // FRINGE_STUDIES_PARETO_H_
