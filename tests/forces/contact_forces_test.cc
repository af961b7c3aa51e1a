// Contact forces from the fringes: fitted against renders of known loads with the
// rig's optics (blur 1 px, noise 0.02, 16-bit), true centres, radii and contact angles given.
#include "forces/contact_forces.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <random>
#include <set>

#include "forces/scene_guess.h"
#include "imaging/image_io.h"
#include "imaging/step_detector.h"
#include "imaging/synthetic/crowded_frame.h"
#include "imaging/synthetic/effects.h"
#include "imaging/synthetic/renderer.h"
#include "tracking/contacts.h"

namespace fringe {
namespace {

constexpr double kPi = 3.14159265358979323846;

// A scene of one grain of radius r at the centre of a w x w image with the rig's optics.
Scene OneGrain(double r, const std::vector<Contact>& contacts) {
  Scene s;
  const int w = static_cast<int>(2 * r + 24);
  s.image.width = w;
  s.image.height = w;
  s.image.px_per_mm = 9.4;
  s.polarized = PolarizedImageSpec{};
  s.polarized->bit_depth = 16;
  Grain g;
  g.id = 1;
  g.x_px = 0.5 * w + 0.3;
  g.y_px = 0.5 * w - 0.2;
  g.radius_px = r;
  g.contacts = contacts;
  s.grains.push_back(g);
  s.effects = BlurThenNoise(1.0, 0.02, 7);
  return s;
}

double Relative(double fitted, double truth) { return std::abs(fitted - truth) / truth; }

double Quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(q * (v.size() - 1))];
}

// Brazilian disk (docs/physics.md, "Stress in a disk under point loads"): two opposite normal loads
// F; N at the centre is 8F/(pi D f).
TEST(ContactForces, BrazilianDiskRecoversItsLoad) {
  for (double f : {0.05, 0.2, 0.8, 2.0}) {
    Contact a, b;
    a.angle_rad = 0.3;
    b.angle_rad = 0.3 + kPi;
    a.normal_N = b.normal_N = f;
    const Scene s = OneGrain(30, {a, b});
    const cv::Mat image = RenderScene(s).polarized;
    const GrainForceFit fit = FitGrainForces(image, s, 0, ForceFitOptions{});
    const double d_m = 60 / 9.4e3;
    std::printf(
        "F %.2f N (centre order %.2f): fitted %.5f / %.5f N, tangential %.5f / %.5f, "
        "chi2 %.2f, %d iterations\n",
        f, 8 * f / (kPi * d_m * 700), fit.contacts[0].normal_N, fit.contacts[1].normal_N,
        fit.contacts[0].tangential_N, fit.contacts[1].tangential_N, fit.chi2, fit.iterations);
    for (int k = 0; k < 2; ++k) {
      const ContactForceFit& c = fit.contacts[k];
      EXPECT_GT(c.normal_se_N, 0.0);
      // Within 3 standard errors always; a load of 0.05 N (0.03 fringes at the centre, a signal
      // below the noise) is known only to its standard error of a few per cent.
      EXPECT_LT(std::abs(c.normal_N - f), 3 * c.normal_se_N + 1e-4 * f) << f;
      EXPECT_LT(std::abs(c.tangential_N), 3 * c.tangential_se_N + 1e-3 * f) << f;
      if (f >= 0.2) {
        EXPECT_LT(Relative(c.normal_N, f), 0.01) << f;
        EXPECT_LT(c.normal_se_N, 0.01 * f) << f;
      }
    }
    EXPECT_TRUE(fit.flags.empty()) << fit.flags.front();
    EXPECT_LT(fit.chi2, 1.3);
  }
}

// Random balanced loads on a grain's contact angles: normal forces log-uniform over 20x,
// tangential up to 0.7 x the normal, projected onto sum f = 0 and sum F_t = 0.
bool BalancedLoads(std::mt19937* rng, std::vector<Contact>* contacts, double scale) {
  const int n = static_cast<int>(contacts->size());
  if (n < 3) return false;
  Eigen::MatrixXd a(3, 2 * n);
  for (int k = 0; k < n; ++k) {
    const double ca = std::cos((*contacts)[k].angle_rad), sa = std::sin((*contacts)[k].angle_rad);
    a(0, 2 * k) = -ca;
    a(1, 2 * k) = -sa;
    a(2, 2 * k) = 0;
    a(0, 2 * k + 1) = -sa;
    a(1, 2 * k + 1) = ca;
    a(2, 2 * k + 1) = 1;
  }
  const Eigen::MatrixXd projector =
      Eigen::MatrixXd::Identity(2 * n, 2 * n) - a.transpose() * (a * a.transpose()).inverse() * a;
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int attempt = 0; attempt < 500; ++attempt) {
    Eigen::VectorXd y(2 * n);
    for (int k = 0; k < n; ++k) {
      y[2 * k] = scale * std::pow(20.0, u(*rng) - 1.0);
      y[2 * k + 1] = (2 * u(*rng) - 1) * 0.7 * y[2 * k];
    }
    const Eigen::VectorXd x = projector * y;
    double lo = 1e300, hi = 0;
    bool ok = true;
    for (int k = 0; k < n && ok; ++k) {
      ok = x[2 * k] > 0 && std::abs(x[2 * k + 1]) <= 0.7 * x[2 * k];
      lo = std::min(lo, x[2 * k]);
      hi = std::max(hi, x[2 * k]);
    }
    if (!ok || hi > 20 * lo) continue;
    for (int k = 0; k < n; ++k) {
      (*contacts)[k].normal_N = x[2 * k];
      (*contacts)[k].tangential_N = x[2 * k + 1];
    }
    return true;
  }
  return false;
}

// A jammed crowded frame (grains cut by the edges, 3-6 contacts each), r 20/25 px, 480 x 360,
// with the rig's optics, dark field.
CrowdedFrameOptions PackingOptions(double pressure, std::uint64_t seed) {
  CrowdedFrameOptions o;
  o.width_px = 480;
  o.height_px = 360;
  o.small_radius_px = 20;
  o.large_radius_px = 25;
  o.small_per_large = 3.3;
  o.phi_in_view = 0.86;
  o.loaded = true;
  o.pressure_N_per_m = pressure;
  o.seed = seed;
  o.white = false;
  o.polarized = true;
  o.bit_depth = 16;
  o.blur_sigma_px = 1.0;
  o.noise_sigma = 0.02;
  return o;
}

