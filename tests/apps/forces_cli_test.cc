// fringe forces as a user meets it: a rendered scene fitted back from its polarized image (the
// fitted scene redraws, the CSV and the per-grain report agree), and bad inputs that exit 1 with
// one line naming the file and field and leave nothing behind.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>

#include "imaging/image_io.h"
#include "imaging/step_detector.h"
#include "imaging/synthetic/effects.h"
#include "imaging/synthetic/renderer.h"
#include "imaging/synthetic/scene.h"
#include "imaging/synthetic/sequence.h"
#include "tests/testing/test_util.h"

namespace fringe {
namespace {

using testing::Slurp;

testing::CommandResult Fringe(const std::string& args) {
  return testing::RunCommandLine(std::string(FRINGE_BINARY) + " " + args);
}

TEST(ForcesCli, FitsARenderedSceneBack) {
  testing::TempDir tmp;
  const Scene truth = testing::ThreeGrainsScene();
  WriteImage(tmp.File("polarized.tiff"), RenderScene(truth).polarized);
  Scene guess = truth;
  for (Grain& g : guess.grains) {
    for (Contact& c : g.contacts) c.normal_N = 0.0;
  }
  SaveScene(guess, tmp.File("guess.json"));
  const auto r =
      Fringe("forces --polarized " + tmp.File("polarized.tiff") + " --scene " +
             tmp.File("guess.json") + " --out " + tmp.File("fitted.json") + " --csv " +
             tmp.File("forces.csv") + " --threads 2 --overlay " + tmp.File("overlay.png"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("forces     3 grains, 9 contacts fitted"), std::string::npos) << r.out;
  const Scene fitted = LoadScene(tmp.File("fitted.json"));
  for (size_t i = 0; i < 2; ++i) {
    for (size_t k = 0; k < 3; ++k) {
      EXPECT_NEAR(fitted.grains[i].contacts[k].normal_N, truth.grains[i].contacts[k].normal_N,
                  0.01 * truth.grains[i].contacts[k].normal_N);
    }
  }
  const nlohmann::json report = nlohmann::json::parse(Slurp(tmp.File("fitted.json.fit.json")));
  EXPECT_EQ(report["schema"], "fringe.forces/1");
  ASSERT_EQ(report["grains"].size(), 3u);
  const auto& flags = report["grains"][2]["flags"];
  EXPECT_NE(std::find(flags.begin(), flags.end(), "unloaded"), flags.end());
  const std::string csv = Slurp(tmp.File("forces.csv"));
  EXPECT_EQ(csv.rfind("grain_id,contact,angle_rad,partner_id,wall,normal_N,", 0), 0u);
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 10);
  // The overlay: measured, fitted and their difference side by side; the difference is
  // noise about mid-gray.
  const cv::Mat overlay = ReadImage(tmp.File("overlay.png"));
  ASSERT_EQ(overlay.cols, 3 * truth.image.width);
  ASSERT_EQ(overlay.rows, truth.image.height);
  const cv::Scalar mean =
      cv::mean(overlay(cv::Rect(2 * truth.image.width, 0, truth.image.width, truth.image.height)));
  // (+0.008 of full scale, x4: the dark field's noise clipped at 0 reads brighter than its light.)
  EXPECT_NEAR(mean[0], 127.5, 10.0);
  // The fitted scene redraws.
  const auto redraw =
      Fringe("synth render " + tmp.File("fitted.json") + " --out " + tmp.File("re"));
  EXPECT_EQ(redraw.exit_code, 0) << redraw.err;
}

// The PeGS frame (K. E. Daniels, J. E. Kollmer, J. G. Puckett, Rev. Sci. Instrum. 88, 051808
// (2017); tests/data/pegs/pegs_step09-0001.jpg), as a user runs it: detect on the red
// channel, then fit the green channel's fringes from the detected step. No forces ship with the
// frame; what must hold: the contacts the rule confirms (38: tracking's ContactsOnRealFrame; all
// 63 candidates are fitted), the network balanced, and the fitted forces ranked as the grains'
// G^2 ranks them (independent: G^2 is measured by detection, the forces by the fit; 0.96 with
// every candidate, 0.976 with --confirmed-only).
TEST(ForcesCli, FitsTheRealPegsFrameFromItsDetectedStep) {
  const std::string frame = testing::TestDataPath("pegs/pegs_step09-0001.jpg");
  ASSERT_TRUE(std::filesystem::exists(frame)) << "no " << frame;
  testing::TempDir tmp;
  const auto d = Fringe("detect --white " + frame + ":red --polarized " + frame + ":green --out " +
                        tmp.File("grains.json"));
  ASSERT_EQ(d.exit_code, 0) << d.err;
  const auto r = Fringe("forces --polarized " + frame + ":green --grains " +
                        tmp.File("grains.json") + " --out " + tmp.File("fitted.json") +
                        " --threads 2 --overlay " + tmp.File("overlay.png"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::printf("%s", r.out.c_str());
  const nlohmann::json report = nlohmann::json::parse(Slurp(tmp.File("fitted.json.fit.json")));
  EXPECT_EQ(report["guess"]["source"], "rule");
  EXPECT_GE(report["guess"]["confirmed"].get<int>(), 34);
  EXPECT_LE(report["guess"]["confirmed"].get<int>(), 42);
  EXPECT_EQ(report["guess"]["contacts"], report["guess"]["candidates"]);  // every one fitted
  EXPECT_LT(report["network"]["imbalance_after"].get<double>(), 0.1);
  // A consumer camera's JPEG: fitted in linear light through the sRGB curve, with the frame's
  // own light level (its green channel peaks near 0.27 of full scale once linear).
  EXPECT_EQ(report["camera_response"]["used"], "srgb");
  const double light = report["light_level_from_image"].get<double>();
  EXPECT_GT(light, 0.1);
  EXPECT_LT(light, 0.35);
  // Spearman rank correlation of each grain's sum F_n / R and its G^2.
  const nlohmann::json grains = nlohmann::json::parse(Slurp(tmp.File("grains.json")));
  std::map<int, double> g2;
  for (const auto& g : grains["grains"]) g2[g["id"].get<int>()] = g["g2"].get<double>();
  const Scene fitted = LoadScene(tmp.File("fitted.json"));
  std::vector<double> load, measured;
  for (const Grain& g : fitted.grains) {
    double sum = 0.0;
    for (const Contact& c : g.contacts) sum += c.normal_N;
    load.push_back(sum / g.radius_px);
    measured.push_back(g2.at(g.id));
  }
  auto ranks = [](const std::vector<double>& v) {
    std::vector<size_t> order(v.size());
    for (size_t i = 0; i < v.size(); ++i) order[i] = i;
    std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return v[a] < v[b]; });
    std::vector<double> rank(v.size());
    for (size_t k = 0; k < order.size(); ++k) rank[order[k]] = static_cast<double>(k);
    return rank;
  };
  const std::vector<double> a = ranks(load), b = ranks(measured);
  double num = 0.0, da = 0.0, db = 0.0;
  const double mean = (a.size() - 1) / 2.0;
  for (size_t i = 0; i < a.size(); ++i) {
    num += (a[i] - mean) * (b[i] - mean);
    da += (a[i] - mean) * (a[i] - mean);
    db += (b[i] - mean) * (b[i] - mean);
  }
  const double spearman = num / std::sqrt(da * db);
  std::printf("pegs forces: %zu grains, Spearman(sum F_n / R, G^2) = %.3f\n", fitted.grains.size(),
              spearman);
  EXPECT_EQ(fitted.grains.size(), 29u);
  EXPECT_GT(spearman, 0.9);
  EXPECT_TRUE(std::filesystem::exists(tmp.File("overlay.png")));
}

TEST(ForcesCli, BadInputsFailWithOneLineAndWriteNothing) {
  testing::TempDir tmp;
  const Scene truth = testing::ThreeGrainsScene();
  WriteImage(tmp.File("polarized.tiff"), RenderScene(truth).polarized);
  SaveScene(truth, tmp.File("guess.json"));
  Scene outside = truth;
  outside.grains[0].x_px = 500;
  outside.allow_unbalanced = true;
  SaveScene(outside, tmp.File("outside.json"));
  Scene no_polarized = truth;
  no_polarized.polarized.reset();
  no_polarized.white = WhiteImageSpec{};
  SaveScene(no_polarized, tmp.File("nopol.json"));
  testing::Spit(tmp.File("bad.json"), "{\"forces\": {\"sampling\": 20}}");
  Scene small = truth;
  small.image.width = 100;
  for (Grain& g : small.grains) g.x_px = std::min(g.x_px, 60.0);
  small.grains.resize(1);
  SaveScene(small, tmp.File("small.json"));
  // A detected step and a contacts table naming a grain it does not have.
  StepResult step;
  step.grains = TrueGrainRecords(truth);
  testing::Spit(tmp.File("grains.json"), GrainsToJson(step, StepOptions{}, nullptr).dump());
  testing::Spit(tmp.File("contacts.csv"),
                "step,grain_a,grain_b,wall,confirmed,gap_px\n0,10,11,,1,0\n0,11,99,,1,0\n");
  struct Case {
    std::string args, names;
  };
  const std::string img = " --polarized " + tmp.File("polarized.tiff");
  const std::string out = " --out " + tmp.File("out.json");
  for (const Case& c : {
           Case{"forces --polarized " + tmp.File("missing.tiff") + " --scene " +
                    tmp.File("guess.json") + out,
                "missing.tiff"},
           Case{"forces" + img + " --scene " + tmp.File("outside.json") + out, "grain 10"},
           Case{"forces" + img + " --scene " + tmp.File("nopol.json") + out, "polarized"},
           Case{"forces" + img + " --scene " + tmp.File("small.json") + out, "image.width"},
           Case{"forces" + img + " --scene " + tmp.File("guess.json") + out + " --config " +
                    tmp.File("bad.json"),
                "ForceFitOptions.sampling = 20"},
           Case{"forces" + img + " --scene " + tmp.File("guess.json") + out + " --threads 0x",
                "threads"},
           Case{"forces" + img + out, "--scene"},
           Case{"forces" + img + " --scene " + tmp.File("guess.json") + out + " --contacts " +
                    tmp.File("contacts.csv"),
                "--grains"},
           Case{"forces" + img + " --grains " + tmp.File("grains.json") + out + " --contacts " +
                    tmp.File("contacts.csv"),
                "contacts.csv: line 3, column 'grain_b'"},
       }) {
    const auto r = Fringe(c.args);
    EXPECT_NE(r.exit_code, 0) << c.args;
    EXPECT_NE(r.err.find(c.names), std::string::npos) << c.args << "\n" << r.err;
    EXPECT_FALSE(std::filesystem::exists(tmp.File("out.json"))) << c.args;
    EXPECT_FALSE(std::filesystem::exists(tmp.File("out.json.fit.json"))) << c.args;
  }
}

}  // namespace
}  // namespace fringe
