// The forces fit of one image through the library: a rendered scene fitted back from its
// polarized image (the forces it was drawn with), a Brazilian disk fitted from a detected step's
// grains and a contacts table (the diametral load it was drawn with), the contacts table read as
// `fringe track` writes it, and bad input refused naming the field or file with nothing written.
#include "pipeline/forces_run.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "imaging/image_io.h"
#include "imaging/synthetic/calibration_scenes.h"
#include "imaging/synthetic/effects.h"
#include "imaging/synthetic/renderer.h"
#include "imaging/synthetic/scene.h"
#include "imaging/synthetic/sequence.h"
#include "tests/testing/test_util.h"

namespace fringe {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::Slurp;
using testing::Spit;

// The fit against the renderer's own forward model recovers a force to well under 1 % at the
// rig's noise (forces/contact_forces_test.cc); 1 % is the bound the command's tests use.
constexpr double kForceRelTol = 0.01;

TEST(ForcesRun, FitsARenderedSceneBackToItsForces) {
  testing::TempDir tmp;
  const Scene truth = testing::ThreeGrainsScene();
  WriteImage(tmp.File("polarized.tiff"), RenderScene(truth).polarized);
  Scene guess = truth;
  for (Grain& g : guess.grains) {
    for (Contact& c : g.contacts) c.normal_N = 0.0;
  }
  SaveScene(guess, tmp.File("guess.json"));
  ForcesRunOptions o;
  o.polarized = tmp.File("polarized.tiff");
  o.scene = tmp.File("guess.json");
  o.out = tmp.File("fitted.json");
  o.csv = tmp.File("forces.csv");
  o.threads = 2;
  const ForcesRunSummary s = FitForcesFromFiles(o);
  EXPECT_EQ(s.grains, 3);
  EXPECT_EQ(s.contacts, 9);
  EXPECT_GE(s.flagged, 1);  // the unloaded grain
  EXPECT_EQ(s.threads, 2);
  EXPECT_EQ(s.written, (std::vector<std::string>{o.out, o.out + ".fit.json", o.csv}));
  const Scene fitted = LoadScene(o.out);
  for (size_t i = 0; i < 2; ++i) {
    for (size_t k = 0; k < 3; ++k) {
      const double f = truth.grains[i].contacts[k].normal_N;
      EXPECT_NEAR(fitted.grains[i].contacts[k].normal_N, f, kForceRelTol * f);
    }
  }
  const std::string csv = Slurp(o.csv);
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 1 + 9);  // header, a row a side
}

TEST(ForcesRun, FitsABrazilianDiskFromItsGrainsAndContactsTable) {
  testing::TempDir tmp;
  constexpr double kForceN = 0.5;
  const Scene truth = BrazilianDiskScene(kForceN, 30.0, 80);
  WriteImage(tmp.File("polarized.tiff"), RenderScene(truth).polarized);
  Spit(tmp.File("grains.json"), TrueGrainsJson(truth, "truth").dump());
  // The diametral pair as walls (top: -pi/2, bottom: pi/2), and a row the G2 did not confirm,
  // which the guess leaves out.
  Spit(tmp.File("contacts.csv"),
       "step,grain_a,grain_b,wall,confirmed\n0,0,-1,y_top,1\n0,0,-1,y_bottom,1\n"
       "0,0,-1,x_left,0\n");
  ForcesRunOptions o;
  o.polarized = tmp.File("polarized.tiff");
  o.grains = tmp.File("grains.json");
  o.contacts = tmp.File("contacts.csv");
  o.px_per_mm = truth.image.px_per_mm;
  o.out = tmp.File("fitted.json");
  const ForcesRunSummary s = FitForcesFromFiles(o);
  EXPECT_EQ(s.grains, 1);
  EXPECT_EQ(s.contacts, 2);
  const Scene fitted = LoadScene(o.out);
  ASSERT_EQ(fitted.grains.size(), 1u);
  ASSERT_EQ(fitted.grains[0].contacts.size(), 2u);
  for (const Contact& c : fitted.grains[0].contacts) {
    EXPECT_NEAR(c.normal_N, kForceN, kForceRelTol * kForceN);
  }
  const json report = json::parse(Slurp(o.out + ".fit.json"));
  EXPECT_EQ(report["guess"]["source"], o.contacts);
  EXPECT_EQ(report["guess"]["contacts"], 2);
  EXPECT_EQ(report["guess"]["px_per_mm_from"], "--px-per-mm");
}