bool WhollyInView(const Grain& g, const Scene& s) {
  return g.x_px > g.radius_px + 2 && g.y_px > g.radius_px + 2 &&
         g.x_px < s.image.width - g.radius_px - 2 && g.y_px < s.image.height - g.radius_px - 2;
}

// Only grains wholly in view, loaded, with two contacts or more keep their contacts (to fit).
void KeepFittable(Scene* scene) {
  for (Grain& g : scene->grains) {
    if (!WhollyInView(g, *scene) || g.contacts.size() < 2 || !g.Loaded()) g.contacts.clear();
  }
}

// A crowded frame's geometry (grains cut by the edges, 3-6 contacts each) with every grain given
// its own random balanced loads, tangential included (each grain is fitted alone here, so the
// two sides of a contact need not agree).
struct LoadedFrame {
  Scene scene;
  std::vector<size_t> fitted;  // grains with balanced random loads, wholly in view
};

LoadedFrame RandomLoadFrame(std::uint64_t seed) {
  const CrowdedFrameOptions o = PackingOptions(100, seed);
  LoadedFrame f;
  f.scene = CrowdedFrameScene(o);
  std::mt19937 rng(static_cast<unsigned>(seed));
  for (size_t i = 0; i < f.scene.grains.size(); ++i) {
    Grain& g = f.scene.grains[i];
    const bool inside = WhollyInView(g, f.scene);
    // Up to 3 fringes at the centre at the scale of 0.4 N on r 20 px.
    if (BalancedLoads(&rng, &g.contacts, 0.4)) {
      if (inside) f.fitted.push_back(i);
    } else {
      for (Contact& c : g.contacts) c.normal_N = c.tangential_N = 0.0;
    }
  }
  return f;
}

TEST(ContactForces, NormalAndTangentialLoadsOnAFrame) {
  std::vector<double> normal, tangential;
  int grains = 0, flagged = 0, within_3se = 0;
  for (std::uint64_t seed : {3u}) {
    const LoadedFrame f = RandomLoadFrame(seed);
    const cv::Mat image = RenderScene(f.scene).polarized;
    ForceFitOptions o;
    o.threads = 2;
    Scene only = f.scene;
    for (size_t i = 0; i < only.grains.size(); ++i) {
      if (std::find(f.fitted.begin(), f.fitted.end(), i) == f.fitted.end())
        only.grains[i].contacts.clear();
    }
    const std::vector<GrainForceFit> fits = FitForces(image, only, o);
    for (const GrainForceFit& fit : fits) {
      const Grain& g = f.scene.grains[fit.grain_index];
      ++grains;
      flagged += !fit.flags.empty();
      for (size_t k = 0; k < g.contacts.size(); ++k) {
        normal.push_back(Relative(fit.contacts[k].normal_N, g.contacts[k].normal_N));
        within_3se += std::abs(fit.contacts[k].normal_N - g.contacts[k].normal_N) <=
                      3 * fit.contacts[k].normal_se_N;
        tangential.push_back(std::abs(fit.contacts[k].tangential_N - g.contacts[k].tangential_N) /
                             g.contacts[k].normal_N);
      }
    }
  }
  std::printf(
      "%d grains, %zu contacts (%d flagged): normal relative error median %.4f, 90th %.4f, "
      "worst %.3f; tangential error / normal median %.4f, 90th %.4f\n",
      grains, normal.size(), flagged, Quantile(normal, 0.5), Quantile(normal, 0.9),
      Quantile(normal, 1.0), Quantile(tangential, 0.5), Quantile(tangential, 0.9));
  const double honest = static_cast<double>(within_3se) / normal.size();
  std::printf("normal forces within 3 standard errors of the truth: %.3f\n", honest);
  EXPECT_GE(normal.size(), 300u);
  EXPECT_GE(honest, 0.9);
  EXPECT_LE(Quantile(normal, 0.5), 0.01);
  EXPECT_LE(Quantile(normal, 0.9), 0.05);
}

// The network pass on a packing's own forces (every interior contact seen from both sides):
// the two sides agree afterwards, the grains still balance, and the forces come closer to the
// truth than either side alone.
void CheckNetworkPass(const Scene& scene,
                      const Scene& truth,
                      const ForceFitOptions& fo,
                      std::vector<GrainForceFit>* fits) {
  auto errors = [&] {
    std::vector<double> e;
    for (const GrainForceFit& f : *fits) {
      const Grain& g = truth.grains[f.grain_index];
      double top = 0.0;
      for (const Contact& c : g.contacts) top = std::max(top, c.normal_N);
      for (size_t k = 0; k < g.contacts.size(); ++k) {
        if (g.contacts[k].normal_N >= 0.05 * top)
          e.push_back(Relative(f.contacts[k].normal_N, g.contacts[k].normal_N));
      }
    }
    return e;
  };
  const std::vector<double> before = errors();
  const NetworkReport r = ReconcileContacts(scene, fo, fits);
  const std::vector<double> after = errors();
  std::printf(
      "network: %d pairs, %d one-sided; disagreement before %.4f; imbalance %.2g -> %.2g; "
      "median shift %.2f se; error median %.4f -> %.4f, 90th %.4f -> %.4f\n",
      r.pairs, r.one_sided, r.disagreement_before, r.imbalance_before, r.imbalance_after,
      r.median_shift_se, Quantile(before, 0.5), Quantile(after, 0.5), Quantile(before, 0.9),
      Quantile(after, 0.9));
  EXPECT_GT(r.pairs, 100);
  EXPECT_GT(r.disagreement_before, 0.0);
  EXPECT_LT(r.imbalance_after, 0.01);
  EXPECT_LE(Quantile(after, 0.5), Quantile(before, 0.5));
  EXPECT_LE(Quantile(after, 0.9), Quantile(before, 0.9));
  // Both sides of every pair now carry the same forces.
  std::map<std::pair<int, int>, double> seen;
  for (const GrainForceFit& f : *fits) {
    const Grain& g = scene.grains[f.grain_index];
    for (size_t k = 0; k < g.contacts.size(); ++k) {
      const int a = g.id, b = g.contacts[k].partner_id;
      const auto key = std::make_pair(std::min(a, b), std::max(a, b));
      const auto it = seen.find(key);
      if (it == seen.end()) {
        seen[key] = f.contacts[k].normal_N;
      } else {
        EXPECT_NEAR(it->second, f.contacts[k].normal_N, 1e-9 + 1e-9 * it->second);
      }
    }
  }
}

