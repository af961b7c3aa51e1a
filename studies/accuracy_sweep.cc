#include "studies/accuracy_sweep.h"

#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <random>
#include <set>
#include <stdexcept>

#include "forces/contact_forces.h"
#include "imaging/disk_finder.h"
#include "imaging/grain_g2.h"
#include "imaging/image_io.h"
#include "imaging/orientation.h"
#include "imaging/step_detector.h"
#include "imaging/synthetic/effects.h"
#include "imaging/synthetic/packing.h"
#include "imaging/synthetic/reference_scenes.h"
#include "imaging/synthetic/renderer.h"
#include "studies/accuracy_baselines.h"
#include "studies/pareto.h"
#include "util/option_util.h"

namespace fringe {
namespace {

constexpr double kPi = 3.14159265358979323846;
// Grains whose reference G^2 is below this (1/px^2) are left out of the relative G^2 error: an
// unloaded grain's G^2 is ~0 and its relative error meaningless. The rig's loaded grains read
// 1e-3 and more.
constexpr double kG2FloorPerPx2 = 1e-4;
constexpr int kReferenceSupersampling = 64;  // the renderer's largest cap
constexpr unsigned long long kNoiseSeed = 1;
constexpr double kRigBlurPx = 1.0;
constexpr double kRigNoiseSigma = 0.02;
constexpr int kSmallWidthPx = 1296, kSmallHeightPx = 864, kSmallGrains = 50;
// The forces stage fits a seeded subset of the interior grains: enough contacts for a median and
// a 90th percentile (~3 a grain), a call of seconds at the rig's r ~ 60 px.
constexpr int kForceGrainsFull = 40, kForceGrainsSmall = 20;
constexpr unsigned long long kForceGrainSeed = 1;
// Contacts whose true normal force is below this share of the median are left out of the force
// errors: a relative error of a near-zero force is meaningless (the packing's weakest contacts
// carry 1e-3 of the median and less).
constexpr double kForceFloorOfMedian = 0.02;

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// Linear interpolation between order statistics; q in [0, 1].
double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const double at = q * static_cast<double>(v.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(at));
  const size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (at - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

// CPU time of the whole process, s: unlike wall time it does not count the time other jobs on a
// shared machine take the core away.
double ProcessCpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

// `runs` timed calls of f: process CPU time and wall time of each.
template <typename F>
void TimeCalls(int runs, F&& f, std::vector<double>* cpu_s, std::vector<double>* wall_s) {
  for (int i = 0; i < runs; ++i) {
    const auto start = std::chrono::steady_clock::now();
    const double cpu_start = ProcessCpuSeconds();
    f();
    cpu_s->push_back(ProcessCpuSeconds() - cpu_start);
    wall_s->push_back(Seconds(start));
  }
}

// OpenCV's own thread pool off for the sweep (restored after): every stage is then one thread,
// so CPU time is the cost of the call.
class SingleThreadedOpenCv {
 public:
  SingleThreadedOpenCv() : threads_(cv::getNumThreads()) { cv::setNumThreads(1); }
  ~SingleThreadedOpenCv() { cv::setNumThreads(threads_); }
  SingleThreadedOpenCv(const SingleThreadedOpenCv&) = delete;
  SingleThreadedOpenCv& operator=(const SingleThreadedOpenCv&) = delete;

 private:
  int threads_;
};

// The keys of `variant` whose values differ from `base`, as "key=value, key=value".
std::string ConfigLabel(const nlohmann::json& variant, const nlohmann::json& base) {
  std::string label;
  for (auto it = variant.begin(); it != variant.end(); ++it) {
    if (base.contains(it.key()) && base[it.key()] == it.value()) continue;
    std::string value = it.value().is_string() ? it.value().get<std::string>() : it.value().dump();
    label += (label.empty() ? "" : ", ") + it.key() + "=" + value;
  }
  return label.empty() ? "default" : label;
}

// One-to-one matching of truth grains to found circles, nearest pairs first, within half the
// true radius.
struct MatchResult {
  std::vector<int> found_of_truth;  // index into the found circles, -1 if missed
  int matched = 0, missed = 0, invented = 0;
  double centre_rms_px = 0.0, centre_max_px = 0.0, radius_rms_px = 0.0;
};

template <typename Circle>
MatchResult MatchToTruth(const std::vector<Grain>& truth, const std::vector<Circle>& found) {
  struct Pair {
    double d;
    int t, f;
  };
  std::vector<Pair> pairs;
  for (size_t t = 0; t < truth.size(); ++t) {
    const double limit = 0.5 * truth[t].radius_px;
    for (size_t f = 0; f < found.size(); ++f) {
      const double dx = found[f].x_px - truth[t].x_px, dy = found[f].y_px - truth[t].y_px;
      if (std::abs(dx) > limit || std::abs(dy) > limit) continue;
      const double d = std::hypot(dx, dy);
      if (d <= limit) pairs.push_back({d, static_cast<int>(t), static_cast<int>(f)});
    }
  }
  std::sort(pairs.begin(), pairs.end(), [](const Pair& a, const Pair& b) { return a.d < b.d; });
  MatchResult m;
  m.found_of_truth.assign(truth.size(), -1);
  std::vector<bool> used(found.size(), false);
  double sum2 = 0.0, radius2 = 0.0;
  for (const Pair& p : pairs) {
    if (m.found_of_truth[p.t] >= 0 || used[p.f]) continue;
    m.found_of_truth[p.t] = p.f;
    used[p.f] = true;
    ++m.matched;
    sum2 += p.d * p.d;
    m.centre_max_px = std::max(m.centre_max_px, p.d);
    const double dr = found[p.f].radius_px - truth[p.t].radius_px;
    radius2 += dr * dr;
  }
  m.missed = static_cast<int>(truth.size()) - m.matched;
  m.invented = static_cast<int>(found.size()) - m.matched;
  if (m.matched > 0) {
    m.centre_rms_px = std::sqrt(sum2 / m.matched);
    m.radius_rms_px = std::sqrt(radius2 / m.matched);
  }
  return m;
}

// |a - b| for orientations, pi-periodic, in degrees.
double AngleErrorDeg(double a, double b) {
  double d = std::fmod(std::abs(a - b), kPi);
  return std::min(d, kPi - d) * 180.0 / kPi;
}

struct ErrorStats {
  double rms = 0.0, max = 0.0;
  int count = 0;
  void Add(double e) {
    rms += e * e;
    max = std::max(max, std::abs(e));
    ++count;
  }
  double Rms() const { return count > 0 ? std::sqrt(rms / count) : 0.0; }
};

// Relative G^2 errors of `measured` against `reference` (same grains, same order).
ErrorStats G2Errors(const std::vector<GrainG2>& measured, const std::vector<GrainG2>& reference) {
  ErrorStats s;
  for (size_t i = 0; i < measured.size() && i < reference.size(); ++i) {
    if (!reference[i].mean || *reference[i].mean < kG2FloorPerPx2 || !measured[i].mean) continue;
    s.Add((*measured[i].mean - *reference[i].mean) / *reference[i].mean);
  }
  return s;
}

std::vector<double> ClassRadii(const Scene& scene) {
  std::set<double> radii;
  for (const Grain& g : scene.grains) radii.insert(std::round(g.radius_px * 1e6) / 1e6);
  return {radii.begin(), radii.end()};
}

class Sweep {
 public:
  Sweep(const AccuracySweepOptions& options, AccuracySweepResult* result)
      : options_(options), result_(result) {}

  void Run() {
    const auto start = std::chrono::steady_clock::now();
    Progress("scene: making the " + ToString(options_.size) + " packing");
    scene_ = AccuracyScene(options_.size);
    rig_ = scene_;
    rig_.effects = BlurThenNoise(kRigBlurPx, kRigNoiseSigma, kNoiseSeed);
    Progress("scene: rendering the measured images (blur 1 px, noise 0.02)");
    images_ = RenderScene(rig_);
    for (const Grain& g : scene_.grains) circles_.push_back({g.x_px, g.y_px, g.radius_px});
    DescribeScene();
    for (const std::string& stage : AccuracyStages()) {
      if (!Wanted(stage)) continue;
      if (stage == "detection") Detection();
      if (stage == "g2") G2();
      if (stage == "orientation") Orientation();
      if (stage == "renderer_polarized") RendererPolarized();
      if (stage == "renderer_uv") RendererUv();
      if (stage == "step") Step();
      if (stage == "forces") Forces();
      TimePending();
    }
    MarkParetoFronts(options_.timing_tolerance, options_.error_tolerance, &result_->rows);
    result_->total_s = Seconds(start);
  }

 private:
  bool Wanted(const std::string& stage) const {
    if (options_.stages.empty()) return true;
    for (const std::string& s : options_.stages) {
      if (s == stage || (s == "renderer" && stage.rfind("renderer_", 0) == 0)) return true;
    }
    return false;
  }

  void Progress(const std::string& line) const {
    if (options_.progress) options_.progress(line);
  }

  void DescribeScene() {
    int loaded = 0;
    for (const Grain& g : scene_.grains) loaded += g.Loaded();
    result_->scene = {
        {"width_px", scene_.image.width},
        {"height_px", scene_.image.height},
        {"px_per_mm", scene_.image.px_per_mm},
        {"grains", scene_.grains.size()},
        {"loaded_grains", loaded},
        {"class_radii_px", ClassRadii(scene_)},
        {"packing_seed", 1},
        {"effects", "blur " + FormatValue(kRigBlurPx) + " px, then Gaussian noise sigma " +
                        FormatValue(kRigNoiseSigma) + " (seed " + std::to_string(kNoiseSeed) + ")"},
        {"images", "white 8-bit BGR, polarized 16-bit dark field, UV 8-bit"}};
  }

  // Runs `call` once untimed, its output to *out for the caller to score, and keeps it to be
  // timed by TimePending. The caller adds the returned row to result_->rows next.
  template <typename F>
  SweepRow Timed(const std::string& stage,
                 const std::string& config,
                 const nlohmann::json& knobs,
                 F call,
                 decltype(call())* out) {
    Progress(stage + ": " + config);
    SweepRow row;
    row.stage = stage;
    row.config = config;
    row.knobs = knobs;
    *out = call();
    pending_.push_back({result_->rows.size(), stage, [call] {
                          auto discarded = call();
                          (void)discarded;
                        }});
    return row;
  }

  // Times the stage's pending calls: `runs` rounds, each calling every configuration once in
  // turn, so a drift in the machine's load hits every row alike; each round starts at another
  // configuration, so no row always follows the same one (the first call after a configuration
  // that freed large buffers pays their page faults again, which CPU time counts).
  void TimePending() {
    if (pending_.empty()) return;
    Progress(result_->rows[pending_.front().row].stage + ": timing " +
             std::to_string(pending_.size()) + " configurations x " +
             std::to_string(options_.runs) + " calls, interleaved");
    const size_t n = pending_.size();
    for (int run = 0; run < options_.runs; ++run) {
      const size_t first = (static_cast<size_t>(run) * (n / 2 + 1)) % n;
      for (size_t k = 0; k < n; ++k) {
        const PendingCall& p = pending_[(first + k) % n];
        SweepRow& row = result_->rows.at(p.row);
        if (row.stage != p.stage) throw std::logic_error("sweep: row order broken");
        TimeCalls(1, p.call, &row.times_s, &row.wall_times_s);
      }
    }
    for (const PendingCall& p : pending_) {
      SweepRow& row = result_->rows[p.row];
      row.time_s = Median(row.times_s);
      row.wall_time_s = Median(row.wall_times_s);
    }
    pending_.clear();
  }

  void MarkPresets(SweepRow* row, const std::function<nlohmann::json(const StepOptions&)>& part) {
    for (const std::string& name : StepOptionsPresetNames()) {
      if (part(StepOptionsPreset(name)) == row->knobs) row->presets.push_back(name);
    }
  }

  // Variants are kept in order, duplicates dropped.
  template <typename Options, typename ToJson>
  static void AddVariant(const Options& o, ToJson to_json, std::vector<Options>* variants) {
    for (const Options& v : *variants) {
      if (to_json(v) == to_json(o)) return;
    }
    variants->push_back(o);
  }

  void ScoreDetection(const std::vector<DetectedGrain>& found, SweepRow* row) const {
    const MatchResult m = MatchToTruth(scene_.grains, found);
    row->error_name = "centre_rms_px";
    row->error = m.centre_rms_px;
    row->eligible = m.missed == 0 && m.invented == 0;
    row->metrics = {{"centre_rms_px", m.centre_rms_px},
                    {"missed", m.missed},
                    {"false", m.invented},
                    {"centre_max_px", m.centre_max_px},
                    {"radius_rms_px", m.radius_rms_px}};
  }

  void Detection() {
    const DetectOptions base;
    const nlohmann::json base_json = DetectOptionsToJson(base);
    std::vector<DetectOptions> variants;
    AddVariant(base, DetectOptionsToJson, &variants);
    auto with = [&](auto&& mutate) {
      DetectOptions o = base;
      mutate(o);
      AddVariant(o, DetectOptionsToJson, &variants);
    };
    if (options_.quick) {
      with([](DetectOptions& o) {
        o.coarse_scale = 8;
        o.subpixel = SubpixelMethod::kNone;
      });
    } else {
      for (int s : {1, 2, 8}) with([&](DetectOptions& o) { o.coarse_scale = s; });
      for (SubpixelMethod m :
           {SubpixelMethod::kNone, SubpixelMethod::kParabolic, SubpixelMethod::kCentroid}) {
        for (int s : {1, 2, 0, 8}) {
          with([&](DetectOptions& o) {
            o.subpixel = m;
            o.coarse_scale = s;
          });
        }
      }
      with([](DetectOptions& o) { o.threshold = ThresholdMethod::kAdaptive; });
      for (int rays : {32, 128, 256}) with([&](DetectOptions& o) { o.edge_rays = rays; });
      with([](DetectOptions& o) {
        o.coarse_scale = 8;
        o.edge_rays = 64;
      });
    }
    for (const std::string& name : StepOptionsPresetNames()) {
      AddVariant(StepOptionsPreset(name).centres, DetectOptionsToJson, &variants);
    }
    for (const DetectOptions& o : variants) {
      DetectionResult found;
      const nlohmann::json knobs = DetectOptionsToJson(o);
      SweepRow row = Timed(
          "detection", ConfigLabel(knobs, base_json), knobs,
          [this, o] { return FindGrains(images_.white, o); }, &found);
      ScoreDetection(found.grains, &row);
      row.metrics.push_back({"coarse_scale_used", found.coarse_scale});
      MarkPresets(&row, [](const StepOptions& p) { return DetectOptionsToJson(p.centres); });
      result_->rows.push_back(row);
    }
    HoughBaseline();
    if (!options_.quick) DirectScoreBaselines();
  }

  void ScoreBaseline(const std::vector<BaselineCircle>& found, SweepRow* row) const {
    const MatchResult m = MatchToTruth(scene_.grains, found);
    row->kind = "baseline";
    row->error_name = "centre_rms_px";
    row->error = m.centre_rms_px;
    row->eligible = m.missed == 0 && m.invented == 0;
    row->metrics = {{"centre_rms_px", m.centre_rms_px},
                    {"missed", m.missed},
                    {"false", m.invented},
                    {"centre_max_px", m.centre_max_px},
                    {"radius_rms_px", m.radius_rms_px}};
  }

  // The grid is searched on the small scene (rendered here when the sweep runs on the full one);
  // best = fewest missed + false grains, then the lowest centre RMS.
  void HoughBaseline() {
    const auto start = std::chrono::steady_clock::now();
    Scene small_rig;
    cv::Mat small_white;
    if (options_.size == BenchSize::kSmall) {
      small_rig = rig_;
      small_white = images_.white;
    } else {
      small_rig = AccuracyScene(BenchSize::kSmall);
      small_rig.effects = rig_.effects;
      RenderOptions only_white;
      only_white.polarized = only_white.uv = false;
      small_white = RenderScene(small_rig, only_white).white;
    }
    const std::vector<HoughCirclesSettings> grid =
        HoughCirclesGrid(ClassRadii(small_rig), options_.quick);
    Progress("detection: tuning cv::HoughCircles on the small scene (" +
             std::to_string(grid.size()) + " settings)");
    nlohmann::json tried = nlohmann::json::array();
    int best = -1, best_lost = 0;
    double best_rms = 0.0;
    for (size_t i = 0; i < grid.size(); ++i) {
      const MatchResult m = MatchToTruth(small_rig.grains, RunHoughCircles(small_white, grid[i]));
      const int lost = m.missed + m.invented;
      tried.push_back({{"settings", HoughCirclesSettingsToJson(grid[i])},
                       {"missed", m.missed},
                       {"false", m.invented},
                       {"centre_rms_px", m.centre_rms_px}});
      if (best < 0 || lost < best_lost || (lost == best_lost && m.centre_rms_px < best_rms)) {
        best = static_cast<int>(i);
        best_lost = lost;
        best_rms = m.centre_rms_px;
      }
    }
    const HoughCirclesSettings& s = grid[best];
    result_->hough_tuning = {{"scene", "small"},
                             {"settings_tried", grid.size()},
                             {"best", HoughCirclesSettingsToJson(s)},
                             {"best_description", Describe(s)},
                             {"best_missed_plus_false", best_lost},
                             {"best_centre_rms_px", best_rms},
                             {"tuning_s", Seconds(start)},
                             {"tried", tried}};
    std::vector<BaselineCircle> found;
    SweepRow row = Timed(
        "detection",
        "baseline: cv::HoughCircles, best of " + std::to_string(grid.size()) +
            " on the small scene",
        HoughCirclesSettingsToJson(s), [this, s] { return RunHoughCircles(images_.white, s); },
        &found);
    ScoreBaseline(found, &row);
    result_->rows.push_back(row);
  }

  void DirectScoreBaselines() {
    for (ScoreCorrelation c : {ScoreCorrelation::kSpatial, ScoreCorrelation::kFilter2D}) {
      DirectScoreOptions o;
      o.radii_px = ClassRadii(scene_);
      o.correlation = c;
      const std::string label =
          c == ScoreCorrelation::kSpatial
              ? "baseline: score at full resolution, direct spatial correlation, radii given"
              : "baseline: score at full resolution, cv::filter2D, radii given";
      std::vector<BaselineCircle> found;
      SweepRow row = Timed(
          "detection", label, {{"correlation", ToString(c)}, {"radii_px", o.radii_px}},
          [this, o] { return FindGrainsDirectScore(images_.white, o); }, &found);
      ScoreBaseline(found, &row);
      result_->rows.push_back(row);
    }
  }

  // The G^2 reference image: the rig's blur without its noise, float, max_supersampling 64.
  const cv::Mat& BlurredPolarizedReference() {
    if (blurred_polarized_.empty()) {
      Progress("g2: rendering the reference (blur 1 px, no noise, max_supersampling 64, float)");
      blurred_polarized_ = RenderPolarized(kReferenceSupersampling, 4.0, nullptr, true);
    }
    return blurred_polarized_;
  }

  const cv::Mat& CleanPolarizedReference() {
    if (clean_polarized_.empty()) {
      Progress("renderer_polarized: rendering the reference (max_supersampling 64, float)");
      clean_polarized_ = RenderPolarized(kReferenceSupersampling, 4.0, nullptr);
    }
    return clean_polarized_;
  }

  // The polarized image in float at the given cap (stats to *stats if non-null), noise-free and
  // without effects, or with the rig's blur only.
  cv::Mat RenderPolarized(int cap,
                          double samples_per_fringe,
                          RenderStats* stats,
                          bool blur = false) const {
    Scene s = scene_;
    s.polarized->bit_depth = 32;
    s.polarized->max_supersampling = cap;
    s.polarized->samples_per_fringe = samples_per_fringe;
    RenderOptions only;
    only.white = only.uv = false;
    only.apply_effects = blur;
    if (blur) {
      Effect e;
      e.type = EffectType::kBlur;
      e.sigma_px = kRigBlurPx;
      s.effects = {e};
    }
    RenderedScene r = RenderScene(s, only);
    if (stats) *stats = r.stats;
    return r.polarized;
  }

  cv::Mat RenderUv(int supersampling) const {
    Scene s = scene_;
    s.uv->bit_depth = 32;
    s.uv->supersampling = supersampling;
    RenderOptions only;
    only.white = only.polarized = false;
    only.apply_effects = false;
    return RenderScene(s, only).uv;
  }

  const std::vector<GrainG2>& G2Reference(const G2Options& o) {
    const std::string key = ToString(o.gradient_operator) + "/" + FormatValue(o.rim_pad_px);
    auto it = g2_reference_.find(key);
    if (it != g2_reference_.end()) return it->second;
    G2Options ref;
    ref.gradient_operator = o.gradient_operator;
    ref.rim_pad_px = o.rim_pad_px;
    ref.noise_correction = false;
    return g2_reference_[key] = MeasureG2(BlurredPolarizedReference(), circles_, ref, nullptr);
  }

  void G2() {
    const G2Options base;
    const nlohmann::json base_json = G2OptionsToJson(base);
    std::vector<G2Options> variants;
    AddVariant(base, G2OptionsToJson, &variants);
    auto with = [&](auto&& mutate) {
      G2Options o = base;
      mutate(o);
      AddVariant(o, G2OptionsToJson, &variants);
    };
    for (GradientOperator op :
         {GradientOperator::kCentral, GradientOperator::kSobel, GradientOperator::kScharr}) {
      if (options_.quick && op != GradientOperator::kCentral) continue;
      with([&](G2Options& o) { o.gradient_operator = op; });
    }
    if (!options_.quick) {
      for (double pad : {0.0, 1.0, 4.0, 8.0}) with([&](G2Options& o) { o.rim_pad_px = pad; });
      with([](G2Options& o) { o.noise_correction = false; });
      with([](G2Options& o) { o.clipped_noise_model = false; });
      with([](G2Options& o) { o.noise_max_samples = 100000; });
      with([](G2Options& o) {
        o.clipped_noise_model = false;
        o.noise_max_samples = 100000;
      });
    }
    for (const std::string& name : StepOptionsPresetNames()) {
      AddVariant(StepOptionsPreset(name).g2, G2OptionsToJson, &variants);
    }
    for (const G2Options& o : variants) {
      const std::vector<GrainG2>& reference = G2Reference(o);
      std::pair<std::vector<GrainG2>, G2Summary> measured;
      const nlohmann::json knobs = G2OptionsToJson(o);
      SweepRow row = Timed(
          "g2", ConfigLabel(knobs, base_json), knobs,
          [this, o] {
            G2Summary summary;
            std::vector<GrainG2> g2 = MeasureG2(images_.polarized, circles_, o, &summary);
            return std::make_pair(std::move(g2), summary);
          },
          &measured);
      const G2Summary& summary = measured.second;
      const ErrorStats e = G2Errors(measured.first, reference);
      row.error_name = "g2_rel_rms";
      row.error = e.Rms();
      row.metrics = {{"g2_rel_rms", e.Rms()},
                     {"g2_rel_max", e.max},
                     {"grains_compared", e.count},
                     {"noise_sigma", summary.noise_sigma}};
      MarkPresets(&row, [](const StepOptions& p) { return G2OptionsToJson(p.g2); });
      result_->rows.push_back(row);
    }
  }

  void ScoreOrientation(const std::vector<GrainOrientation>& found,
                        const std::vector<int>* grain_of_truth,
                        ErrorStats* stats,
                        int* no_bar) const {
    *no_bar = 0;
    for (size_t t = 0; t < scene_.grains.size(); ++t) {
      const int i = grain_of_truth ? (*grain_of_truth)[t] : static_cast<int>(t);
      if (i < 0) continue;
      const GrainOrientation& g = found[i];
      *no_bar += g.no_bar;
      if (!g.theta_rad || g.bar_clipped) continue;
      stats->Add(AngleErrorDeg(*g.theta_rad, scene_.grains[t].theta_rad));
    }
  }

  void Orientation() {
    const OrientationOptions base;
    const nlohmann::json base_json = OrientationOptionsToJson(base);
    std::vector<OrientationOptions> variants;
    AddVariant(base, OrientationOptionsToJson, &variants);
    auto with = [&](auto&& mutate) {
      OrientationOptions o = base;
      mutate(o);
      AddVariant(o, OrientationOptionsToJson, &variants);
    };
    if (!options_.quick) {
      for (double step : {0.25, 0.5, 1.0, 2.0, 8.0}) {
        with([&](OrientationOptions& o) { o.hough_angle_resolution_deg = step; });
      }
      for (double step : {0.25, 1.0, 2.0}) {
        with([&](OrientationOptions& o) {
          o.hough_angle_resolution_deg = step;
          o.refine = false;
        });
      }
      with([](OrientationOptions& o) { o.refine = false; });
      for (int it : {1, 2}) with([&](OrientationOptions& o) { o.refine_iterations = it; });
      for (int it : {1, 2}) {
        with([&](OrientationOptions& o) {
          o.hough_angle_resolution_deg = 1.0;
          o.refine_iterations = it;
        });
      }
      with([](OrientationOptions& o) { o.binarization = Binarization::kAdaptive; });
    }
    for (const std::string& name : StepOptionsPresetNames()) {
      AddVariant(StepOptionsPreset(name).orientation, OrientationOptionsToJson, &variants);
    }
    for (const OrientationOptions& o : variants) {
      std::vector<GrainOrientation> found;
      const nlohmann::json knobs = OrientationOptionsToJson(o);
      SweepRow row = Timed(
          "orientation", ConfigLabel(knobs, base_json), knobs,
          [this, o] { return MeasureOrientations(images_.uv, circles_, o); }, &found);
      ErrorStats e;
      int no_bar = 0;
      ScoreOrientation(found, nullptr, &e, &no_bar);
      row.error_name = "theta_rms_deg";
      row.error = e.Rms();
      row.eligible = no_bar == 0;
      row.metrics = {{"theta_rms_deg", e.Rms()},
                     {"theta_max_deg", e.max},
                     {"measured", e.count},
                     {"no_bar", no_bar}};
      MarkPresets(&row,
                  [](const StepOptions& p) { return OrientationOptionsToJson(p.orientation); });
      result_->rows.push_back(row);
    }
  }

  // Pixels whose centre lies within R + 0.5 of some grain's centre: where grains draw.
  const cv::Mat& GrainMask() {
    if (grain_mask_.empty()) {
      grain_mask_ = cv::Mat::zeros(scene_.image.height, scene_.image.width, CV_8U);
      for (const Grain& g : scene_.grains) {
        const double r = g.radius_px + 0.5;
        for (int y = std::max(0, static_cast<int>(g.y_px - r));
             y <= std::min(grain_mask_.rows - 1, static_cast<int>(g.y_px + r) + 1); ++y) {
          uchar* m = grain_mask_.ptr<uchar>(y);
          for (int x = std::max(0, static_cast<int>(g.x_px - r));
               x <= std::min(grain_mask_.cols - 1, static_cast<int>(g.x_px + r) + 1); ++x) {
            if (std::hypot(x - g.x_px, y - g.y_px) <= r) m[x] = 1;
          }
        }
      }
    }
    return grain_mask_;
  }

  // RMS and max |image - reference| over the grain mask, and the worst grain-mean difference.
  void ImageErrors(const cv::Mat& image, const cv::Mat& reference, SweepRow* row) {
    const cv::Mat& mask = GrainMask();
    double sum2 = 0.0, worst = 0.0;
    int64_t n = 0;
    for (int y = 0; y < image.rows; ++y) {
      const float* a = image.ptr<float>(y);
      const float* b = reference.ptr<float>(y);
      const uchar* m = mask.ptr<uchar>(y);
      for (int x = 0; x < image.cols; ++x) {
        if (!m[x]) continue;
        const double d = static_cast<double>(a[x]) - b[x];
        sum2 += d * d;
        worst = std::max(worst, std::abs(d));
        ++n;
      }
    }
    double worst_mean = 0.0;
    for (const Grain& g : scene_.grains) {
      double da = 0.0;
      int64_t count = 0;
      for (int y = std::max(0, static_cast<int>(g.y_px - g.radius_px));
           y <= std::min(image.rows - 1, static_cast<int>(g.y_px + g.radius_px) + 1); ++y) {
        for (int x = std::max(0, static_cast<int>(g.x_px - g.radius_px));
             x <= std::min(image.cols - 1, static_cast<int>(g.x_px + g.radius_px) + 1); ++x) {
          if (std::hypot(x - g.x_px, y - g.y_px) > g.radius_px) continue;
          da += static_cast<double>(image.at<float>(y, x)) - reference.at<float>(y, x);
          ++count;
        }
      }
      if (count > 0) worst_mean = std::max(worst_mean, std::abs(da / count));
    }
    const double rms = n > 0 ? std::sqrt(sum2 / n) : 0.0;
    row->error_name = "intensity_rms";
    row->error = rms;
    row->metrics = {
        {"intensity_rms", rms}, {"intensity_max", worst}, {"grain_mean_max", worst_mean}};
  }

  void RendererPolarized() {
    struct Variant {
      int cap;
      double samples_per_fringe;
    };
    std::vector<Variant> variants;
    if (options_.quick) {
      variants = {{4, 4.0}, {16, 4.0}};
    } else {
      for (int cap : {1, 2, 4, 8, 16, 32, 64}) variants.push_back({cap, 4.0});
      variants.push_back({16, 2.0});
      variants.push_back({16, 8.0});
    }
    const cv::Mat& reference = CleanPolarizedReference();
    const PolarizedImageSpec spec_default;
    for (const Variant& v : variants) {
      std::pair<cv::Mat, RenderStats> rendered;
      const nlohmann::json knobs = {{"max_supersampling", v.cap},
                                    {"samples_per_fringe", v.samples_per_fringe}};
      const nlohmann::json base = {{"max_supersampling", spec_default.max_supersampling},
                                   {"samples_per_fringe", spec_default.samples_per_fringe}};
      SweepRow row = Timed(
          "renderer_polarized", ConfigLabel(knobs, base), knobs,
          [this, v] {
            RenderStats stats;
            cv::Mat image = RenderPolarized(v.cap, v.samples_per_fringe, &stats);
            return std::make_pair(image, stats);
          },
          &rendered);
      const cv::Mat& image = rendered.first;
      const RenderStats& stats = rendered.second;
      if (v.cap == kReferenceSupersampling && v.samples_per_fringe == 4.0) {
        row.kind = "reference";
        row.config += " (the reference)";
      }
      ImageErrors(image, reference, &row);
      row.metrics.push_back({"unresolved_px", static_cast<double>(stats.unresolved_pixels)});
      row.metrics.push_back({"supersampled_px", static_cast<double>(stats.supersampled_pixels)});
      result_->rows.push_back(row);
    }
  }

  void RendererUv() {
    std::vector<int> levels =
        options_.quick ? std::vector<int>{2, 8} : std::vector<int>{1, 2, 4, 8, 16, 32, 64};
    Progress("renderer_uv: rendering the reference (supersampling 64, float)");
    const cv::Mat reference = RenderUv(kReferenceSupersampling);
    const UvImageSpec spec_default;
    for (int level : levels) {
      cv::Mat image;
      const nlohmann::json knobs = {{"supersampling", level}};
      SweepRow row = Timed(
          "renderer_uv", ConfigLabel(knobs, {{"supersampling", spec_default.supersampling}}), knobs,
          [this, level] { return RenderUv(level); }, &image);
      if (level == kReferenceSupersampling) {
        row.kind = "reference";
        row.config += " (the reference)";
      }
      ImageErrors(image, reference, &row);
      result_->rows.push_back(row);
    }
  }

  void Step() {
    const StepImages images{images_.white, images_.polarized, images_.uv};
    for (const std::string& name : StepOptionsPresetNames()) {
      const StepOptions o = StepOptionsPreset(name);
      StepResult r;
      SweepRow row = Timed(
          "step", "preset " + name, StepOptionsToJson(o),
          [images, o] { return DetectStep(images, o); }, &r);
      row.kind = "preset";
      row.presets = {name};
      row.eligible = false;
      const MatchResult m = MatchToTruth(scene_.grains, r.grains);
      // G^2 and theta of the matched detections against the references at the true circles.
      const std::vector<GrainG2>& reference = G2Reference(o.g2);
      ErrorStats g2, theta;
      for (size_t t = 0; t < scene_.grains.size(); ++t) {
        const int i = m.found_of_truth[t];
        if (i < 0) continue;
        const GrainRecord& g = r.grains[i];
        if (g.g2 && reference[t].mean && *reference[t].mean >= kG2FloorPerPx2) {
          g2.Add((*g.g2 - *reference[t].mean) / *reference[t].mean);
        }
        if (g.theta_rad && !g.bar_clipped) {
          theta.Add(AngleErrorDeg(*g.theta_rad, scene_.grains[t].theta_rad));
        }
      }
      row.error_name = "centre_rms_px";
      row.error = m.centre_rms_px;
      row.metrics = {{"centre_rms_px", m.centre_rms_px},
                     {"missed", m.missed},
                     {"false", m.invented},
                     {"g2_rel_rms", g2.Rms()},
                     {"theta_rms_deg", theta.Rms()},
                     {"theta_max_deg", theta.max}};
      result_->rows.push_back(row);
    }
  }

  // The forces stage's grains: wholly in view (2 px margin), no wall contact, loaded, two
  // contacts or more; a seeded subset, in scene order. Fisher-Yates with std::mt19937_64 and a
  // modulo, so every standard library picks the same grains (std::shuffle's algorithm is
  // unspecified).
  std::vector<size_t> ForceGrains() const {
    std::vector<size_t> chosen;
    for (size_t i = 0; i < scene_.grains.size(); ++i) {
      const Grain& g = scene_.grains[i];
      const double m = g.radius_px + 2.0;
      bool wall = false;
      for (const Contact& c : g.contacts) wall = wall || c.wall != Wall::kNone;
      if (wall || g.contacts.size() < 2 || !g.Loaded() || g.x_px < m || g.y_px < m ||
          g.x_px > scene_.image.width - m || g.y_px > scene_.image.height - m)
        continue;
      chosen.push_back(i);
    }
    std::mt19937_64 rng(kForceGrainSeed);
    for (size_t k = chosen.size(); k > 1; --k) std::swap(chosen[k - 1], chosen[rng() % k]);
    const size_t n = options_.size == BenchSize::kFull ? kForceGrainsFull : kForceGrainsSmall;
    chosen.resize(std::min(n, chosen.size()));
    std::sort(chosen.begin(), chosen.end());
    return chosen;
  }

  void Forces() {
    const std::vector<size_t> chosen = ForceGrains();
    if (chosen.empty()) throw std::logic_error("forces: the scene has no interior loaded grain");
    // Converted once, as FitForces does for all its grains: the time is the fits'.
    const cv::Mat image = ToUnitFloat(images_.polarized);
    std::vector<double> true_normal;
    std::vector<int> ids;
    for (size_t i : chosen) {
      ids.push_back(scene_.grains[i].id);
      for (const Contact& c : scene_.grains[i].contacts) true_normal.push_back(c.normal_N);
    }
    const double floor_N = kForceFloorOfMedian * Median(true_normal);
    int scored = 0;
    for (double f : true_normal) scored += f > floor_N;
    result_->scene["forces"] = {{"grains", chosen.size()},
                                {"grain_ids", ids},
                                {"grain_seed", kForceGrainSeed},
                                {"contacts", true_normal.size()},
                                {"contacts_scored", scored},
                                {"normal_floor_N", floor_N},
                                {"true_normal_median_N", Median(true_normal)},
                                {"true_normal_max_N", Quantile(true_normal, 1.0)}};

    const ForceFitOptions base;
    const nlohmann::json base_json = ForceFitOptionsToJson(base);
    std::vector<ForceFitOptions> variants;
    AddVariant(base, ForceFitOptionsToJson, &variants);
    auto with = [&](auto&& mutate) {
      ForceFitOptions o = base;
      mutate(o);
      AddVariant(o, ForceFitOptionsToJson, &variants);
    };
    with([](ForceFitOptions& o) { o.sampling = 1; });
    if (!options_.quick) {
      with([](ForceFitOptions& o) { o.sampling = 3; });
      with([](ForceFitOptions& o) { o.restarts = 3; });
      with([](ForceFitOptions& o) { o.tangential = false; });
      with([](ForceFitOptions& o) { o.coarse_radius_px = 20.0; });
      with([](ForceFitOptions& o) { o.coarse_radius_px = 0.0; });
    }
    // Each grain is fitted once per configuration (FitGrainForces, what FitForces runs per grain
    // on one thread, then FitForces's second search of the poorly explained ones; the rig's scene
    // gives the fit its optics and noise), the configurations interleaved grain by grain, each
    // grain starting at another, so a drift in the machine's load hits every row alike. The scored
    // fits are the timed ones: a fit is 0.1-1 s, long against the clock and the page faults a
    // warm-up absorbs, and `runs` rounds would make the stage minutes long on the small scene. A
    // row's one time is the sum over its grains.
    const size_t n = variants.size();
    std::vector<std::vector<GrainForceFit>> fits(n);
    std::vector<double> cpu_s(n, 0.0), wall_s(n, 0.0);
    for (size_t k = 0; k < chosen.size(); ++k) {
      Progress("forces: grain " + std::to_string(k + 1) + " of " + std::to_string(chosen.size()) +
               ", " + std::to_string(n) + " configurations");
      for (size_t j = 0; j < n; ++j) {
        const size_t v = (k + j) % n;
        std::vector<double> cpu, wall;
        TimeCalls(
            1, [&] { fits[v].push_back(FitGrainForces(image, rig_, chosen[k], variants[v])); },
            &cpu, &wall);
        cpu_s[v] += cpu[0];
        wall_s[v] += wall[0];
      }
    }
    // FitForces's second search of the grains left poorly explained, timed into their row.
    for (size_t v = 0; v < n; ++v) {
      for (size_t k : SecondSearchFits(rig_, fits[v], variants[v])) {
        GrainForceFit second;
        std::vector<double> cpu, wall;
        TimeCalls(
            1,
            [&] {
              second = FitGrainForces(image, rig_, fits[v][k].grain_index,
                                      SecondSearchOptions(variants[v]));
            },
            &cpu, &wall);
        cpu_s[v] += cpu[0];
        wall_s[v] += wall[0];
        KeepBetterFit(&fits[v][k], std::move(second));
      }
    }
    for (size_t v = 0; v < n; ++v) {
      const ForceFitOptions& o = variants[v];
      SweepRow row;
      row.stage = "forces";
      row.knobs = ForceFitOptionsToJson(o);
      row.config = ConfigLabel(row.knobs, base_json);
      row.times_s = {cpu_s[v]};
      row.wall_times_s = {wall_s[v]};
      row.time_s = cpu_s[v];
      row.wall_time_s = wall_s[v];
      std::vector<double> normal, tangential;
      int flagged = 0;
      for (const GrainForceFit& fit : fits[v]) {
        const Grain& g = scene_.grains.at(fit.grain_index);
        flagged += !fit.flags.empty();
        for (size_t k = 0; k < g.contacts.size() && k < fit.contacts.size(); ++k) {
          const Contact& c = g.contacts[k];
          if (c.normal_N <= floor_N) continue;
          normal.push_back(std::abs(fit.contacts[k].normal_N - c.normal_N) / c.normal_N);
          tangential.push_back(std::abs(fit.contacts[k].tangential_N - c.tangential_N) /
                               c.normal_N);
        }
      }
      row.error_name = "normal_rel_median";
      row.error = Quantile(normal, 0.5);
      row.metrics = {{"normal_rel_median", row.error}, {"normal_rel_p90", Quantile(normal, 0.9)}};
      // Without tangential fits the fitted tangential forces are 0, as the packing's are.
      if (o.tangential) row.metrics.push_back({"tangential_rel_median", Quantile(tangential, 0.5)});
      row.metrics.push_back({"flagged_share", static_cast<double>(flagged) / chosen.size()});
      row.metrics.push_back({"contacts_scored", static_cast<double>(normal.size())});
      row.metrics.push_back({"cpu_ms_per_grain", 1e3 * row.time_s / chosen.size()});
      result_->rows.push_back(row);
    }
  }

  const AccuracySweepOptions& options_;
  AccuracySweepResult* result_;
  Scene scene_, rig_;
  RenderedScene images_;
  std::vector<GrainCircle> circles_;
  cv::Mat clean_polarized_, blurred_polarized_, grain_mask_;
  std::map<std::string, std::vector<GrainG2>> g2_reference_;
  struct PendingCall {
    size_t row;         // index into result_->rows
    std::string stage;  // that row's stage, checked
    std::function<void()> call;
  };
  std::vector<PendingCall> pending_;
};

struct StageText {
  const char* title;
  const char* error;  // what the primary error is
};

StageText TextOf(const std::string& stage) {
  if (stage == "forces") {
    return {
        "Contact forces: FitGrainForces on the noisy 16-bit polarized image, true centres, "
        "radii and contact angles",
        "median |F_n − true| / true over the contacts of a seeded subset of interior grains "
        "(40 full, 20 small) whose true normal force exceeds 2 % of their median; also the "
        "90th percentile, the median |F_t − true| / true F_n (the packing is frictionless), "
        "the share of grains flagged and the CPU time per grain (one thread)"};
  }
  if (stage == "detection") {
    return {"Centres: FindGrains on the white image (radii estimated)",
            "centre RMS over grains matched within half a radius, px; only rows that miss and "
            "invent no grain may be on the front"};
  }
  if (stage == "g2") {
    return {"G²: MeasureG2 on the noisy polarized image at the true circles",
            "RMS relative error of per-grain G² against the same operator and rim pad, without "
            "noise correction, on the same scene rendered with the rig's blur but no noise at "
            "max_supersampling 64 in float (grains with reference G² ≥ 1e-4 px⁻²)"};
  }
  if (stage == "orientation") {
    return {"Orientation: MeasureOrientations on the noisy UV image at the true circles",
            "θ RMS, degrees, π-periodic, over grains whose bar is not clipped; only rows with no "
            "no_bar grain may be on the front"};
  }
  if (stage == "renderer_polarized") {
    return {"Renderer, polarized image (noise-free, float)",
            "RMS intensity error over grain pixels, fraction of full scale, against "
            "max_supersampling 64; unresolved pixels take I0/2"};
  }
  if (stage == "renderer_uv") {
    return {"Renderer, UV image (noise-free, float)",
            "RMS intensity error over grain pixels against supersampling 64"};
  }
  return {"Whole step: DetectStep with each preset",
          "centre RMS, px (G² and θ at the matched detections against the references above)"};
}

std::string FormatMetric(const std::string& name, double v) {
  char buf[64];
  if (name == "missed" || name == "false" || name == "no_bar" || name == "measured" ||
      name == "grains_compared" || name == "coarse_scale_used" || name == "unresolved_px" ||
      name == "supersampled_px" || name == "contacts_scored") {
    std::snprintf(buf, sizeof buf, "%.0f", v);
  } else {
    std::snprintf(buf, sizeof buf, "%.3g", v);
  }
  return buf;
}

// The row the stage's times are divided by: the default configuration.
const SweepRow* DefaultRow(const std::vector<SweepRow>& rows, const std::string& stage) {
  for (const SweepRow& r : rows) {
    if (r.stage == stage && r.config == "default") return &r;
  }
  for (const SweepRow& r : rows) {
    if (r.stage == stage && !r.presets.empty() && r.presets[0] == "default") return &r;
  }
  return nullptr;
}

}  // namespace

std::string ToString(BenchSize size) { return size == BenchSize::kFull ? "full" : "small"; }

BenchSize BenchSizeFromString(const std::string& name) {
  return EnumFromName(name, {BenchSize::kFull, BenchSize::kSmall}, "bench size");
}

const std::vector<std::string>& AccuracyStages() {
  static const std::vector<std::string> kStages = {
      "detection", "g2", "orientation", "renderer_polarized", "renderer_uv", "step", "forces"};
  return kStages;
}

void AccuracySweepOptions::Check() const {
  if (runs < 1 || runs > 1000) {
    ThrowOptionError("AccuracySweepOptions", "runs", FormatValue(runs), "in [1, 1000]");
  }
  if (!(error_tolerance >= 0.0 && error_tolerance <= 10.0)) {
    ThrowOptionError("AccuracySweepOptions", "error_tolerance", FormatValue(error_tolerance),
                     "in [0, 10]");
  }
  if (!(timing_tolerance >= 0.0 && timing_tolerance <= 10.0)) {
    ThrowOptionError("AccuracySweepOptions", "timing_tolerance", FormatValue(timing_tolerance),
                     "in [0, 10]");
  }
  for (const std::string& s : stages) {
    const auto& known = AccuracyStages();
    if (s != "renderer" && std::find(known.begin(), known.end(), s) == known.end()) {
      std::string list;
      for (const std::string& k : known) list += k + ", ";
      ThrowOptionError("AccuracySweepOptions", "stages", s, "one of " + list + "renderer");
    }
  }
}

Scene AccuracyScene(BenchSize size) {
  if (size == BenchSize::kFull) return FullFramePacking();
  PackingOptions o;
  o.seed = 1;
  o.grains = kSmallGrains;
  o.width_px = kSmallWidthPx;
  o.height_px = kSmallHeightPx;
  return MakePacking(o).scene;
}

void MarkParetoFronts(double timing_tolerance,
                      double error_tolerance,
                      std::vector<SweepRow>* rows) {
  for (const std::string& stage : AccuracyStages()) {
    if (stage == "step") continue;
    std::vector<size_t> index;
    std::vector<ParetoPoint> points;
    for (size_t i = 0; i < rows->size(); ++i) {
      SweepRow& r = (*rows)[i];
      if (r.stage != stage) continue;
      r.on_front = r.on_front_within_noise = false;
      if (!r.eligible) continue;
      index.push_back(i);
      points.push_back({r.time_s, r.error});
    }
    const std::vector<bool> strict = ParetoFront(points);
    const std::vector<bool> lenient = ParetoFront(points, timing_tolerance, error_tolerance);
    for (size_t k = 0; k < index.size(); ++k) {
      (*rows)[index[k]].on_front = strict[k];
      (*rows)[index[k]].on_front_within_noise = lenient[k];
    }
  }
}

AccuracySweepResult RunAccuracySweep(const AccuracySweepOptions& options) {
  options.Check();
  AccuracySweepResult result;
  result.size = options.size;
  result.runs = options.runs;
  result.timing_tolerance = options.timing_tolerance;
  result.error_tolerance = options.error_tolerance;
  const SingleThreadedOpenCv single_thread;
  Sweep(options, &result).Run();
  return result;
}

std::string StageMarkdown(const AccuracySweepResult& result, const std::string& stage) {
  std::vector<const SweepRow*> rows;
  for (const SweepRow& r : result.rows) {
    if (r.stage == stage) rows.push_back(&r);
  }
  if (rows.empty()) return "";
  const StageText text = TextOf(stage);
  const SweepRow* base = DefaultRow(result.rows, stage);
  const std::string timing = stage == "forces"
                                 ? "CPU time of one fit of every chosen grain, the configurations "
                                   "interleaved grain by grain (the scored fits)"
                                 : "median CPU time of " + std::to_string(result.runs) + " calls";
  std::string md = "### " + std::string(text.title) + "\n\nError: " + text.error +
                   ". Time: " + timing +
                   ", one thread; × default = time / the default row's. Front: **yes** "
                   "on the Pareto front of time and error; *noise* on it when times within " +
                   FormatValue(100 * result.timing_tolerance) + " % and errors within " +
                   FormatValue(100 * result.error_tolerance) + " % count as equal.\n\n";
  // Columns: every metric of the stage, in order of first appearance; "–" where a row has none.
  std::vector<std::string> columns;
  for (const SweepRow* r : rows) {
    for (const auto& m : r->metrics) {
      if (std::find(columns.begin(), columns.end(), m.first) == columns.end()) {
        columns.push_back(m.first);
      }
    }
  }
  md += "| configuration | preset | time (ms) | × default |";
  for (const std::string& c : columns) md += " " + c + " |";
  md += " front |\n|---|---|---|---|";
  for (size_t i = 0; i < columns.size(); ++i) md += "---|";
  md += "---|\n";
  for (const SweepRow* r : rows) {
    char t[64], ratio[64];
    std::snprintf(t, sizeof t, "%.1f", 1e3 * r->time_s);
    std::snprintf(ratio, sizeof ratio, "%.2f",
                  base && base->time_s > 0 ? r->time_s / base->time_s : 0.0);
    std::string presets;
    for (const std::string& p : r->presets) presets += (presets.empty() ? "" : ", ") + p;
    md += "| " + r->config + " | " + presets + " | " + t + " | " + ratio + " |";
    for (const std::string& c : columns) {
      auto it = std::find_if(r->metrics.begin(), r->metrics.end(),
                             [&](const auto& m) { return m.first == c; });
      md += " " + (it == r->metrics.end() ? std::string("–") : FormatMetric(c, it->second)) + " |";
    }
    const std::string front = stage == "step"            ? ""
                              : r->on_front              ? "**yes**"
                              : r->on_front_within_noise ? "*noise*"
                              : !r->eligible             ? "(loses grains)"
                                                         : "";
    md += " " + front + " |\n";
  }
  return md + "\n";
}

std::string AccuracyMarkdown(const AccuracySweepResult& result) {
  const nlohmann::json& s = result.scene;
  std::string md = "# fringe bench accuracy (" + ToString(result.size) + ")\n\n";
  if (!s.empty()) {
    md += "Scene: " + std::to_string(s.value("width_px", 0)) + " × " +
          std::to_string(s.value("height_px", 0)) + " px, " + std::to_string(s.value("grains", 0)) +
          " grains (" + std::to_string(s.value("loaded_grains", 0)) + " loaded), " +
          FormatValue(s.value("px_per_mm", 0.0)) +
          " px/mm, packing seed 1; measured images: " + s.value("effects", std::string()) +
          ". Median of " + std::to_string(result.runs) +
          " timed calls per row, single thread. Whole sweep: " +
          FormatValue(std::round(result.total_s)) + " s.\n\n";
  }
  if (result.hough_tuning.contains("best_description")) {
    md += "cv::HoughCircles tuning: " +
          std::to_string(result.hough_tuning.value("settings_tried", 0)) +
          " settings on the small scene; best (fewest missed + false, then centre RMS): `" +
          result.hough_tuning.value("best_description", std::string()) + "`, " +
          std::to_string(result.hough_tuning.value("best_missed_plus_false", 0)) +
          " missed + false, centre RMS " +
          FormatMetric("", result.hough_tuning.value("best_centre_rms_px", 0.0)) + " px.\n\n";
  }
  md +=
      "Time: median process CPU time of " + std::to_string(result.runs) +
      " calls in one process with OpenCV's thread pool off (one thread), after one untimed "
      "call (wall-clock medians are in accuracy.json); the forces stage times the fits it scores, "
      "one a grain and configuration, interleaved grain by grain. Compare the × default ratios: "
      "absolute "
      "times move with the machine's load.\n\n";
  for (const std::string& stage : AccuracyStages()) md += StageMarkdown(result, stage);
  return md;
}

nlohmann::json AccuracyToJson(const AccuracySweepResult& result) {
  nlohmann::json rows = nlohmann::json::array();
  for (const SweepRow& r : result.rows) {
    nlohmann::json metrics = nlohmann::json::object();
    for (const auto& m : r.metrics) metrics[m.first] = m.second;
    rows.push_back({{"stage", r.stage},
                    {"config", r.config},
                    {"kind", r.kind},
                    {"presets", r.presets},
                    {"knobs", r.knobs},
                    {"time_s", r.time_s},
                    {"times_s", r.times_s},
                    {"wall_time_s", r.wall_time_s},
                    {"wall_times_s", r.wall_times_s},
                    {"error_name", r.error_name},
                    {"error", r.error},
                    {"eligible", r.eligible},
                    {"on_front", r.on_front},
                    {"on_front_within_noise", r.on_front_within_noise},
                    {"metrics", metrics}});
  }
  return {{"schema", "fringe.bench_accuracy/1"},
          {"size", ToString(result.size)},
          {"runs", result.runs},
          {"timing_tolerance", result.timing_tolerance},
          {"error_tolerance", result.error_tolerance},
          {"total_s", result.total_s},
          {"scene", result.scene},
          {"hough_tuning", result.hough_tuning},
          {"rows", rows}};
}

}  // namespace fringe
