#include "studies/dem_scene.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "util/json_reader.h"
#include "util/numeric_table.h"

namespace fringe {
namespace {

constexpr double kPi = 3.14159265358979323846;

// The rows of `table` at `step` (the column "step"), in order.
std::vector<size_t> RowsAt(const Table& table, int step) {
  std::vector<size_t> rows;
  const auto& s = table.Column("step");
  for (size_t i = 0; i < s.size(); ++i)
    if (s[i] == step) rows.push_back(i);
  return rows;
}

double Wrap(double v, double lo, double length) {
  double u = std::fmod(v - lo, length);
  if (u < 0.0) u += length;
  return lo + u;
}

// The periodic box of the step, mm.
struct DemBox {
  double xlo = 0, ylo = 0, lx = 0, ly = 0;
};

// The camera scale the import wrote its radii at (import.json's units.px_per_mm).
double ImportPxPerMm(const std::string& dir) {
  const std::string import_path = dir + "/import.json";
  if (!std::filesystem::exists(import_path)) {
    throw std::runtime_error(dir + ": no import.json (a folder written by fringe import dem)");
  }
  const nlohmann::json meta = LoadJsonFile(import_path);
  JsonObjectReader summary(meta, "", import_path);
  return JsonObjectReader(summary.Required("units"), "/units", import_path)
      .RequiredNumber("px_per_mm", Bounds::Positive());
}

// energy.csv's box at the step; only orthogonal boxes.
DemBox ReadBox(const std::string& dir, int step, const std::string& where) {
  const Table energy =
      ReadCsv(dir + "/energy.csv", {"step", "box_xlo", "box_ylo", "box_lx", "box_ly", "box_xy"});
  const std::vector<size_t> erow = RowsAt(energy, step);
  if (erow.size() != 1) {
    throw std::runtime_error(where + ": not in energy.csv (steps 0.." +
                             std::to_string(energy.rows() == 0 ? 0 : energy.rows() - 1) + ")");
  }
  DemBox box;
  box.xlo = energy.Complete("box_xlo")[erow[0]];
  box.ylo = energy.Complete("box_ylo")[erow[0]];
  box.lx = energy.Complete("box_lx")[erow[0]];
  box.ly = energy.Complete("box_ly")[erow[0]];
  if (energy.Complete("box_xy")[erow[0]] != 0.0) {
    throw std::runtime_error(where + ": a triclinic box (tilt " +
                             std::to_string(energy.Column("box_xy")[erow[0]]) +
                             " mm): only orthogonal boxes are drawn");
  }
  return box;
}

// The image of the box with its margin, and the material and image specs of the render.
void FrameScene(const DemBox& box,
                double margin,
                const DemSceneOptions& o,
                const std::string& where,
                Scene* scene) {
  scene->image.px_per_mm = o.px_per_mm;
  scene->image.width = static_cast<int>(std::ceil((box.lx + 2 * margin) * o.px_per_mm));
  scene->image.height = static_cast<int>(std::ceil((box.ly + 2 * margin) * o.px_per_mm));
  if (scene->image.width > 65535 || scene->image.height > 65535) {
    throw std::runtime_error(where + ": the box is " + std::to_string(scene->image.width) + " x " +
                             std::to_string(scene->image.height) +
                             " px at this --px-per-mm (at most 65535 a side)");
  }
  scene->material.fringe_value_N_per_m = o.fringe_value_N_per_m;
  scene->material.thickness_mm = o.thickness_mm;
  scene->white = WhiteImageSpec();
  scene->polarized = PolarizedImageSpec();
  scene->uv = UvImageSpec();
}

// The grains of the step wrapped into the box, and where each went.
struct PlacedGrains {
  std::map<int, size_t> index;   // grain id -> scene grain
  std::vector<double> xmm, ymm;  // wrapped centre per scene grain, mm
};

PlacedGrains PlaceGrains(const Table& tracks,
                         const std::vector<size_t>& trows,
                         const DemBox& box,
                         double margin,
                         double import_ppm,
                         const DemSceneOptions& o,
                         Scene* scene) {
  PlacedGrains placed;
  for (size_t r : trows) {
    Grain g;
    g.id = static_cast<int>(tracks.Column("grain_id")[r]);
    const double x = Wrap(tracks.Column("x_mm")[r], box.xlo, box.lx);
    const double y = Wrap(tracks.Column("y_mm")[r], box.ylo, box.ly);
    placed.xmm.push_back(x);
    placed.ymm.push_back(y);
    g.x_px = (x - box.xlo + margin) * o.px_per_mm;
    g.y_px = (y - box.ylo + margin) * o.px_per_mm;
    g.radius_px = tracks.Column("radius")[r] / import_ppm * o.px_per_mm;
    const double theta = tracks.Column("theta")[r];
    g.theta_rad = std::isfinite(theta) ? theta : 0.0;
    placed.index[g.id] = scene->grains.size();
    scene->grains.push_back(g);
  }
  return placed;
}

// contacts.csv's contacts at the step, on both grains (a wall contact on its one grain), their
// forces scaled; out->contacts counts them.
void AddContacts(const std::string& dir,
                 const DemSceneOptions& o,
                 const std::string& where,
                 const DemBox& box,
                 const PlacedGrains& placed,
                 DemSceneResult* out) {
  const std::vector<double>& xmm = placed.xmm;
  const std::vector<double>& ymm = placed.ymm;
  const double xlo = box.xlo, ylo = box.ylo, lx = box.lx, ly = box.ly;
  Scene& scene = out->scene;
  const Table contacts =
      ReadCsv(dir + "/contacts.csv", {"step", "grain_a", "grain_b", "normal_N", "tangential_N"});
  for (size_t r : RowsAt(contacts, o.step)) {
    const int a = static_cast<int>(contacts.Column("grain_a")[r]);
    const int b = static_cast<int>(contacts.Column("grain_b")[r]);
    const double fn = contacts.Column("normal_N")[r];
    const double ft = contacts.Column("tangential_N")[r];
    if (!std::isfinite(fn)) {
      throw std::runtime_error(dir + "/contacts.csv: step " + std::to_string(o.step) +
                               ": contact " + std::to_string(a) + "-" + std::to_string(b) +
                               " has no normal_N (a dump without forces cannot be drawn)");
    }
    const auto ia = placed.index.find(a);
    if (ia == placed.index.end())
      throw std::runtime_error(where + ": contact names grain " + std::to_string(a));
    const size_t i = ia->second;
    Contact ca;
    ca.normal_N = fn * o.force_scale;
    ca.tangential_N = (std::isfinite(ft) ? ft : 0.0) * o.force_scale;
    if (b < 0) {
      // A wall: towards the nearest box edge (the importer's rule).
      const double d[4] = {xmm[i] - xlo, xlo + lx - xmm[i], ymm[i] - ylo, ylo + ly - ymm[i]};
      const int side = static_cast<int>(std::min_element(d, d + 4) - d);
      const double angles[4] = {kPi, 0.0, -0.5 * kPi, 0.5 * kPi};
      const Wall walls[4] = {Wall::kLeft, Wall::kRight, Wall::kTop, Wall::kBottom};
      ca.angle_rad = angles[side];
      ca.wall = walls[side];
      scene.grains[i].contacts.push_back(ca);
      ++out->contacts;
      continue;
    }
    const auto ib = placed.index.find(b);
    if (ib == placed.index.end())
      throw std::runtime_error(where + ": contact names grain " + std::to_string(b));
    const size_t j = ib->second;
    double dx = xmm[j] - xmm[i], dy = ymm[j] - ymm[i];
    dx -= lx * std::round(dx / lx);  // the partner's nearest image
    dy -= ly * std::round(dy / ly);
    ca.angle_rad = std::atan2(dy, dx);
    ca.partner_id = b;
    Contact cb = ca;
    cb.angle_rad = ca.angle_rad + (ca.angle_rad > 0.0 ? -kPi : kPi);
    cb.partner_id = a;
    // The tangential component keeps its value on b's side: both the force and the direction
    // (-sin, cos) turn round.
    scene.grains[i].contacts.push_back(ca);
    scene.grains[j].contacts.push_back(cb);
    ++out->contacts;
  }
}

// The worst force and torque imbalance over the grains, and the scene's tolerance from them.
void MeasureBalance(DemSceneResult* out) {
  Scene& scene = out->scene;
  for (const Grain& g : scene.grains) {
    double fx = 0, fy = 0, t = 0, total = 0;
    for (const Contact& c : g.contacts) {
      const double n[2] = {std::cos(c.angle_rad), std::sin(c.angle_rad)};
      fx += -c.normal_N * n[0] - c.tangential_N * n[1];
      fy += -c.normal_N * n[1] + c.tangential_N * n[0];
      t += c.tangential_N;
      total += std::hypot(c.normal_N, c.tangential_N);
    }
    if (total <= 0.0) continue;
    out->worst_force_imbalance = std::max(out->worst_force_imbalance, std::hypot(fx, fy) / total);
    out->worst_torque_imbalance = std::max(out->worst_torque_imbalance, std::abs(t) / total);
  }
  scene.force_balance_tolerance = std::min(
      1.0, std::max(1e-3, 1.5 * std::max(out->worst_force_imbalance, out->worst_torque_imbalance)));
}

}  // namespace

DemSceneResult SceneFromDemStep(const std::string& dir, const DemSceneOptions& o) {
  if (!(o.px_per_mm > 0.0) || !(o.force_scale > 0.0) || !(o.fringe_value_N_per_m > 0.0) ||
      !(o.thickness_mm > 0.0)) {
    throw std::invalid_argument("--px-per-mm, --force-scale, --fringe-value, --thickness: > 0");
  }
  const double import_ppm = ImportPxPerMm(dir);
  const std::string where = dir + ": step " + std::to_string(o.step);
  const DemBox box = ReadBox(dir, o.step, where);

  const Table tracks =
      ReadCsv(dir + "/tracks.csv", {"step", "grain_id", "x_mm", "y_mm", "radius", "theta"});
  const std::vector<size_t> trows = RowsAt(tracks, o.step);
  if (trows.empty()) throw std::runtime_error(where + ": no grains in tracks.csv");
  double rmax = 0.0;
  for (size_t r : trows) rmax = std::max(rmax, tracks.Column("radius")[r] / import_ppm);
  const double margin = o.margin_mm >= 0.0 ? o.margin_mm : rmax;

  DemSceneResult out;
  FrameScene(box, margin, o, where, &out.scene);
  const PlacedGrains placed = PlaceGrains(tracks, trows, box, margin, import_ppm, o, &out.scene);
  AddContacts(dir, o, where, box, placed, &out);
  MeasureBalance(&out);
  ValidateScene(out.scene, where);
  return out;
}

}  // namespace fringe
