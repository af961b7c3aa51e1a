#include "pipeline/forces_stage.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "forces/scene_guess.h"
#include "imaging/detection_stages.h"
#include "imaging/image_io.h"
#include "util/atomic_file.h"
#include "util/json_reader.h"

namespace fringe {
namespace {

std::tuple<int, int, int> Key(int grain, int partner, Wall wall) {
  return {grain, partner, static_cast<int>(wall)};
}

}  // namespace

Wall SceneWall(WallSide side) {
  switch (side) {
    case WallSide::kXLeft:
      return Wall::kLeft;
    case WallSide::kXRight:
      return Wall::kRight;
    case WallSide::kYTop:
      return Wall::kTop;
    case WallSide::kYBottom:
      return Wall::kBottom;
    case WallSide::kNone:
      break;
  }
  return Wall::kNone;
}

int PolarizedBitDepth(const cv::Mat& image) {
  return image.depth() == CV_8U ? 8 : image.depth() == CV_16U ? 16 : 32;
}

ForcesStageConfig ForcesStageConfigFromJson(const nlohmann::json& json,
                                            const std::string& source,
                                            const std::string& base_dir) {
  if (!json.is_object()) throw std::runtime_error(source + ": \"forces\" must be an object");
  ForcesStageConfig c;
  nlohmann::json fit = json;
  if (json.contains("optics")) {
    if (!json["optics"].is_string())
      throw std::runtime_error(source + ": forces.optics must be a scene file name");
    std::filesystem::path p = json["optics"].get<std::string>();
    if (p.is_relative() && !base_dir.empty()) p = std::filesystem::path(base_dir) / p;
    c.optics = LoadScene(p.string());
    c.optics_source = p.string();
    fit.erase("optics");
  }
  if (json.contains("confirmed_only")) {
    if (!json["confirmed_only"].is_boolean())
      throw std::runtime_error(source + ": forces.confirmed_only must be true or false");
    c.confirmed_only = json["confirmed_only"].get<bool>();
    fit.erase("confirmed_only");
  }
  if (json.contains("chain_steps")) {
    const nlohmann::json& k = json["chain_steps"];
    if (!k.is_number_integer() || k.get<long>() < 1 || k.get<long>() > 10000) {
      throw std::runtime_error(
          source + ": forces.chain_steps must be an integer in [1, 10000], not " + k.dump());
    }
    c.chain_steps = k.get<int>();
    fit.erase("chain_steps");
  }
  c.json_text = json.dump();
  if (!c.optics_source.empty()) c.json_text += " optics " + ReadFileToString(c.optics_source);
  const bool warm_given = fit.contains("warm_start");
  c.fit = ForceFitOptionsFromJson(fit, source + " (forces)");
  if (!warm_given) c.fit.warm_start = true;
  return c;
}

ForcesStage::ForcesStage(const ForcesStageConfig& config, double px_per_mm)
    : config_(config), px_per_mm_(px_per_mm) {
  config_.fit.Check();
}

ForcesStepSummary ForcesStage::Run(const cv::Mat& polarized,
                                   StepTables* tables,
                                   const std::string& step_dir,
                                   const std::string& hash) {
  const auto start = std::chrono::steady_clock::now();
  ForcesStepSummary summary;
  summary.step = tables->step.step;
  const std::string what = "step " + std::to_string(summary.step);
  if (polarized.empty() || polarized.channels() != 1) {
    throw std::runtime_error(what + ": the forces need a gray polarized image (name a channel)");
  }
  // The guess: grains with their track ids, the confirmed contacts, the optics.
  std::vector<GrainRecord> grains;
  std::map<int, int> index;  // track id -> grain index
  for (const TrackRow& t : tables->tracks) {
    GrainRecord g = t.grain;
    g.id = t.grain_id;
    index[t.grain_id] = static_cast<int>(grains.size());
    grains.push_back(g);
  }
  std::vector<ContactGuess> guess;
  for (const ContactRow& c : tables->contacts) {
    if (config_.confirmed_only && !c.confirmed.value_or(true)) continue;
    ContactGuess g;
    g.a = index.at(c.grain_a);
    g.b = c.grain_b >= 0 ? index.at(c.grain_b) : -1;
    g.wall = SceneWall(c.wall);
    guess.push_back(g);
  }
  Scene optics = config_.optics;
  optics.image.width = polarized.cols;
  optics.image.height = polarized.rows;
  optics.image.px_per_mm = px_per_mm_;
  if (!optics.polarized) optics.polarized = PolarizedImageSpec{};
  optics.polarized->bit_depth = PolarizedBitDepth(polarized);
  Scene scene = SceneFromDetection(grains, guess, optics);
  // Warm start: the previous step's forces of the same contacts.
  for (Grain& g : scene.grains) {
    for (Contact& c : g.contacts) {
      const auto it = previous_.find(Key(g.id, c.partner_id, c.wall));
      if (it != previous_.end()) {
        c.normal_N = it->second.first;
        c.tangential_N = it->second.second;
      }
    }
  }
  std::vector<GrainForceFit> fits = FitForces(polarized, scene, config_.fit);
  if (config_.fit.network) summary.network = ReconcileContacts(scene, config_.fit, &fits);
  // Back into the tables, and the next step's warm start.
  previous_.clear();
  std::map<std::tuple<int, int, int>, ContactForceFit> by_key;
  std::vector<double> chi2;
  std::map<int, const GrainForceFit*> fit_of;  // track id -> fit
  nlohmann::json per_grain = nlohmann::json::array();
  for (const GrainForceFit& f : fits) {
    const Grain& g = scene.grains[f.grain_index];
    fit_of[g.id] = &f;
    for (size_t k = 0; k < g.contacts.size(); ++k) {
      const Contact& c = g.contacts[k];
      by_key[Key(g.id, c.partner_id, c.wall)] = f.contacts[k];
      previous_[Key(g.id, c.partner_id, c.wall)] = {f.contacts[k].normal_N,
                                                    f.contacts[k].tangential_N};
    }
    ++summary.grains;
    summary.contacts += static_cast<int>(f.contacts.size());
    summary.flagged += !f.flags.empty();
    chi2.push_back(f.chi2);
    per_grain.push_back(GrainForceFitToJson(f));
  }
  summary.median_chi2 = detection::Median(chi2);
  for (ContactRow& c : tables->contacts) {
    const auto it = by_key.find(Key(c.grain_a, c.grain_b, SceneWall(c.wall)));
    if (it == by_key.end()) continue;
    c.normal_N = it->second.normal_N;
    c.tangential_N = it->second.tangential_N;
    c.normal_se_N = it->second.normal_se_N;
    c.tangential_se_N = it->second.tangential_se_N;
  }
  const Scene fitted = WithFittedForces(scene, fits);
  std::map<int, int> step_id;  // track id -> the step's grain id
  for (const TrackRow& t : tables->tracks) step_id[t.grain_id] = t.grain.id;
  nlohmann::json grain_forces = nlohmann::json::array();
  for (TrackRow& t : tables->tracks) {
    const Grain& g = fitted.grains[index.at(t.grain_id)];
    if (!g.contacts.empty() && !fit_of.count(t.grain_id)) continue;
    double sum = 0.0;
    for (const Contact& c : g.contacts) sum += std::hypot(c.normal_N, c.tangential_N);
    t.force_sum_N = sum;
    t.force_pressure_N_per_m = GrainPressureNPerM(g, px_per_mm_);
    grain_forces.push_back({{"grain", t.grain.id},
                            {"force_sum_N", *t.force_sum_N},
                            {"force_pressure_N_per_m", *t.force_pressure_N_per_m}});
  }
  // Every side of every fitted contact, by the step's grain ids (ApplyStepForces).
  nlohmann::json sides = nlohmann::json::array();
  for (const auto& [key, f] : by_key) {
    const auto [grain, partner, wall] = key;
    sides.push_back({{"grain", step_id.at(grain)},
                     {"partner", partner >= 0 ? step_id.at(partner) : -1},
                     {"wall", wall},
                     {"normal_N", f.normal_N},
                     {"tangential_N", f.tangential_N},
                     {"normal_se_N", f.normal_se_N},
                     {"tangential_se_N", f.tangential_se_N}});
  }
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const nlohmann::json report = {
      {"schema", "fringe.forces/1"},
      {"step", summary.step},
      {"provenance", {{"hash", hash}}},
      {"summary",
       {{"grains", summary.grains},
        {"contacts", summary.contacts},
        {"flagged", summary.flagged},
        {"median_chi2", summary.median_chi2},
        {"seconds", summary.seconds},
        {"disagreement_before", summary.network.disagreement_before},
        {"imbalance_after", summary.network.imbalance_after}}},
      {"sides", sides},
      {"grain_forces", grain_forces},
      {"options", ForceFitOptionsToJson(config_.fit)},
      {"optics", config_.optics_source.empty() ? nlohmann::json("defaults")
                                               : nlohmann::json(config_.optics_source)},
      {"network",
       config_.fit.network ? NetworkReportToJson(summary.network) : nlohmann::json(nullptr)},
      {"seconds", summary.seconds},
      {"grains", per_grain}};
  std::filesystem::create_directories(step_dir);
  WriteFileAtomic(step_dir + "/forces.json", report.dump(1) + "\n");
  steps_.push_back(summary);
  return summary;
}

std::string ForcesJsonHash(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return "";
  try {
    const nlohmann::json j = LoadJsonFile(path);
    if (j.contains("provenance") && j["provenance"].is_object()) {
      return j["provenance"].value("hash", "");
    }
  } catch (const std::exception&) {
    // Unreadable: not done.
  }
  return "";
}

ForcesStepSummary ApplyStepForces(const std::string& forces_json, StepTables* tables) {
  const nlohmann::json j = LoadJsonFile(forces_json);
  // JSON has no NaN: a non-finite figure was written as null.
  auto num = [](const nlohmann::json& v) {
    return v.is_null() ? std::numeric_limits<double>::quiet_NaN() : v.get<double>();
  };
  ForcesStepSummary summary;
  try {
    summary.step = j.at("step").get<int>();
    const nlohmann::json& s = j.at("summary");
    summary.grains = s.at("grains").get<int>();
    summary.contacts = s.at("contacts").get<int>();
    summary.flagged = s.at("flagged").get<int>();
    summary.median_chi2 = num(s.at("median_chi2"));
    summary.seconds = num(s.at("seconds"));
    summary.network.disagreement_before = num(s.at("disagreement_before"));
    summary.network.imbalance_after = num(s.at("imbalance_after"));
    std::map<int, int> track_of;  // the step's grain id -> track id
    for (const TrackRow& t : tables->tracks) track_of[t.grain.id] = t.grain_id;
    auto track = [&](int step_grain) {
      const auto it = track_of.find(step_grain);
      if (it == track_of.end()) {
        throw std::runtime_error("grain " + std::to_string(step_grain) +
                                 " is not in the step's tables");
      }
      return it->second;
    };
    std::map<std::tuple<int, int, int>, const nlohmann::json*> side;
    for (const nlohmann::json& e : j.at("sides")) {
      const int partner = e.at("partner").get<int>();
      side[{track(e.at("grain").get<int>()), partner >= 0 ? track(partner) : -1,
            e.at("wall").get<int>()}] = &e;
    }
    for (ContactRow& c : tables->contacts) {
      const auto it = side.find(Key(c.grain_a, c.grain_b, SceneWall(c.wall)));
      if (it == side.end()) continue;
      const nlohmann::json& e = *it->second;
      c.normal_N = num(e.at("normal_N"));
      c.tangential_N = num(e.at("tangential_N"));
      c.normal_se_N = num(e.at("normal_se_N"));
      c.tangential_se_N = num(e.at("tangential_se_N"));
    }
    std::map<int, const nlohmann::json*> grain;
    for (const nlohmann::json& e : j.at("grain_forces"))
      grain[track(e.at("grain").get<int>())] = &e;
    for (TrackRow& t : tables->tracks) {
      const auto it = grain.find(t.grain_id);
      if (it == grain.end()) continue;
      t.force_sum_N = num(it->second->at("force_sum_N"));
      t.force_pressure_N_per_m = num(it->second->at("force_pressure_N_per_m"));
    }
  } catch (const std::exception& e) {
    throw std::runtime_error(forces_json + ": " + e.what());
  }
  return summary;
}

nlohmann::json ForcesStage::SummaryJson() const {
  int grains = 0, contacts = 0, flagged = 0;
  double seconds = 0.0;
  std::vector<double> chi2, disagreement, imbalance;
  for (const ForcesStepSummary& s : steps_) {
    grains += s.grains;
    contacts += s.contacts;
    flagged += s.flagged;
    seconds += s.seconds;
    chi2.push_back(s.median_chi2);
    disagreement.push_back(s.network.disagreement_before);
    imbalance.push_back(s.network.imbalance_after);
  }
  return {{"steps", steps_.size()},
          {"grains_fitted", grains},
          {"contacts_fitted", contacts},
          {"grains_flagged", flagged},
          {"median_chi2", detection::Median(chi2)},
          {"median_disagreement_before", detection::Median(disagreement)},
          {"median_imbalance_after", detection::Median(imbalance)},
          {"seconds", seconds},
          {"seconds_per_grain", grains > 0 ? seconds / grains : 0.0},
          {"options", ForceFitOptionsToJson(config_.fit)},
          {"optics", config_.optics_source}};
}

cv::Mat DrawForceNetwork(const cv::Mat& polarized, const StepTables& tables, int longest_px) {
  cv::Mat unit = ToUnitFloat(polarized);
  if (unit.channels() == 3) cv::cvtColor(unit, unit, cv::COLOR_BGR2GRAY);
  cv::Mat gray;
  unit.convertTo(gray, CV_8U, 255.0);
  cv::Mat bgr;
  cv::cvtColor(gray, bgr, cv::COLOR_GRAY2BGR);
  std::map<int, const GrainRecord*> at;
  for (const TrackRow& t : tables.tracks) at[t.grain_id] = &t.grain;
  double top = 0.0;
  for (const ContactRow& c : tables.contacts) top = std::max(top, c.normal_N.value_or(0.0));
  const double scale =
      std::min(1.0, static_cast<double>(longest_px) / std::max(polarized.cols, polarized.rows));
  if (top > 0.0) {
    for (const ContactRow& c : tables.contacts) {
      if (!c.normal_N || *c.normal_N <= 0.0) continue;
      const GrainRecord& a = *at.at(c.grain_a);
      cv::Point2d p(a.x_px, a.y_px), q;
      if (c.grain_b >= 0) {
        const GrainRecord& b = *at.at(c.grain_b);
        q = {b.x_px, b.y_px};
      } else {
        const double ux = c.wall == WallSide::kXLeft ? -1 : c.wall == WallSide::kXRight ? 1 : 0;
        const double uy = c.wall == WallSide::kYTop ? -1 : c.wall == WallSide::kYBottom ? 1 : 0;
        q = {a.x_px + a.radius_px * ux, a.y_px + a.radius_px * uy};
      }
      const int width = std::max(1, static_cast<int>(std::lround(8.0 * *c.normal_N / top)));
      cv::line(bgr, p, q, cv::Scalar(40, 40, 230), width, cv::LINE_AA);
    }
  }
  if (scale < 1.0) cv::resize(bgr, bgr, cv::Size(), scale, scale, cv::INTER_AREA);
  return bgr;
}

}  // namespace fringe
