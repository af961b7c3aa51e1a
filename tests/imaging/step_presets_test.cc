// Named presets of the step options (StepOptionsPreset), the `--config NAME` of fringe detect.
#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

#include "imaging/step_detector.h"

namespace fringe {
namespace {

TEST(StepOptionsPreset, DefaultIsTheDefaults) {
  EXPECT_EQ(StepOptionsToJson(StepOptionsPreset("default")), StepOptionsToJson(StepOptions()));
}

TEST(StepOptionsPreset, FastIsValidAndCheaperWhereItPays) {
  const StepOptions fast = StepOptionsPreset("fast");
  EXPECT_NO_THROW(fast.Check());
  const StepOptions base;
  // G2 and orientation differ from the defaults, in the cheaper direction.
  // The centres keep the defaults (no centre knob saved time without losing accuracy or grains).
  EXPECT_EQ(DetectOptionsToJson(fast.centres), DetectOptionsToJson(base.centres));
  EXPECT_LT(fast.g2.noise_max_samples, base.g2.noise_max_samples);
  EXPECT_LT(fast.orientation.refine_iterations, base.orientation.refine_iterations);
  // A preset round-trips through the JSON a run records.
  EXPECT_EQ(StepOptionsToJson(StepOptionsFromJson(StepOptionsToJson(fast), "fast")),
            StepOptionsToJson(fast));
}

TEST(StepOptionsPreset, NamesAndUnknownNames) {
  EXPECT_EQ(StepOptionsPresetNames(), (std::vector<std::string>{"default", "fast"}));
  for (const std::string& name : StepOptionsPresetNames()) EXPECT_TRUE(IsStepOptionsPreset(name));
  for (const char* other : {"", "Fast", "fast.json", "./fast"}) {
    EXPECT_FALSE(IsStepOptionsPreset(other)) << other;
  }
  try {
    StepOptionsPreset("turbo");
    ADD_FAILURE() << "accepted 'turbo'";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()), "unknown preset 'turbo' (known: default, fast)");
  }
}

}  // namespace
}  // namespace fringe
