// The G^2 operator sweep (studies/g2_operator_sweep.h): Spearman's rank correlation against its
// closed forms, and a small sweep's table shape and physics. No timings.
#include "studies/g2_operator_sweep.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <stdexcept>

namespace fringe {
namespace {

TEST(Spearman, ClosedForms) {
  // Any increasing map of the same values: 1; a decreasing one: -1.
  const std::vector<double> x = {0.1, 0.5, 2.0, 3.0, 10.0};
  std::vector<double> cube, neg;
  for (double v : x) {
    cube.push_back(v * v * v);
    neg.push_back(-std::exp(v));
  }
  EXPECT_DOUBLE_EQ(SpearmanCorrelation(x, cube), 1.0);
  EXPECT_DOUBLE_EQ(SpearmanCorrelation(x, neg), -1.0);
  // Without ties rho = 1 - 6 sum d^2 / (n (n^2 - 1)): d = (0, -1, 1, 0) gives 1 - 12/60 = 0.8.
  EXPECT_NEAR(SpearmanCorrelation({1, 2, 3, 4}, {10, 30, 20, 40}), 0.8, 1e-12);
  // Ties take their mean rank: ranks of (5, 6, 7, 8, 7) are (1, 2, 3.5, 5, 3.5), whose Pearson
  // correlation with (1..5) is 8 / sqrt(10 x 9.5).
  EXPECT_NEAR(SpearmanCorrelation({1, 2, 3, 4, 5}, {5, 6, 7, 8, 7}), 8.0 / std::sqrt(95.0), 1e-12);
  EXPECT_EQ(SpearmanCorrelation({1, 2, 3}, {4, 4, 4}), 0.0);  // constant: no ranking
  EXPECT_THROW(SpearmanCorrelation({1, 2}, {1, 2, 3}), std::invalid_argument);
  EXPECT_THROW(SpearmanCorrelation({1}, {1}), std::invalid_argument);
}

TEST(G2OperatorSweep, OptionsCheckNamesTheField) {
  G2OperatorSweepOptions o;
  o.disks = 3;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = {};
  o.conditions = {"foggy"};
  try {
    o.Check();
    ADD_FAILURE() << "accepted foggy";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("conditions = foggy"), std::string::npos) << e.what();
  }
}

// Ten 4-contact disks (seeds 1-10) per condition, clean and strong noise: every operator gets
// its row; on clean renders each ranks the load almost perfectly (over N0 0.2-6, a factor 30 in
// load, inside the monotone part of the response; only the contact configurations scatter it).
TEST(G2OperatorSweep, SmallSweepShapeAndPhysics) {
  G2OperatorSweepOptions o;
  o.disks = 10;
  o.conditions = {"clean", "noise_0.05"};
  const G2OperatorSweepResult r = RunG2OperatorSweep(o);
  const std::vector<GradientOperator>& ops = AllGradientOperators();
  ASSERT_EQ(r.conditions.size(), 2u);
  ASSERT_EQ(r.rows.size(), 2 * ops.size());
  for (size_t c = 0; c < 2; ++c) {
    std::multiset<int> spearman_ranks, scatter_ranks;
    for (size_t k = 0; k < ops.size(); ++k) {
      const G2OperatorRow& row = r.rows[c * ops.size() + k];
      const std::string where = row.condition + " " + ToString(row.op);
      EXPECT_EQ(row.condition, r.conditions[c].name);
      EXPECT_EQ(row.op, ops[k]);
      EXPECT_EQ(row.disks, 10);
      EXPECT_GE(row.linear_disks, 3) << where;  // N0 0.6-3 of the 0.2-6 schedule
      EXPECT_GE(row.spearman, -1.0) << where;
      EXPECT_LE(row.spearman, 1.0) << where;
      EXPECT_GT(row.slope, 0.0) << where;  // G^2 rises with the load
      EXPECT_GE(row.linear_rel_rms, 0.0) << where;
      if (row.condition == "clean") {
        EXPECT_GT(row.spearman, 0.9) << where;
      }
      spearman_ranks.insert(row.spearman_rank);
      scatter_ranks.insert(row.scatter_rank);
    }
    // Competition ranks: the best has rank 1 and no rank exceeds the number of operators.
    EXPECT_EQ(*spearman_ranks.begin(), 1);
    EXPECT_EQ(*scatter_ranks.begin(), 1);
    EXPECT_LE(*spearman_ranks.rbegin(), 4);
    EXPECT_LE(*scatter_ranks.rbegin(), 4);
  }
  const std::string md = G2OperatorMarkdown(r);
  for (GradientOperator op : ops) EXPECT_NE(md.find(ToString(op)), std::string::npos) << md;
  const nlohmann::json j = G2OperatorToJson(r);
  EXPECT_EQ(j["schema"], "fringe.bench_g2_operators/1");
  EXPECT_EQ(j["rows"].size(), r.rows.size());
}

}  // namespace
}  // namespace fringe