// A frictionless jammed packing's own forces (every contact shared by two grains, normal loads
// only, fitted with tangential on), at 60 and 150 N/m (up to ~5 fringes). Both meet the bounds
// (at 150 N/m only since the G^2-matching start; before it the 90th percentile was 45 %), and
// a grain that still ends in a wrong minimum must be flagged poor_fit, never reported with
// confidence. At 60 N/m the network pass follows (CheckNetworkPass).
TEST(ContactForces, PackingForcesAndFlaggedFailures) {
  for (double pressure : {60.0, 150.0}) {
    Scene scene = CrowdedFrameScene(PackingOptions(pressure, 3));
    const cv::Mat image = RenderScene(scene).polarized;
    const Scene truth = scene;
    KeepFittable(&scene);
    ForceFitOptions fo;
    fo.threads = 2;
    std::vector<double> rel;
    int silent = 0, flagged = 0;
    std::vector<GrainForceFit> fits = FitForces(image, scene, fo);
    for (const GrainForceFit& fit : fits) {
      const Grain& g = truth.grains[fit.grain_index];
      const bool poor =
          std::find(fit.flags.begin(), fit.flags.end(), "poor_fit") != fit.flags.end();
      flagged += poor;
      double top = 0.0;
      for (const Contact& c : g.contacts) top = std::max(top, c.normal_N);
      for (size_t k = 0; k < g.contacts.size(); ++k) {
        if (g.contacts[k].normal_N < 0.05 * top) continue;  // within a grain's 20x
        const double e = Relative(fit.contacts[k].normal_N, g.contacts[k].normal_N);
        rel.push_back(e);
        const double err = std::abs(fit.contacts[k].normal_N - g.contacts[k].normal_N);
        if (e > 0.1 && !poor && err > 3 * fit.contacts[k].normal_se_N) {
          ++silent;
          std::printf("  grain %d contact %zu: %.4f N fitted, %.4f true, se %.4f, chi2 %.2f\n",
                      g.id, k, fit.contacts[k].normal_N, g.contacts[k].normal_N,
                      fit.contacts[k].normal_se_N, fit.chi2);
        }
      }
    }
    std::printf(
        "packing at %.0f N/m: %zu contacts, median %.4f, 90th %.4f; %d grains poor_fit, "
        "%d contacts off by > 10 %% and 3 standard errors without the flag\n",
        pressure, rel.size(), Quantile(rel, 0.5), Quantile(rel, 0.9), flagged, silent);
    EXPECT_EQ(silent, 0) << pressure;
    EXPECT_LE(Quantile(rel, 0.5), 0.01) << pressure;
    EXPECT_LE(Quantile(rel, 0.9), 0.05) << pressure;
    if (pressure == 60.0) CheckNetworkPass(scene, truth, fo, &fits);
  }
}

// A sequence: the next step's forces 3 % larger on most grains and redistributed on a few,
// fitted warm from the step before's fit. The warm fits are as accurate as cold ones, and a grain
// whose load changed is still found (the warm start is only one start when it does not fit).
TEST(ContactForces, WarmStartFollowsASequence) {
  const LoadedFrame f = RandomLoadFrame(3);
  Scene only = f.scene;
  for (size_t i = 0; i < only.grains.size(); ++i) {
    if (std::find(f.fitted.begin(), f.fitted.end(), i) == f.fitted.end())
      only.grains[i].contacts.clear();
  }
  ForceFitOptions o;
  o.threads = 2;
  const std::vector<GrainForceFit> first = FitForces(RenderScene(f.scene).polarized, only, o);
  Scene next = f.scene;
  std::mt19937 rng(11);
  std::set<size_t> changed;
  for (size_t k = 0; k < f.fitted.size(); ++k) {
    Grain& g = next.grains[f.fitted[k]];
    if (k % 5 == 0 && BalancedLoads(&rng, &g.contacts, 0.4)) {
      changed.insert(f.fitted[k]);
      continue;
    }
    for (Contact& c : g.contacts) {
      c.normal_N *= 1.03;
      c.tangential_N *= 1.03;
    }
  }
  const cv::Mat image = RenderScene(next).polarized;
  Scene guess = WithFittedForces(only, first);  // the step before's forces as the start
  o.warm_start = true;
  const std::vector<GrainForceFit> warm = FitForces(image, guess, o);
  std::vector<double> kept, redone;
  for (const GrainForceFit& fit : warm) {
    const Grain& g = next.grains[fit.grain_index];
    for (size_t k = 0; k < g.contacts.size(); ++k) {
      (changed.count(fit.grain_index) ? redone : kept)
          .push_back(Relative(fit.contacts[k].normal_N, g.contacts[k].normal_N));
    }
  }
  std::printf(
      "warm start: %zu contacts 3 %% up, median %.4f, 90th %.4f; %zu contacts re-drawn, median "
      "%.4f, 90th %.4f\n",
      kept.size(), Quantile(kept, 0.5), Quantile(kept, 0.9), redone.size(), Quantile(redone, 0.5),
      Quantile(redone, 0.9));
  ASSERT_GT(redone.size(), 10u);
  EXPECT_LE(Quantile(kept, 0.5), 0.01);
  EXPECT_LE(Quantile(kept, 0.9), 0.05);
  EXPECT_LE(Quantile(redone, 0.5), 0.02);
}

