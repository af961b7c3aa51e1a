#include "forces/scene_guess.h"

#include <algorithm>
#include <cmath>
#include <set>
#include <stdexcept>
#include <string>
#include <utility>

namespace fringe {
namespace {

double WallAngle(Wall wall) {
  switch (wall) {
    case Wall::kLeft:
      return M_PI;
    case Wall::kRight:
      return 0.0;
    case Wall::kTop:
      return -M_PI / 2;
    case Wall::kBottom:
      return M_PI / 2;
    case Wall::kNone:
      break;
  }
  throw std::invalid_argument("no wall");
}

}  // namespace

Scene SceneFromDetection(const std::vector<GrainRecord>& grains,
                         const std::vector<ContactGuess>& contacts,
                         const Scene& optics) {
  Scene scene = optics;
  scene.allow_unbalanced = true;
  scene.grains.clear();
  scene.grains.reserve(grains.size());
  for (const GrainRecord& r : grains) {
    Grain g;
    g.id = r.id;
    g.x_px = r.x_px;
    g.y_px = r.y_px;
    g.radius_px = r.radius_px;
    g.theta_rad = r.theta_rad.value_or(0.0);
    scene.grains.push_back(g);
  }
  const int n = static_cast<int>(grains.size());
  std::set<std::pair<int, int>> pairs;
  std::set<std::pair<int, Wall>> walls;
  for (size_t k = 0; k < contacts.size(); ++k) {
    const ContactGuess& c = contacts[k];
    const std::string what = "contact " + std::to_string(k);
    if (c.a < 0 || c.a >= n || c.b < -1 || c.b >= n) {
      throw std::invalid_argument(what + ": grain index out of range [0, " + std::to_string(n) +
                                  ")");
    }
    Grain& a = scene.grains[c.a];
    if (c.b < 0) {
      if (c.wall == Wall::kNone) throw std::invalid_argument(what + ": neither partner nor wall");
      if (!walls.insert({c.a, c.wall}).second) continue;
      Contact w;
      w.angle_rad = WallAngle(c.wall);
      w.wall = c.wall;
      a.contacts.push_back(w);
      continue;
    }
    if (c.a == c.b)
      throw std::invalid_argument(what + ": grain " + std::to_string(a.id) + " paired with itself");
    if (!pairs.insert({std::min(c.a, c.b), std::max(c.a, c.b)}).second) continue;
    Grain& b = scene.grains[c.b];
    const double dx = b.x_px - a.x_px, dy = b.y_px - a.y_px;
    if (!(std::hypot(dx, dy) > 0.0)) {
      throw std::invalid_argument(what + ": grains " + std::to_string(a.id) + " and " +
                                  std::to_string(b.id) + " share a centre");
    }
    const double angle = std::atan2(dy, dx);
    Contact ca, cb;
    ca.angle_rad = angle;
    ca.partner_id = b.id;
    cb.angle_rad = std::remainder(angle + M_PI, 2.0 * M_PI);
    cb.partner_id = a.id;
    a.contacts.push_back(ca);
    b.contacts.push_back(cb);
  }
  return scene;
}

double EstimateLightLevel(const cv::Mat& linear, const Scene& scene) {
  std::vector<float> values;
  for (const Grain& g : scene.grains) {
    if (g.contacts.empty()) continue;
    const double r = 0.9 * g.radius_px;
    const int y0 = std::max(0, static_cast<int>(std::floor(g.y_px - r)));
    const int y1 = std::min(linear.rows - 1, static_cast<int>(std::ceil(g.y_px + r)));
    const int x0 = std::max(0, static_cast<int>(std::floor(g.x_px - r)));
    const int x1 = std::min(linear.cols - 1, static_cast<int>(std::ceil(g.x_px + r)));
    for (int y = y0; y <= y1; ++y) {
      const float* row = linear.ptr<float>(y);
      for (int x = x0; x <= x1; ++x) {
        if (std::hypot(x - g.x_px, y - g.y_px) <= r) values.push_back(row[x]);
      }
    }
  }
  if (values.empty()) return 0.0;
  const size_t k = static_cast<size_t>(0.99 * static_cast<double>(values.size() - 1));
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(k), values.end());
  return std::max(0.01, static_cast<double>(values[k]));
}

}  // namespace fringe
