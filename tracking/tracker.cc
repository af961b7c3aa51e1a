#include "tracking/tracker.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <utility>

#include "imaging/image_io.h"
#include "tracking/coordination.h"
#include "util/json_reader.h"

namespace fringe {
namespace {

constexpr double kPi = 3.14159265358979323846;

// theta2 - theta1 wrapped into (-pi/2, pi/2] (the bar is pi-periodic).
double SignedThetaChange(double theta1, double theta2) {
  double d = std::fmod(theta2 - theta1, kPi);
  if (d > 0.5 * kPi) d -= kPi;
  if (d <= -0.5 * kPi) d += kPi;
  return d;
}

std::optional<double> Change(const std::optional<double>& before,
                             const std::optional<double>& after) {
  if (!before || !after) return std::nullopt;
  return *after - *before;
}

nlohmann::json LinkOptionsToJson(const LinkOptions& o) {
  return {{"gate_px", o.gate_px},     {"gate_radius_factor", o.gate_radius_factor},
          {"bridge", o.bridge},       {"affine", ToString(o.affine)},
          {"fit_ratio", o.fit_ratio}, {"fit_min_spread_px", o.fit_min_spread_px},
          {"fit_trim", o.fit_trim},   {"radius_tolerance", o.radius_tolerance}};
}

LinkOptions LinkOptionsFromJson(JsonObjectReader r) {
  const LinkOptions d;
  LinkOptions o;
  o.gate_px = r.Number("gate_px", d.gate_px, Bounds::Any());
  o.gate_radius_factor = r.Number("gate_radius_factor", d.gate_radius_factor, Bounds::Any());
  o.bridge = r.Bool("bridge", d.bridge);
  o.affine = AffineSourceFromString(
      r.Choice("affine", ToString(d.affine), {"auto", "walls", "fit", "none"}));
  o.fit_ratio = r.Number("fit_ratio", d.fit_ratio, Bounds::Any());
  o.fit_min_spread_px = r.Number("fit_min_spread_px", d.fit_min_spread_px, Bounds::Any());
  o.fit_trim = r.Number("fit_trim", d.fit_trim, Bounds::Any());
  o.radius_tolerance = r.Number("radius_tolerance", d.radius_tolerance, Bounds::Any());
  r.Finish();
  return o;
}

nlohmann::json ContactOptionsToJson(const ContactOptions& o) {
  return {{"gap_px", o.gap_px},
          {"gap_auto", o.gap_auto},
          {"max_gap_radius_factor", o.max_gap_radius_factor},
          {"walls", o.walls},
          {"confirm", o.confirm},
          {"confirm_radius_factor", o.confirm_radius_factor},
          {"confirm_g2", o.confirm_g2},
          {"confirm_relative", o.confirm_relative}};
}

ContactOptions ContactOptionsFromJson(JsonObjectReader r) {
  const ContactOptions d;
  ContactOptions o;
  o.gap_px = r.Number("gap_px", d.gap_px, Bounds::Any());
  o.gap_auto = r.Bool("gap_auto", d.gap_auto);
  o.max_gap_radius_factor =
      r.Number("max_gap_radius_factor", d.max_gap_radius_factor, Bounds::Any());
  o.walls = r.Bool("walls", d.walls);
  o.confirm = r.Bool("confirm", d.confirm);
  o.confirm_radius_factor =
      r.Number("confirm_radius_factor", d.confirm_radius_factor, Bounds::Any());
  o.confirm_g2 = r.Number("confirm_g2", d.confirm_g2, Bounds::Any());
  o.confirm_relative = r.Number("confirm_relative", d.confirm_relative, Bounds::Any());
  r.Finish();
  return o;
}

}  // namespace

void TrackOptions::Check() const {
  link.Check();
  contacts.Check();
  detect.Check();
}

nlohmann::json TrackOptionsToJson(const TrackOptions& o) {
  return {{"link", LinkOptionsToJson(o.link)},
          {"contacts", ContactOptionsToJson(o.contacts)},
          {"detect", StepOptionsToJson(o.detect)}};
}

TrackOptions TrackOptionsFromJson(const nlohmann::json& json, const std::string& source) {
  JsonObjectReader r(json, "", source);
  TrackOptions o;
  if (auto link = r.Object("link")) o.link = LinkOptionsFromJson(*link);
  if (auto contacts = r.Object("contacts")) o.contacts = ContactOptionsFromJson(*contacts);
  if (const nlohmann::json* detect = r.Get("detect")) {
    o.detect = StepOptionsFromJson(*detect, source + " /detect");
  }
  r.Finish();
  try {
    o.Check();
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(source + ": " + e.what());
  }
  return o;
}

Tracker::Tracker(double px_per_mm, const TrackOptions& options)
    : px_per_mm_(px_per_mm), options_(options), linker_(options.link) {
  options_.Check();
  if (!(px_per_mm > 0.0) || !std::isfinite(px_per_mm)) {
    throw std::invalid_argument("Tracker: px_per_mm must be > 0");
  }
}

StepTables Tracker::Add(const ExperimentStep& step,
                        const std::vector<GrainRecord>& grains,
                        const cv::Mat* g2_map) {
  const std::string what = "step " + std::to_string(step.index);
  for (size_t i = 0; i < grains.size(); ++i) {
    const GrainRecord& g = grains[i];
    if (!std::isfinite(g.x_px) || !std::isfinite(g.y_px) || !(g.radius_px > 0.0) ||
        !std::isfinite(g.radius_px)) {
      throw std::runtime_error(what + ": grain " + std::to_string(i) + " (id " +
                               std::to_string(g.id) +
                               "): needs a finite centre and a finite radius > 0");
    }
  }
  const LinkResult link = linker_.Add(grains, step.walls, what);
  std::vector<GrainContact> contacts = FindContacts(grains, step.walls, options_.contacts);
  const bool confirm = options_.contacts.confirm && g2_map != nullptr && !g2_map->empty();
  if (confirm) ConfirmContacts(grains, *g2_map, options_.contacts, &contacts);
  const Coordination coordination = ComputeCoordination(static_cast<int>(grains.size()), contacts);

  StepTables out;
  StepRow& s = out.step;
  s.step = step.index;
  s.strain = step.strain;
  if (last_strain_) strain_accumulated_ += std::abs(step.strain - *last_strain_);
  last_strain_ = step.strain;
  s.strain_accumulated = strain_accumulated_;
  s.direction = step.direction;
  s.reversal = totals_.steps > 0 && step.reversal;
  s.z = coordination.z;
  s.grains = link.stats.grains;
  s.matched = link.stats.matched;
  s.new_tracks = link.stats.new_tracks;
  s.lost = link.stats.lost;
  s.bridged = link.stats.bridged;
  s.ended = link.stats.ended;
  s.rattlers = coordination.rattlers;
  s.max_residual_px = link.stats.max_residual_px;
  s.rms_residual_px = link.stats.rms_residual_px;
  // A frame of another scene: few grains continue a track, or the links that the gate (a grain
  // radius) lets through land far from their predictions (a quasi-static step moves grains
  // by a small share of a radius; random neighbours lie half a gate away on average).
  s.poor_detection =
      totals_.steps > 0 && !grains.empty() &&
      (s.matched + s.bridged < kMinLinkedShare * static_cast<double>(grains.size()) ||
       (s.rms_residual_px && link.stats.gate_px > 0 &&
        *s.rms_residual_px > kMaxResidualShareOfGate * link.stats.gate_px));
  s.affine_source = link.stats.affine_source;
  s.gate_px = link.stats.gate_px;
  for (const GrainContact& c : contacts) (c.b >= 0 ? s.pair_contacts : s.wall_contacts)++;
  if (confirm) {
    int confirmed = 0;
    for (const GrainContact& c : contacts) confirmed += c.confirmed.value_or(false);
    s.confirmed_contacts = confirmed;
    s.z_confirmed = ComputeCoordination(static_cast<int>(grains.size()), contacts, true).z;
  }

  out.tracks.resize(grains.size());
  for (size_t i = 0; i < grains.size(); ++i) {
    const GrainRecord& g = grains[i];
    const LinkedGrain& l = link.grains[i];
    TrackRow& row = out.tracks[i];
    row.step = step.index;
    row.grain_id = l.track_id;
    row.grain = g;
    row.has_previous = l.has_previous;
    row.bridged = l.bridged;
    row.contacts = coordination.contacts[i];
    row.rattler = coordination.contacts[i] < 2;
    if (!l.has_previous) continue;
    const GrainRecord& p = l.previous;
    row.dx_px = g.x_px - p.x_px;
    row.dy_px = g.y_px - p.y_px;
    row.dx_affine_px = l.affine_x_px - p.x_px;
    row.dy_affine_px = l.affine_y_px - p.y_px;
    if (p.theta_rad && g.theta_rad) {
      row.dtheta_signed = SignedThetaChange(*p.theta_rad, *g.theta_rad);
      row.dtheta = std::abs(*row.dtheta_signed);
    }
    row.dg2 = Change(p.g2, g.g2);
    row.dg2_sum = Change(p.g2_sum, g.g2_sum);
    if (p.g2 && g.g2) row.dg4 = *g.g2 * *g.g2 - *p.g2 * *p.g2;
    row.dpressure = Change(p.pressure, g.pressure);
    row.denergy = Change(p.energy, g.energy);
  }
  out.contacts.reserve(contacts.size());
  for (const GrainContact& c : contacts) {
    ContactRow r;
    r.step = step.index;
    const int a = link.grains[c.a].track_id;
    const int b = c.b >= 0 ? link.grains[c.b].track_id : -1;
    r.grain_a = b >= 0 ? std::min(a, b) : a;
    r.grain_b = b >= 0 ? std::max(a, b) : -1;
    r.wall = c.wall;
    r.confirmed = c.confirmed;
    r.gap_px = c.gap_px;
    out.contacts.push_back(r);
  }
  std::sort(out.tracks.begin(), out.tracks.end(),
            [](const TrackRow& a, const TrackRow& b) { return a.grain_id < b.grain_id; });
  std::sort(out.contacts.begin(), out.contacts.end(), [](const ContactRow& a, const ContactRow& b) {
    if (a.grain_a != b.grain_a) return a.grain_a < b.grain_a;
    if (a.grain_b != b.grain_b) return a.grain_b < b.grain_b;
    return a.wall < b.wall;
  });

  TrackTotals& t = totals_;
  ++t.steps;
  t.grain_rows += static_cast<long long>(grains.size());
  t.tracks = linker_.tracks_started();
  t.matched += s.matched;
  t.new_tracks += s.new_tracks;
  t.lost += s.lost;
  t.bridged += s.bridged;
  t.ended += s.ended;
  t.pair_contacts += s.pair_contacts;
  t.wall_contacts += s.wall_contacts;
  if (s.confirmed_contacts) {
    ++t.steps_confirmed;
    t.confirmed_contacts += *s.confirmed_contacts;
  }
  if (s.z) {
    t.z_sum += *s.z;
    ++t.z_steps;
  }
  if (s.max_residual_px) t.max_residual_px = std::max(t.max_residual_px, *s.max_residual_px);
  ++t.affine_sources[ToString(s.affine_source)];
  return out;
}

std::optional<StepTables> PoorDetectionGate::Push(StepTables tables, bool detection_poor) {
  const bool links_disagree = tables.step.poor_detection;  // the tracker's link check
  std::optional<StepTables> out;
  if (pending_) {
    pending_->step.poor_detection =
        pending_detection_poor_ || (pending_links_disagree_ && links_disagree);
    out = std::move(pending_);
  }
  pending_ = std::move(tables);
  pending_links_disagree_ = links_disagree;
  pending_detection_poor_ = detection_poor;
  return out;
}

std::optional<StepTables> PoorDetectionGate::Flush() {
  if (!pending_) return std::nullopt;
  pending_->step.poor_detection = pending_detection_poor_ || pending_links_disagree_;
  std::optional<StepTables> out = std::move(pending_);
  pending_.reset();
  return out;
}

LoadedStep LoadStep(const Experiment& experiment, size_t k, const TrackOptions& options) {
  const ExperimentStep& step = experiment.steps.at(k);
  const std::string what = "step " + std::to_string(step.index);
  LoadedStep out;
  if (!step.grains.empty()) {
    const std::string path = ResolveExperimentPath(experiment, step.grains);
    const nlohmann::json j = LoadJsonFile(path);
    out.grains = GrainsFromJson(j, path);
    out.poor_detection = GrainsJsonPoorDetection(j);
    return out;
  }
  const StepImageRefs& refs = *step.images;
  StepImages images;
  std::string first;
  auto load = [&](const std::string& ref, cv::Mat* m) {
    if (ref.empty()) return;
    const std::string resolved = ResolveExperimentPath(experiment, ref);
    *m = ReadImage(resolved);
    if (first.empty()) {
      first = resolved;
    } else if (m->size() != images.white.size()) {
      throw std::runtime_error(what + ": " + resolved + " is " + std::to_string(m->cols) + " x " +
                               std::to_string(m->rows) + " px, but " + first + " is " +
                               std::to_string(images.white.cols) + " x " +
                               std::to_string(images.white.rows) + " px");
    }
  };
  load(refs.white, &images.white);
  load(refs.polarized, &images.polarized);
  load(refs.uv, &images.uv);
  StepResult result;
  try {
    result = DetectStep(images, options.detect);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(what + ": " + first + ": " + e.what());
  }
  out.grains = std::move(result.grains);
  out.warnings = std::move(result.warnings);
  out.poor_detection = result.detection && result.detection->quality.Poor();
  if (options.contacts.confirm && !images.polarized.empty()) {
    out.g2_map = ContactG2Map(images.polarized);
  }
  return out;
}

nlohmann::json TrackSummaryToJson(const TrackTotals& t,
                                  const TrackOptions& options,
                                  double px_per_mm) {
  const double steps = std::max(1, t.steps);
  nlohmann::json j;
  j["schema"] = "fringe.track/1";
  j["px_per_mm"] = px_per_mm;
  j["totals"] = {{"steps", t.steps},
                 {"grain_rows", t.grain_rows},
                 {"tracks", t.tracks},
                 {"matched", t.matched},
                 {"new", t.new_tracks},
                 {"lost", t.lost},
                 {"bridged", t.bridged},
                 {"ended", t.ended},
                 {"pair_contacts", t.pair_contacts},
                 {"wall_contacts", t.wall_contacts},
                 {"confirmed_contacts", t.confirmed_contacts},
                 {"steps_confirmed", t.steps_confirmed},
                 {"max_residual_px", t.max_residual_px}};
  j["per_step_mean"] = {{"grains", t.grain_rows / steps},
                        {"matched", t.matched / steps},
                        {"new", t.new_tracks / steps},
                        {"lost", t.lost / steps},
                        {"bridged", t.bridged / steps},
                        {"pair_contacts", t.pair_contacts / steps},
                        {"wall_contacts", t.wall_contacts / steps}};
  j["per_step_mean"]["z"] = t.z_steps > 0 ? nlohmann::json(t.z_sum / t.z_steps) : nlohmann::json();
  j["affine_sources"] = t.affine_sources;
  j["options"] = TrackOptionsToJson(options);
  return j;
}

}  // namespace fringe