// Everything detected: centres and radii found on the white image, contacts by the tracking rule
// (the frame's own tolerance, confirmed on G^2), forces fitted on the guess those make. Scored
// against the packing's truth: every truth contact between two grains wholly in view, the
// detected grains matched to the truth within half a radius.
TEST(ContactForces, EverythingDetected) {
  CrowdedFrameOptions po = PackingOptions(100, 3);
  po.white = true;
  const Scene truth = CrowdedFrameScene(po);
  const RenderedScene rendered = RenderScene(truth);
  StepImages images;
  images.white = rendered.white;
  images.polarized = rendered.polarized;
  const std::vector<GrainRecord> grains = DetectStep(images, StepOptions{}).grains;
  ContactOptions co;
  ContactRule rule;
  std::vector<GrainContact> found = FindContacts(grains, std::nullopt, co, &rule);
  ConfirmContacts(grains, ContactG2Map(rendered.polarized), co, &found, &rule);
  std::vector<ContactGuess> guess;
  for (const GrainContact& c : found) {
    if (*c.confirmed) guess.push_back({c.a, c.b, Wall::kNone});
  }
  Scene scene = SceneFromDetection(grains, guess, truth);
  // The detected grain of each truth grain.
  std::map<int, int> detected_of;  // truth id -> detected index
  std::map<int, int> truth_of;     // detected id -> truth index
  for (size_t i = 0; i < truth.grains.size(); ++i) {
    const Grain& t = truth.grains[i];
    for (size_t j = 0; j < grains.size(); ++j) {
      if (std::hypot(grains[j].x_px - t.x_px, grains[j].y_px - t.y_px) < 0.5 * t.radius_px) {
        detected_of[t.id] = static_cast<int>(j);
        truth_of[grains[j].id] = static_cast<int>(i);
      }
    }
  }
  for (Grain& g : scene.grains) {
    if (!WhollyInView(g, scene) || g.contacts.size() < 2) g.contacts.clear();
  }
  ForceFitOptions fo;
  fo.threads = 2;
  std::vector<GrainForceFit> fits = FitForces(rendered.polarized, scene, fo);
  ReconcileContacts(scene, fo, &fits);
  std::map<std::pair<int, int>, double> fitted;  // (detected id, partner detected id) -> F_n
  for (const GrainForceFit& f : fits) {
    const Grain& g = scene.grains[f.grain_index];
    for (size_t k = 0; k < g.contacts.size(); ++k) {
      fitted[{g.id, g.contacts[k].partner_id}] = f.contacts[k].normal_N;
    }
  }
  std::vector<double> rel;
  int truth_contacts = 0, missed = 0, fitted_contacts = 0, invented = 0;
  for (const Grain& t : truth.grains) {
    if (!WhollyInView(t, truth) || !detected_of.count(t.id)) continue;
    const int dg = grains[detected_of[t.id]].id;
    double top = 0.0;
    for (const Contact& c : t.contacts) top = std::max(top, c.normal_N);
    for (const Contact& c : t.contacts) {
      if (c.partner_id < 0 || !detected_of.count(c.partner_id) || c.normal_N < 0.05 * top) {
        continue;
      }
      ++truth_contacts;
      const auto it = fitted.find({dg, grains[detected_of[c.partner_id]].id});
      if (it == fitted.end()) {
        ++missed;
        continue;
      }
      rel.push_back(Relative(it->second, c.normal_N));
    }
  }
  for (const auto& [key, force] : fitted) {
    ++fitted_contacts;
    const Grain& t = truth.grains[truth_of.at(key.first)];
    const int partner = truth.grains[truth_of.at(key.second)].id;
    bool real = false;
    for (const Contact& c : t.contacts) real = real || c.partner_id == partner;
    if (!real) {
      ++invented;
      EXPECT_LT(force, 0.05) << "an invented contact carries " << force << " N";
    }
  }
  std::printf(
      "everything detected: %zu grains, contact offset %.2f px, tolerance %.2f px; %d truth "
      "contacts (>= 5 %% of their grain's largest), %d missed; %d fitted, %d invented; normal "
      "force error median %.4f, 90th %.4f over %zu\n",
      grains.size(), rule.offset_px, rule.tolerance_px, truth_contacts, missed, fitted_contacts,
      invented, Quantile(rel, 0.5), Quantile(rel, 0.9), rel.size());
  ASSERT_GT(truth_contacts, 100);
  EXPECT_LE(missed, 0.05 * truth_contacts);
  EXPECT_LE(Quantile(rel, 0.5), 0.02);
  EXPECT_LE(Quantile(rel, 0.9), 0.1);
}

// A rig-sized grain (r 60 px: 12.7 mm at 9.4 px/mm) is searched on a 5x binned copy and refined
// at full resolution; the forces agree with the truth as a full-resolution search's do.
TEST(ContactForces, LargeGrainsAreSearchedCoarseThenRefined) {
  std::mt19937 rng(11);
  std::vector<Contact> c(4);
  for (int k = 0; k < 4; ++k) c[k].angle_rad = 0.3 + 1.5 * k + 0.2 * (k % 2);
  ASSERT_TRUE(BalancedLoads(&rng, &c, 2.0));
  const Scene s = OneGrain(60, c);
  const cv::Mat image = RenderScene(s).polarized;
  ForceFitOptions coarse, full;
  full.coarse_radius_px = 0;
  for (const ForceFitOptions* o : {&coarse, &full}) {
    const GrainForceFit fit = FitGrainForces(image, s, 0, *o);
    double worst = 0.0;
    for (size_t k = 0; k < c.size(); ++k)
      worst = std::max(worst, Relative(fit.contacts[k].normal_N, c[k].normal_N));
    std::printf("r 60 px, %s: worst normal error %.4f, chi2 %.2f, %d iterations\n",
                o == &coarse ? "coarse then fine" : "full resolution", worst, fit.chi2,
                fit.iterations);
    EXPECT_LT(worst, 0.01);
    EXPECT_LT(fit.chi2, 1.3);
  }
}

