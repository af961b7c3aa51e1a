// The forces stage of the accuracy sweep (studies/accuracy_sweep.h), run through the library on
// the small scene in quick mode (the default and sampling 1, each of 20 grains fitted once per row,
// ~6 s): its rows, their errors against the packing's physical forces, and the per-grain time. The
// packing (seed 1), the noise (seed 1) and the grain subset (seed 1) are seeded, so the errors are
// repeatable numbers; no assertion depends on the times beyond their being positive.
#include "studies/accuracy_sweep.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

namespace fringe {
namespace {

// The force fit's targets: median relative normal-force error <= 1 %, 90th percentile <= 5 %. The
// small scene's 20 grains (76 contacts scored) give 0.03 % and 0.1 % at the default (README
// "Accuracy and speed", forces): a fit in a wrong basin, a forward model off by the blur or a
// contact scored against another's truth errs by tens of %.
constexpr double kDefaultNormalMedian = 0.01;
constexpr double kDefaultNormalP90 = 0.05;
// The packing is frictionless: a fitted tangential force is noise, measured at 0.03 % of the
// normal; the 1 % target on the normal error bounds it too.
constexpr double kDefaultTangentialMedian = 0.01;
// sampling 1, the cheap end of the knob, measured 0.06 %: the same target.
constexpr double kAnyRowNormalMedian = 0.01;

double Metric(const SweepRow& row, const std::string& name) {
  for (const auto& m : row.metrics) {
    if (m.first == name) return m.second;
  }
  ADD_FAILURE() << row.config << " has no metric " << name;
  return NAN;
}

TEST(AccuracySweep, ForcesStageOnTheSmallScene) {
  AccuracySweepOptions o;
  o.size = BenchSize::kSmall;
  o.stages = {"forces"};
  o.quick = true;
  o.runs = 1;
  const AccuracySweepResult result = RunAccuracySweep(o);

  ASSERT_TRUE(result.scene.contains("forces")) << result.scene.dump(1);
  const nlohmann::json& f = result.scene["forces"];
  EXPECT_EQ(f["grains"], 20) << f.dump(1);
  EXPECT_GE(f["contacts_scored"].get<int>(), 40) << f.dump(1);  // ~3 a grain

  std::vector<const SweepRow*> rows;
  for (const SweepRow& r : result.rows) {
    EXPECT_EQ(r.stage, "forces") << r.config;
    rows.push_back(&r);
  }
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0]->config, "default");
  EXPECT_EQ(rows[1]->config, "sampling=1");
  for (const SweepRow* r : rows) {
    EXPECT_EQ(r->error_name, "normal_rel_median") << r->config;
    EXPECT_DOUBLE_EQ(r->error, Metric(*r, "normal_rel_median")) << r->config;
    EXPECT_TRUE(std::isfinite(r->error) && r->error > 0.0) << r->config;
    EXPECT_LT(r->error, kAnyRowNormalMedian) << r->config;
    EXPECT_GE(Metric(*r, "normal_rel_p90"), r->error) << r->config;
    EXPECT_EQ(Metric(*r, "contacts_scored"), f["contacts_scored"].get<double>()) << r->config;
    const double flagged = Metric(*r, "flagged_share");
    EXPECT_TRUE(flagged >= 0.0 && flagged <= 1.0) << r->config;
    ASSERT_EQ(r->times_s.size(), 1u) << r->config;
    EXPECT_GT(r->time_s, 0.0) << r->config;
    EXPECT_NEAR(Metric(*r, "cpu_ms_per_grain"), 1e3 * r->time_s / 20, 1e-9) << r->config;
  }
  const SweepRow& d = *rows[0];
  EXPECT_LT(d.error, kDefaultNormalMedian);
  EXPECT_LT(Metric(d, "normal_rel_p90"), kDefaultNormalP90);
  EXPECT_LT(Metric(d, "tangential_rel_median"), kDefaultTangentialMedian);
  EXPECT_TRUE(d.on_front || rows[1]->on_front);

  const std::string md = StageMarkdown(result, "forces");
  EXPECT_NE(md.find("### Contact forces"), std::string::npos) << md;
  EXPECT_NE(md.find("cpu_ms_per_grain"), std::string::npos) << md;
  const nlohmann::json json = AccuracyToJson(result);
  ASSERT_EQ(json["rows"].size(), 2u);
  EXPECT_EQ(json["rows"][0]["stage"], "forces");
}

TEST(AccuracySweep, ForcesIsAStage) {
  const std::vector<std::string>& stages = AccuracyStages();
  EXPECT_NE(std::find(stages.begin(), stages.end(), "forces"), stages.end());
  AccuracySweepOptions o;
  o.stages = {"forces"};
  EXPECT_NO_THROW(o.Check());
}

}  // namespace
}  // namespace fringe
