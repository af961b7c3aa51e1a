// Globally optimal partial assignment on a sparse cost matrix: the linking step.
// Each row (a track's predicted position) goes to at most one column (a grain of the new step)
// and each column to at most one row; an edge costs its `cost`, and every row or column left
// unassigned costs `unmatched_cost`. The total is minimised exactly: the gated graph splits into
// connected components (union-find), single edges and stars are solved directly, and every other
// component by the Hungarian algorithm (Kuhn-Munkres with potentials, O(m^3)) on its
// (rows + columns)-square matrix with one dummy per row and per column. For grains that move
// less than half their spacing the components are single edges, so a step costs O(edges).
#ifndef FRINGE_TRACKING_ASSIGNMENT_H_
#define FRINGE_TRACKING_ASSIGNMENT_H_

#include <vector>

namespace fringe {

struct AssignmentEdge {
  int row = 0;
  int col = 0;
  double cost = 0.0;  // finite, >= 0
};

struct AssignmentStats {
  int components = 0;            // components with at least one edge
  int largest_component = 0;     // rows + columns of the largest
  int hungarian_components = 0;  // components that needed the Hungarian algorithm
};

// Returns, per row, the assigned column or -1. An edge whose cost is >= 2 x unmatched_cost is
// never better than leaving both ends unassigned and is ignored. Ties are broken
// deterministically. Throws std::invalid_argument for an index out of range, a cost that is
// negative or not finite, or unmatched_cost <= 0.
std::vector<int> SolveAssignment(int rows,
                                 int cols,
                                 const std::vector<AssignmentEdge>& edges,
                                 double unmatched_cost,
                                 AssignmentStats* stats = nullptr);

}  // namespace fringe

#endif  // FRINGE_TRACKING_ASSIGNMENT_H_