// Hard cases on one grain (r 25 px): six contacts, two contacts 10 degrees apart,
// and a load whose fringes no pixel grid resolves near the contacts (flagged saturated).
TEST(ContactForces, HardCasesOnOneGrain) {
  struct Case {
    const char* name;
    std::vector<double> angles;
  };
  for (const Case& c : {Case{"six contacts", {0.1, 1.1, 2.2, 3.2, 4.2, 5.3}},
                        Case{"two contacts 10 degrees apart", {0.0, 0.1745, 2.3, 4.1}}}) {
    std::mt19937 rng(5);
    std::vector<Contact> contacts(c.angles.size());
    for (size_t k = 0; k < contacts.size(); ++k) contacts[k].angle_rad = c.angles[k];
    ASSERT_TRUE(BalancedLoads(&rng, &contacts, 0.5)) << c.name;
    const Scene s = OneGrain(25, contacts);
    const GrainForceFit fit = FitGrainForces(RenderScene(s).polarized, s, 0, ForceFitOptions{});
    double worst = 0.0, worst_se = 0.0;
    for (size_t k = 0; k < contacts.size(); ++k) {
      const double err = std::abs(fit.contacts[k].normal_N - contacts[k].normal_N);
      worst = std::max(worst, err / contacts[k].normal_N);
      worst_se = std::max(worst_se, err / fit.contacts[k].normal_se_N);
      // Within 4 standard errors (measured at worst 3.25, a weak contact among six: the standard
      // errors are slightly optimistic there) or 2 %.
      EXPECT_LT(err, std::max(4 * fit.contacts[k].normal_se_N, 0.02 * contacts[k].normal_N))
          << c.name << " contact " << k;
    }
    std::printf("%s: worst normal error %.4f (%.2f se), chi2 %.2f, %zu flags\n", c.name, worst,
                worst_se, fit.chi2, fit.flags.size());
    EXPECT_LT(fit.chi2, 1.3) << c.name;
    EXPECT_TRUE(fit.flags.empty()) << c.name;
  }
  Contact a, b;
  a.angle_rad = 0.2;
  b.angle_rad = 0.2 + kPi;
  a.normal_N = b.normal_N = 40.0;  // ~20 fringes at the centre of r 25 px
  const Scene s = OneGrain(25, {a, b});
  const GrainForceFit fit = FitGrainForces(RenderScene(s).polarized, s, 0, ForceFitOptions{});
  std::printf("40 N: fitted %.3f / %.3f N, %d of %d pixels unresolved, flags:",
              fit.contacts[0].normal_N, fit.contacts[1].normal_N, fit.excluded, fit.pixels);
  for (const std::string& f : fit.flags) std::printf(" %s", f.c_str());
  std::printf("\n");
  EXPECT_NE(std::find(fit.flags.begin(), fit.flags.end(), "saturated"), fit.flags.end());
}

// A contact at the image edge (the grain touches the border, its load right there), and a grain
// cut by the image edge (a fifth of its diameter outside, one contact out of view): the fit uses
// the pixels it sees, and the visible fringes still fix every force.
TEST(ContactForces, GrainsAtTheImageEdge) {
  struct Case {
    const char* name;
    double inside;  // the grain's right rim at x + r = width - 1 + 0.5 - (1 - inside) 2r
    double tolerance;
  };
  for (const Case& c : {Case{"contact at the image edge", 1.0, 0.02},
                        Case{"grain cut by the image edge", 0.8, 0.05}}) {
    std::mt19937 rng(7);
    std::vector<Contact> contacts(3);
    const double angles[] = {0.0, 2.0, 4.1};
    for (size_t k = 0; k < 3; ++k) contacts[k].angle_rad = angles[k];
    ASSERT_TRUE(BalancedLoads(&rng, &contacts, 0.5)) << c.name;
    Scene s = OneGrain(25, contacts);
    Grain& g = s.grains[0];
    g.x_px = s.image.width - 0.5 - g.radius_px + (1.0 - c.inside) * 2 * g.radius_px;
    const GrainForceFit fit = FitGrainForces(RenderScene(s).polarized, s, 0, ForceFitOptions{});
    double worst = 0.0;
    for (size_t k = 0; k < 3; ++k) {
      const double err = std::abs(fit.contacts[k].normal_N - contacts[k].normal_N);
      worst = std::max(worst, err / contacts[k].normal_N);
      EXPECT_LT(err, std::max(4 * fit.contacts[k].normal_se_N, c.tolerance * contacts[k].normal_N))
          << c.name << " contact " << k;
    }
    std::printf("%s: worst normal error %.4f, chi2 %.2f, %d pixels, %zu flags\n", c.name, worst,
                fit.chi2, fit.pixels, fit.flags.size());
    EXPECT_LT(fit.chi2, 1.3) << c.name;
  }
}

// Contact angles off by 1-2 degrees (as detected centres give them), r 40 px: fixed, the forces
// carry the angle error (11 % at worst); refined within a bound (angle_bound_rad 0.06), the
// angles come back to within half a degree (0.21 measured) and the forces to 3.4 %. At r 25 px
// and half the load the angles are too weakly determined at this noise (1 degree left).
TEST(ContactForces, ContactAnglesRefinedWithinABound) {
  std::mt19937 rng(9);
  std::vector<Contact> truth(4);
  const double angles[] = {0.3, 1.9, 3.5, 4.9};
  for (size_t k = 0; k < 4; ++k) truth[k].angle_rad = angles[k];
  ASSERT_TRUE(BalancedLoads(&rng, &truth, 1.0));
  const Scene s = OneGrain(40, truth);
  const cv::Mat image = RenderScene(s).polarized;
  Scene guess = s;
  const double off_deg[] = {2.0, -1.5, 1.0, -2.0};
  for (size_t k = 0; k < 4; ++k) guess.grains[0].contacts[k].angle_rad += off_deg[k] * kPi / 180;
  ForceFitOptions fixed;
  ForceFitOptions refined;
  refined.angle_bound_rad = 0.06;
  const GrainForceFit a = FitGrainForces(image, guess, 0, fixed);
  const GrainForceFit b = FitGrainForces(image, guess, 0, refined);
  double worst_fixed = 0.0, worst_refined = 0.0, worst_angle_deg = 0.0;
  for (size_t k = 0; k < 4; ++k) {
    worst_fixed = std::max(worst_fixed, Relative(a.contacts[k].normal_N, truth[k].normal_N));
    worst_refined = std::max(worst_refined, Relative(b.contacts[k].normal_N, truth[k].normal_N));
    worst_angle_deg = std::max(worst_angle_deg,
                               std::abs(b.contacts[k].angle_rad - truth[k].angle_rad) * 180 / kPi);
    EXPECT_DOUBLE_EQ(a.contacts[k].angle_rad, guess.grains[0].contacts[k].angle_rad);
    EXPECT_GT(b.contacts[k].residual_rms, 0.0);
  }
  std::printf(
      "angles 1-2 degrees off: fixed worst normal error %.4f, chi2 %.2f; refined %.4f, chi2 "
      "%.2f, worst angle %.2f degrees\n",
      worst_fixed, a.chi2, worst_refined, b.chi2, worst_angle_deg);
  EXPECT_LT(worst_angle_deg, 0.5);
  EXPECT_LT(worst_refined, 0.05);
  EXPECT_LT(worst_refined, 0.5 * worst_fixed);
  EXPECT_LT(b.chi2, 1.2);
  EXPECT_LT(b.chi2, a.chi2);
  // The refined scene carries the refined angles.
  const Scene out = WithFittedForces(guess, {b});
  EXPECT_DOUBLE_EQ(out.grains[0].contacts[0].angle_rad, b.contacts[0].angle_rad);
  // On the binned search only (r 40 px: bins of 3 px), at a fraction of the cost: half the
  // fixed angles' error, not the full refinement's fifth.
  ForceFitOptions coarse = refined;
  coarse.angle_search = AngleSearch::kCoarse;
  const GrainForceFit c = FitGrainForces(image, guess, 0, coarse);
  double worst_coarse = 0.0, worst_coarse_deg = 0.0;
  for (size_t k = 0; k < 4; ++k) {
    worst_coarse = std::max(worst_coarse, Relative(c.contacts[k].normal_N, truth[k].normal_N));
    worst_coarse_deg = std::max(worst_coarse_deg,
                                std::abs(c.contacts[k].angle_rad - truth[k].angle_rad) * 180 / kPi);
  }
  std::printf(
      "  on the binned search: worst normal error %.4f, chi2 %.2f, worst angle %.2f degrees\n",
      worst_coarse, c.chi2, worst_coarse_deg);
  EXPECT_LT(worst_coarse, 0.6 * worst_fixed);
  EXPECT_LT(worst_coarse_deg, 1.0);
  EXPECT_LT(c.chi2, a.chi2);
}