TEST(ForcesRun, AContactsTableOfSeveralStepsNeedsItsStep) {
  testing::TempDir tmp;
  std::vector<GrainRecord> grains(3);
  for (int i = 0; i < 3; ++i) grains[i].id = 7 + i;
  Spit(tmp.File("contacts.csv"),
       "step,grain_a,grain_b,wall,confirmed\n0,7,8,,1\n0,8,-1,x_right,1\n1,7,9,,1\n1,9,-1,y_top,"
       "0\n");
  EXPECT_THROW(ReadContactGuess(tmp.File("contacts.csv"), grains, -1), std::runtime_error);
  const std::vector<ContactGuess> zero = ReadContactGuess(tmp.File("contacts.csv"), grains, 0);
  ASSERT_EQ(zero.size(), 2u);
  EXPECT_EQ(zero[0].a, 0);  // indices into `grains`, not ids
  EXPECT_EQ(zero[0].b, 1);
  EXPECT_EQ(zero[1].a, 1);
  EXPECT_EQ(zero[1].b, -1);
  EXPECT_EQ(zero[1].wall, Wall::kRight);
  const std::vector<ContactGuess> one = ReadContactGuess(tmp.File("contacts.csv"), grains, 1);
  ASSERT_EQ(one.size(), 1u);  // the unconfirmed wall row is left out
  EXPECT_EQ(one[0].b, 2);
  Spit(tmp.File("bad.csv"), "grain_a,grain_b\n7,99\n");
  try {
    ReadContactGuess(tmp.File("bad.csv"), grains, -1);
    ADD_FAILURE() << "an unknown grain was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("grain_b"), std::string::npos) << e.what();
  }
}

TEST(ForcesRun, BadInputIsRefusedAndNothingIsWritten) {
  testing::TempDir tmp;
  const Scene truth = testing::ThreeGrainsScene();
  WriteImage(tmp.File("polarized.tiff"), RenderScene(truth).polarized);
  SaveScene(truth, tmp.File("guess.json"));
  ForcesRunOptions good;
  good.polarized = tmp.File("polarized.tiff");
  good.scene = tmp.File("guess.json");
  good.out = tmp.File("out.json");
  using Case = testing::OptionsCheckCase<ForcesRunOptions>;
  for (const Case& c : std::vector<Case>{
           {"no image", [](ForcesRunOptions& o) { o.polarized.clear(); }, "polarized"},
           {"no output", [](ForcesRunOptions& o) { o.out.clear(); }, "out"},
           {"negative scale", [](ForcesRunOptions& o) { o.px_per_mm = -1; }, "px_per_mm"},
       }) {
    ForcesRunOptions o = good;
    c.mutate(o);
    testing::ExpectCheckNamesField(o, "ForcesRunOptions", c);
  }
  ForcesRunOptions no_guess = good;
  no_guess.scene.clear();
  ForcesRunOptions contacts_without_grains = good;
  contacts_without_grains.contacts = tmp.File("contacts.csv");
  Scene small = truth;
  small.image.width = 100;
  SaveScene(small, tmp.File("small.json"));
  ForcesRunOptions wrong_size = good;
  wrong_size.scene = tmp.File("small.json");
  for (const auto& [o, names] :
       std::vector<std::pair<ForcesRunOptions, std::string>>{{no_guess, "--scene"},
                                                             {contacts_without_grains, "--grains"},
                                                             {wrong_size, "image.width"}}) {
    try {
      FitForcesFromFiles(o);
      ADD_FAILURE() << names;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(names), std::string::npos) << e.what();
    }
    EXPECT_FALSE(fs::exists(good.out)) << names;
    EXPECT_FALSE(fs::exists(good.out + ".fit.json")) << names;
  }
}

}  // namespace
}  // namespace fringe
