// The sparse partial assignment against brute force on random small problems (exact optimum),
// plus the case a greedy nearest-neighbour link gets wrong.
#include "tracking/assignment.h"

#include <gtest/gtest.h>

#include <functional>
#include <limits>
#include <random>
#include <vector>

namespace fringe {
namespace {

double Cost(int rows,
            int cols,
            const std::vector<AssignmentEdge>& edges,
            double unmatched,
            const std::vector<int>& col_of_row) {
  std::vector<int> used(cols, 0);
  double total = 0.0;
  int matched = 0;
  for (int r = 0; r < rows; ++r) {
    const int c = col_of_row[r];
    if (c < 0) continue;
    EXPECT_EQ(used[c]++, 0) << "column " << c << " assigned twice";
    double best = std::numeric_limits<double>::infinity();
    for (const AssignmentEdge& e : edges) {
      if (e.row == r && e.col == c) best = std::min(best, e.cost);
    }
    EXPECT_TRUE(std::isfinite(best)) << "row " << r << " assigned to a column without an edge";
    total += best;
    ++matched;
  }
  return total + unmatched * (rows - matched) + unmatched * (cols - matched);
}

double BruteForce(int rows, int cols, const std::vector<AssignmentEdge>& edges, double unmatched) {
  std::vector<int> assignment(rows, -1);
  std::vector<char> used(cols, 0);
  double best = std::numeric_limits<double>::infinity();
  std::function<void(int)> go = [&](int r) {
    if (r == rows) {
      double total = 0.0;
      int matched = 0;
      for (int i = 0; i < rows; ++i) {
        if (assignment[i] < 0) continue;
        double c = std::numeric_limits<double>::infinity();
        for (const AssignmentEdge& e : edges) {
          if (e.row == i && e.col == assignment[i]) c = std::min(c, e.cost);
        }
        total += c;
        ++matched;
      }
      best = std::min(best, total + unmatched * (rows + cols - 2 * matched));
      return;
    }
    assignment[r] = -1;
    go(r + 1);
    for (const AssignmentEdge& e : edges) {
      if (e.row != r || used[e.col]) continue;
      used[e.col] = 1;
      assignment[r] = e.col;
      go(r + 1);
      used[e.col] = 0;
      assignment[r] = -1;
    }
  };
  go(0);
  return best;
}

TEST(Assignment, MatchesBruteForceOnRandomProblems) {
  std::mt19937_64 rng(42);  // seed 42: 300 problems up to 6 x 6
  for (int trial = 0; trial < 300; ++trial) {
    const int rows = 1 + static_cast<int>(rng() % 6), cols = 1 + static_cast<int>(rng() % 6);
    const double unmatched = 0.5 + static_cast<double>(rng() % 100) / 50.0;
    std::vector<AssignmentEdge> edges;
    for (int r = 0; r < rows; ++r) {
      for (int c = 0; c < cols; ++c) {
        if (rng() % 3 == 0) continue;  // sparse
        edges.push_back({r, c, static_cast<double>(rng() % 1000) / 200.0});
      }
    }
    const std::vector<int> solution = SolveAssignment(rows, cols, edges, unmatched);
    ASSERT_EQ(static_cast<int>(solution.size()), rows);
    EXPECT_NEAR(Cost(rows, cols, edges, unmatched, solution),
                BruteForce(rows, cols, edges, unmatched), 1e-9)
        << "trial " << trial;
  }
}

TEST(Assignment, GlobalBeatsGreedy) {
  // Track 0 at x = 0 and track 1 at x = 10; grains at x = 6 (from track 0) and (10, 5) (from
  // track 1). Greedy gives grain 0 to track 1 (distance 4) and leaves track 0 out of reach;
  // the optimum is 0 -> 0 (36) and 1 -> 1 (25).
  const std::vector<AssignmentEdge> edges = {{0, 0, 36.0}, {1, 0, 16.0}, {1, 1, 25.0}};
  AssignmentStats stats;
  const std::vector<int> s = SolveAssignment(2, 2, edges, 0.5 * 49.0, &stats);
  EXPECT_EQ(s[0], 0);
  EXPECT_EQ(s[1], 1);
  EXPECT_EQ(stats.components, 1);
  EXPECT_EQ(stats.hungarian_components, 1);
  EXPECT_EQ(stats.largest_component, 4);
}

TEST(Assignment, EdgesDearerThanTwoUnmatchedAreIgnored) {
  const std::vector<int> s = SolveAssignment(1, 1, {{0, 0, 10.0}}, 5.0);
  EXPECT_EQ(s[0], -1);
  EXPECT_EQ(SolveAssignment(1, 1, {{0, 0, 9.99}}, 5.0)[0], 0);
}

TEST(Assignment, EmptyAndBadInput) {
  EXPECT_TRUE(SolveAssignment(0, 0, {}, 1.0).empty());
  EXPECT_EQ(SolveAssignment(3, 0, {}, 1.0), std::vector<int>(3, -1));
  EXPECT_THROW(SolveAssignment(1, 1, {{0, 1, 1.0}}, 1.0), std::invalid_argument);
  EXPECT_THROW(SolveAssignment(1, 1, {{0, 0, -1.0}}, 1.0), std::invalid_argument);
  EXPECT_THROW(SolveAssignment(1, 1, {{0, 0, 1.0}}, 0.0), std::invalid_argument);
}

}  // namespace
}  // namespace fringe