TEST(ContactForces, OneContactIsFlagged) {
  Contact a;
  a.angle_rad = 1.0;
  a.normal_N = 0.0;
  Scene s = OneGrain(25, {a});
  const GrainForceFit fit = FitGrainForces(RenderScene(s).polarized, s, 0, ForceFitOptions{});
  EXPECT_NE(std::find(fit.flags.begin(), fit.flags.end(), "one_contact"), fit.flags.end());
}

TEST(ContactForces, AnUnloadedGrainGivesForcesNearZero) {
  std::vector<Contact> c(3);
  for (int k = 0; k < 3; ++k) c[k].angle_rad = 0.2 + 2.1 * k;
  const Scene s = OneGrain(25, c);
  const GrainForceFit fit = FitGrainForces(RenderScene(s).polarized, s, 0, ForceFitOptions{});
  // The smallest load the grid tries is 0.02 fringes at the centre: ~0.004 N here.
  for (const ContactForceFit& f : fit.contacts) EXPECT_LT(f.normal_N, 0.005);
  EXPECT_NE(std::find(fit.flags.begin(), fit.flags.end(), "unloaded"), fit.flags.end());
}

// The worst relative normal-force error of a fit against the truth of `truth`'s grain 0.
double WorstNormalError(const GrainForceFit& fit, const Grain& truth) {
  double worst = 0.0;
  for (size_t k = 0; k < truth.contacts.size(); ++k) {
    std::printf("  contact %zu: truth %.4f fitted %.4f +- %.4f\n", k, truth.contacts[k].normal_N,
                fit.contacts[k].normal_N, fit.contacts[k].normal_se_N);
    worst = std::max(worst, Relative(fit.contacts[k].normal_N, truth.contacts[k].normal_N));
  }
  return worst;
}

// Three balanced contacts on one grain of radius 40 px, 0.3 to 6 N.
std::vector<Contact> ThreeBalancedContacts(unsigned seed) {
  std::vector<Contact> contacts(3);
  contacts[0].angle_rad = 0.2;
  contacts[1].angle_rad = 2.3;
  contacts[2].angle_rad = 4.1;
  std::mt19937 rng(seed);
  EXPECT_TRUE(BalancedLoads(&rng, &contacts, 6.0));
  return contacts;
}

// Contacts of finite width (a Hertz patch of half-width 5 px on r 40 px): the fit that models
// the patch recovers the loads; point loads, whose fringes crowd into the contact, do not.
TEST(ContactForces, FiniteWidthContactsAreFittedWithTheirPatch) {
  std::vector<Contact> contacts = ThreeBalancedContacts(3);
  for (Contact& c : contacts) c.half_width_px = 5.0;
  const Scene s = OneGrain(40, contacts);
  const cv::Mat image = RenderScene(s).polarized;
  ForceFitOptions patch;
  patch.contact_half_width_px = 5.0;
  const GrainForceFit with_patch = FitGrainForces(image, s, 0, patch);
  ForceFitOptions point;
  point.contact_half_width_px = 0.0;
  const GrainForceFit with_points = FitGrainForces(image, s, 0, point);
  const double e_patch = WorstNormalError(with_patch, s.grains[0]);
  const double e_point = WorstNormalError(with_points, s.grains[0]);
  std::printf(
      "patch a = 5 px: worst normal error %.4f (chi2 %.2f) fitted with the patch, %.4f "
      "(chi2 %.2f) with point loads\n",
      e_patch, with_patch.chi2, e_point, with_points.chi2);
  EXPECT_LT(e_patch, 0.01);  // 0.10 % here, against 10 % with point loads (chi2 9.2)
  EXPECT_LT(with_patch.chi2, 1.3);
  EXPECT_GT(e_point, 5 * e_patch);
  EXPECT_EQ(with_patch.contacts[0].half_width_px, 5.0);
  EXPECT_GT(with_points.chi2, 3 * with_patch.chi2);
  // The scene's own patch widths (contact_half_width_px < 0) are the default.
  const GrainForceFit from_scene = FitGrainForces(image, s, 0, ForceFitOptions{});
  EXPECT_NEAR(from_scene.contacts[1].normal_N, with_patch.contacts[1].normal_N,
              1e-6 * with_patch.contacts[1].normal_N);
}

// A camera with a response (the renderer's gamma effect, stored = light^0.45): fitted in linear
// light through the inverse response, the loads come back; read as if linear, they do not.
TEST(ContactForces, AGammaEncodedFrameIsFittedInLinearLight) {
  const std::vector<Contact> contacts = ThreeBalancedContacts(5);
  Scene s = OneGrain(40, contacts);
  Effect gamma;
  gamma.type = EffectType::kGamma;
  gamma.gamma = 1.0 / 2.2;
  s.effects.push_back(gamma);
  const cv::Mat image = RenderScene(s).polarized;
  const GrainForceFit fit = FitGrainForces(image, s, 0, ForceFitOptions{});  // auto: the effect
  ForceFitOptions linear;
  linear.camera_response = CameraResponse::kLinear;
  const GrainForceFit as_linear = FitGrainForces(image, s, 0, linear);
  const double e = WorstNormalError(fit, s.grains[0]);
  const double e_linear = WorstNormalError(as_linear, s.grains[0]);
  std::printf("gamma 1/2.2: worst normal error %.4f in linear light, %.4f read as linear\n", e,
              e_linear);
  EXPECT_LT(e, 0.01);  // 0.27 % here, against 15 % read as linear
  EXPECT_GT(e_linear, 5 * e);
}

