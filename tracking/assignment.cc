#include "tracking/assignment.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>

namespace fringe {
namespace {

int Find(std::vector<int>& parent, int i) {
  while (parent[i] != i) {
    parent[i] = parent[parent[i]];
    i = parent[i];
  }
  return i;
}

// Hungarian algorithm (Kuhn-Munkres with potentials) on a dense m x m matrix `a` (row-major);
// returns the column of each row of a minimum-cost perfect assignment.
std::vector<int> Hungarian(const std::vector<double>& a, int m) {
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> u(m + 1, 0.0), v(m + 1, 0.0), minv(m + 1);
  std::vector<int> p(m + 1, 0), way(m + 1, 0);
  std::vector<char> used(m + 1);
  for (int i = 1; i <= m; ++i) {
    p[0] = i;
    int j0 = 0;
    std::fill(minv.begin(), minv.end(), inf);
    std::fill(used.begin(), used.end(), 0);
    do {
      used[j0] = 1;
      const int i0 = p[j0];
      double delta = inf;
      int j1 = 0;
      const double* row = &a[static_cast<size_t>(i0 - 1) * m];
      for (int j = 1; j <= m; ++j) {
        if (used[j]) continue;
        const double cur = row[j - 1] - u[i0] - v[j];
        if (cur < minv[j]) {
          minv[j] = cur;
          way[j] = j0;
        }
        if (minv[j] < delta) {
          delta = minv[j];
          j1 = j;
        }
      }
      for (int j = 0; j <= m; ++j) {
        if (used[j]) {
          u[p[j]] += delta;
          v[j] -= delta;
        } else {
          minv[j] -= delta;
        }
      }
      j0 = j1;
    } while (p[j0] != 0);
    do {
      const int j1 = way[j0];
      p[j0] = p[j1];
      j0 = j1;
    } while (j0 != 0);
  }
  std::vector<int> col_of_row(m, -1);
  for (int j = 1; j <= m; ++j) col_of_row[p[j] - 1] = j - 1;
  return col_of_row;
}

}  // namespace

std::vector<int> SolveAssignment(int rows,
                                 int cols,
                                 const std::vector<AssignmentEdge>& edges,
                                 double unmatched_cost,
                                 AssignmentStats* stats) {
  if (rows < 0 || cols < 0) throw std::invalid_argument("SolveAssignment: negative size");
  if (!(unmatched_cost > 0.0) || !std::isfinite(unmatched_cost)) {
    throw std::invalid_argument("SolveAssignment: unmatched_cost must be > 0 and finite");
  }
  const double useful = 2.0 * unmatched_cost;
  std::vector<int> parent(static_cast<size_t>(rows) + cols);
  std::iota(parent.begin(), parent.end(), 0);
  std::vector<int> kept;
  kept.reserve(edges.size());
  for (size_t e = 0; e < edges.size(); ++e) {
    const AssignmentEdge& edge = edges[e];
    if (edge.row < 0 || edge.row >= rows || edge.col < 0 || edge.col >= cols) {
      throw std::invalid_argument("SolveAssignment: edge " + std::to_string(e) +
                                  " is out of range");
    }
    if (!(edge.cost >= 0.0) || !std::isfinite(edge.cost)) {
      throw std::invalid_argument("SolveAssignment: edge " + std::to_string(e) +
                                  " has a negative or non-finite cost");
    }
    if (edge.cost >= useful) continue;
    kept.push_back(static_cast<int>(e));
    const int a = Find(parent, edge.row), b = Find(parent, rows + edge.col);
    if (a != b) parent[std::max(a, b)] = std::min(a, b);
  }
  // Edges grouped by component (root), in input order within one.
  std::vector<int> root_of_edge(kept.size());
  for (size_t k = 0; k < kept.size(); ++k) root_of_edge[k] = Find(parent, edges[kept[k]].row);
  std::vector<int> order(kept.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return root_of_edge[a] < root_of_edge[b]; });

  std::vector<int> assigned(rows, -1);
  AssignmentStats local;
  std::vector<int> row_local(rows, -1), col_local(cols, -1);
  std::vector<int> comp_rows, comp_cols;
  std::vector<double> matrix;
  for (size_t begin = 0; begin < order.size();) {
    size_t end = begin;
    while (end < order.size() && root_of_edge[order[end]] == root_of_edge[order[begin]]) ++end;
    comp_rows.clear();
    comp_cols.clear();
    for (size_t k = begin; k < end; ++k) {
      const AssignmentEdge& edge = edges[kept[order[k]]];
      if (row_local[edge.row] < 0) {
        row_local[edge.row] = static_cast<int>(comp_rows.size());
        comp_rows.push_back(edge.row);
      }
      if (col_local[edge.col] < 0) {
        col_local[edge.col] = static_cast<int>(comp_cols.size());
        comp_cols.push_back(edge.col);
      }
    }
    const int r = static_cast<int>(comp_rows.size()), c = static_cast<int>(comp_cols.size());
    ++local.components;
    local.largest_component = std::max(local.largest_component, r + c);
    if (r == 1 || c == 1) {
      // A star: the cheapest edge (every kept edge beats leaving both ends unassigned).
      size_t best = begin;
      for (size_t k = begin + 1; k < end; ++k) {
        if (edges[kept[order[k]]].cost < edges[kept[order[best]]].cost) best = k;
      }
      const AssignmentEdge& edge = edges[kept[order[best]]];
      assigned[edge.row] = edge.col;
    } else {
      ++local.hungarian_components;
      const int m = r + c;
      double finite_sum = unmatched_cost * m;
      for (size_t k = begin; k < end; ++k) finite_sum += edges[kept[order[k]]].cost;
      const double big = 4.0 * finite_sum + 1.0;  // never part of an optimal assignment
      matrix.assign(static_cast<size_t>(m) * m, big);
      auto at = [&](int i, int j) -> double& { return matrix[static_cast<size_t>(i) * m + j]; };
      for (size_t k = begin; k < end; ++k) {
        const AssignmentEdge& edge = edges[kept[order[k]]];
        double& cell = at(row_local[edge.row], col_local[edge.col]);
        cell = std::min(cell, edge.cost);
      }
      for (int i = 0; i < r; ++i) at(i, c + i) = unmatched_cost;  // row i unassigned
      for (int j = 0; j < c; ++j) {
        at(r + j, j) = unmatched_cost;  // column j unassigned
        for (int i = 0; i < r; ++i) at(r + j, c + i) = 0.0;
      }
      const std::vector<int> solution = Hungarian(matrix, m);
      for (int i = 0; i < r; ++i) {
        if (solution[i] < c) assigned[comp_rows[i]] = comp_cols[solution[i]];
      }
    }
    for (const int row : comp_rows) row_local[row] = -1;
    for (const int col : comp_cols) col_local[col] = -1;
    begin = end;
  }
  if (stats != nullptr) *stats = local;
  return assigned;
}

}  // namespace fringe