// Parameters held at their bounds: a contact that carries nothing (its normal force held at 0
// whenever the noise pulls it below) and a grain ten times dimmer than the frame's stated light
// (the gain held at its floor of 0.2). The projected step holds them and moves the rest, so the
// fit converges well inside the iteration cap; a step solved with them free and then clipped
// gave the other parameters the wrong share and crawled to the cap.
TEST(ContactForces, BoundsHoldTheirParametersAndTheFitConverges) {
  std::vector<Contact> contacts = ThreeBalancedContacts(5);
  Contact idle;
  idle.angle_rad = 1.2;  // between contacts 0 and 1, carrying nothing
  contacts.push_back(idle);
  Scene s = OneGrain(40, contacts);
  const ForceFitOptions o;
  const GrainForceFit fit = FitGrainForces(RenderScene(s).polarized, s, 0, o);
  const double top = std::max({contacts[0].normal_N, contacts[1].normal_N, contacts[2].normal_N});
  EXPECT_LT(fit.contacts[3].normal_N, 0.01 * top);
  double worst = 0.0;
  for (size_t k = 0; k < 3; ++k)
    worst = std::max(worst, Relative(fit.contacts[k].normal_N, contacts[k].normal_N));
  // A dim grain: rendered at a tenth of the light the scene states.
  Scene dim = s;
  dim.polarized->light_level = 0.1;
  const GrainForceFit dim_fit = FitGrainForces(RenderScene(dim).polarized, s, 0, o);
  std::printf(
      "bounds: idle contact %.2g N (top %.2f), worst loaded error %.4f, %d iterations; dim "
      "grain gain %.2f, chi2 %.2f, %d iterations (cap %d a level)\n",
      fit.contacts[3].normal_N, top, worst, fit.iterations, dim_fit.gain, dim_fit.chi2,
      dim_fit.iterations, o.max_iterations);
  EXPECT_LT(worst, 0.01);
  EXPECT_LT(fit.iterations, o.max_iterations);
  EXPECT_NEAR(dim_fit.gain, 0.2, 1e-9);  // at the floor
  EXPECT_LT(dim_fit.iterations, o.max_iterations);
  EXPECT_LT(dim_fit.chi2, 1.6);  // the best fit the floor allows: 1.31; the crawl stopped at 2.1
}

// A frame whose noise nobody states: estimated from the grains' own pixels away from their
// contacts and rims (camera noise and the disks' texture), so a right fit reads chi^2 near 1.
TEST(ContactForces, NoiseEstimatedFromTheGrainsGivesAnHonestChi2) {
  Scene s = OneGrain(40, ThreeBalancedContacts(7));
  const cv::Mat image = RenderScene(s).polarized;  // noise 0.02 after a 1 px blur
  Scene unstated = s;
  unstated.effects = {s.effects.front()};  // the blur only: the noise is not listed
  ASSERT_EQ(unstated.effects.front().type, EffectType::kBlur);
  const double sigma = GrainNoiseSigma(ToUnitFloat(image), unstated);
  EXPECT_NEAR(sigma, 0.02, 0.003);  // 0.0221: some fringe light leaks into the spread
  const std::vector<GrainForceFit> fits = FitForces(image, unstated, ForceFitOptions{});
  ASSERT_EQ(fits.size(), 1u);
  EXPECT_GT(fits[0].chi2, 0.7);
  EXPECT_LT(fits[0].chi2, 1.25);
  EXPECT_LT(WorstNormalError(fits[0], s.grains[0]), 0.01);
  // Texture the stress does not have (a mottling of about 4 % at 1.5 px) adds to the estimate.
  cv::Mat mottle(image.size(), CV_32F), textured;
  cv::randn(mottle, 0.0, 0.2);
  cv::GaussianBlur(mottle, mottle, cv::Size(0, 0), 1.5);
  cv::add(ToUnitFloat(image), mottle, textured);
  EXPECT_GT(GrainNoiseSigma(textured, unstated), 1.5 * sigma);
}

TEST(ContactForces, InventedFringesAreFlaggedAgainstTheFramesMedianRatio) {
  std::vector<GrainForceFit> fits(7);
  for (size_t k = 0; k < fits.size(); ++k) {
    fits[k].g2_measured = 1e-4 * (k + 1);
    fits[k].g2_fitted = 1.2 * fits[k].g2_measured;  // the frame's ratio: 1.2
  }
  fits[5].g2_fitted = 3.5 * fits[5].g2_measured;  // within 3 x 1.2
  fits[6].g2_fitted = 4.0 * fits[6].g2_measured;  // beyond: fringes the image does not have
  FlagInventedFringes(&fits);
  for (size_t k = 0; k < 6; ++k) EXPECT_TRUE(fits[k].flags.empty()) << k;
  ASSERT_EQ(fits[6].flags.size(), 1u);
  EXPECT_EQ(fits[6].flags[0], "invented_fringes");
  std::vector<GrainForceFit> few(fits.begin(), fits.begin() + 4);  // too few grains to judge
  few[3].g2_fitted = 100 * few[3].g2_measured;
  FlagInventedFringes(&few);
  EXPECT_TRUE(few[3].flags.empty());
}

// Noise blurred after it was added (as a lens or a demosaic does) is shared by neighbouring
// pixels: the standard errors count the residual's correlation area once, so they match the
// forces' actual spread over noise seeds; counting every pixel as independent they would be
// sqrt(4 pi 1.5^2) = 5.3 times too small.
TEST(ContactForces, StandardErrorsCountCorrelatedPixelsOnce) {
  const std::vector<Contact> contacts = ThreeBalancedContacts(9);
  std::vector<double> fitted, se, area;
  for (int seed = 1; seed <= 8; ++seed) {
    Scene s = OneGrain(40, contacts);
    s.effects = {};
    Effect noise;
    noise.type = EffectType::kGaussianNoise;
    noise.sigma = 0.1;
    noise.seed = static_cast<std::uint64_t>(seed);
    Effect blur;
    blur.type = EffectType::kBlur;
    blur.sigma_px = 1.5;
    s.effects = {noise, blur};
    const cv::Mat image = RenderScene(s).polarized;
    ForceFitOptions o;
    o.noise_sigma = 0.1 / (2 * std::sqrt(kPi) * 1.5);  // the blurred noise's per-pixel sigma
    const GrainForceFit fit = FitGrainForces(image, s, 0, o);
    fitted.push_back(fit.contacts[1].normal_N);
    se.push_back(fit.contacts[1].normal_se_N);
    area.push_back(fit.correlation_area);
  }
  double mean = 0.0, spread = 0.0;
  for (double f : fitted) mean += f / fitted.size();
  for (double f : fitted) spread += (f - mean) * (f - mean) / (fitted.size() - 1);
  spread = std::sqrt(spread);
  const double se_mean = std::accumulate(se.begin(), se.end(), 0.0) / se.size();
  const double area_mean = std::accumulate(area.begin(), area.end(), 0.0) / area.size();
  std::printf(
      "blurred noise: correlation area %.1f px (4 pi 1.5^2 = 28.3), spread of F_n %.4f N, "
      "mean standard error %.4f N\n",
      area_mean, spread, se_mean);
  // 36.9 here: a little above the continuous 28.3, the dark field's clipping at 0 under the
  // noise adds correlation of its own.
  EXPECT_GT(area_mean, 18.0);
  EXPECT_LT(area_mean, 45.0);
  EXPECT_GT(se_mean, 0.5 * spread);  // 8 seeds: the spread itself is known to about 25 %
  EXPECT_LT(se_mean, 2.0 * spread);
  // White noise: no correlation to count.
  const GrainForceFit white = FitGrainForces(RenderScene(OneGrain(40, contacts)).polarized,
                                             OneGrain(40, contacts), 0, ForceFitOptions{});
  EXPECT_LT(white.correlation_area, 1.6);
}

TEST(CameraResponse, InverseCurves) {
  cv::Mat unit(1, 4, CV_32F);
  unit.at<float>(0) = 0.0f;
  unit.at<float>(1) = 0.03f;  // the sRGB curve's linear toe
  unit.at<float>(2) = 0.5f;
  unit.at<float>(3) = 1.0f;
  const cv::Mat srgb = ToLinearLight(unit, CameraResponse::kSrgb, 1.0);
  EXPECT_NEAR(srgb.at<float>(0), 0.0, 1e-7);
  EXPECT_NEAR(srgb.at<float>(1), 0.03 / 12.92, 1e-6);
  EXPECT_NEAR(srgb.at<float>(2), std::pow((0.5 + 0.055) / 1.055, 2.4), 1e-6);  // 0.2140
  EXPECT_NEAR(srgb.at<float>(3), 1.0, 1e-7);
  const cv::Mat power = ToLinearLight(unit, CameraResponse::kPower, 0.5);
  EXPECT_NEAR(power.at<float>(2), 0.25, 1e-6);
  EXPECT_NEAR(ToLinearLight(unit, CameraResponse::kLinear, 1.0).at<float>(2), 0.5, 0.0);
  EXPECT_THROW(ToLinearLight(unit, CameraResponse::kAuto, 1.0), std::invalid_argument);
  Scene s = OneGrain(10, {});
  double exponent = 0.0;
  EXPECT_EQ(ResolveCameraResponse(CameraResponse::kAuto, s, &exponent), CameraResponse::kLinear);
  Effect gamma;
  gamma.type = EffectType::kGamma;
  gamma.gamma = 0.4;
  s.effects.push_back(gamma);
  EXPECT_EQ(ResolveCameraResponse(CameraResponse::kAuto, s, &exponent), CameraResponse::kPower);
  EXPECT_EQ(exponent, 0.4);
  EXPECT_EQ(ResolveCameraResponse(CameraResponse::kSrgb, s, &exponent), CameraResponse::kSrgb);
}

TEST(ForceFitOptions, BoundsAndStrictJson) {
  ForceFitOptions{}.Check();
  ForceFitOptions o;
  o.sampling = 9;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  try {
    ForceFitOptionsFromJson(nlohmann::json{{"restarts", 0}}, "c.json");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("c.json"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("ForceFitOptions.restarts = 0"), std::string::npos);
  }
  EXPECT_THROW(ForceFitOptionsFromJson(nlohmann::json{{"speed", 1}}, "c.json"), std::runtime_error);
  for (const auto& [bad, words] : std::vector<std::pair<nlohmann::json, std::string>>{
           {{{"camera_response", "gamma"}}, "camera_response"},
           {{{"angle_search", "fine"}}, "angle_search"},
           {{{"camera_exponent", 0}}, "ForceFitOptions.camera_exponent = 0: must be in (0, 10]"},
           {{{"contact_half_width_px", -2}},
            "ForceFitOptions.contact_half_width_px = -2: must be in [-1, 1000]"}}) {
    try {
      ForceFitOptionsFromJson(bad, "c.json");
      ADD_FAILURE() << bad.dump();
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
  }
  const ForceFitOptions back = ForceFitOptionsFromJson(ForceFitOptionsToJson(o = {}), "x");
  EXPECT_EQ(back.sampling, o.sampling);
  EXPECT_EQ(back.tangential, o.tangential);
  o.camera_response = CameraResponse::kSrgb;
  o.contact_half_width_px = 3.5;
  o.angle_search = AngleSearch::kCoarse;
  const ForceFitOptions again = ForceFitOptionsFromJson(ForceFitOptionsToJson(o), "x");
  EXPECT_EQ(again.camera_response, CameraResponse::kSrgb);
  EXPECT_EQ(again.angle_search, AngleSearch::kCoarse);
  EXPECT_EQ(again.contact_half_width_px, 3.5);
}

TEST(ContactForces, BadInputsNameTheProblem) {
  Contact a, b;
  b.angle_rad = kPi;
  Scene s = OneGrain(25, {a, b});
  const cv::Mat image = RenderScene(s).polarized;
  Scene no_polarized = s;
  no_polarized.polarized.reset();
  EXPECT_THROW(FitGrainForces(image, no_polarized, 0, ForceFitOptions{}), std::runtime_error);
  Scene outside = s;
  outside.grains[0].x_px = 1e4;
  EXPECT_THROW(FitGrainForces(image, outside, 0, ForceFitOptions{}), std::runtime_error);
  EXPECT_THROW(FitGrainForces(cv::Mat(), s, 0, ForceFitOptions{}), std::runtime_error);
}

}  // namespace
}  // namespace fringe
