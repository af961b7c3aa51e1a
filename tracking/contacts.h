// Contacts of one step (issue 5 §4). Candidates: grain pairs whose centre distance is below
// R_i + R_j + gap_px, and grains within R + gap_px of a known wall. Optionally each candidate is
// checked on the G^2 map of the step's polarized image (the PEGS approach): the mean G^2 in a
// small disk just inside each grain at the contact point must reach a threshold on both grains
// (on the one grain for a wall). Coordination Z (tracking/coordination.h) counts the candidates.
#ifndef FRINGE_TRACKING_CONTACTS_H_
#define FRINGE_TRACKING_CONTACTS_H_

#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "imaging/step_detector.h"
#include "tracking/experiment.h"

namespace fringe {

enum class WallSide { kNone, kXLeft, kXRight, kYTop, kYBottom };
std::string ToString(WallSide wall);  // "", "x_left", "x_right", "y_top", "y_bottom"

struct ContactOptions {
  double gap_px = 1.0;  // a candidate when centre distance < R_i + R_j + gap_px, px, [0, 1000]
  bool walls = true;    // wall contacts, on steps whose walls are known
  bool confirm = true;  // check candidates on G^2 when the step has a polarized image
  double confirm_radius_factor = 0.15;  // G^2 disk radius, in radii of its grain, (0, 0.5]
  double confirm_g2 = 5e-3;             // least mean G^2 in each disk, 1/px^2, >= 0

  // Throws std::invalid_argument "ContactOptions.<field> = <value>: must be ...".
  void Check() const;
};

struct GrainContact {
  int a = 0;                        // index into the step's grains
  int b = -1;                       // index of the partner, -1 for a wall
  WallSide wall = WallSide::kNone;  // the wall, when b = -1
  double gap_px = 0.0;              // centre distance - R_a - R_b (or wall distance - R_a)
  std::optional<bool> confirmed;    // from G^2; absent when not checked
};

// Candidates, pairs first (a < b by index, sorted), then wall contacts (sorted by grain, wall).
// O(N) through a cell list. `walls` may be absent.
std::vector<GrainContact> FindContacts(const std::vector<GrainRecord>& grains,
                                       const std::optional<Walls>& walls,
                                       const ContactOptions& options);

// The disk of the G^2 check on grain `g` towards the contact point in direction (ux, uy) (unit):
// centre and radius, px. It sits inside the grain against its rim (1 px in from the rim).
struct ProbeDisk {
  double x = 0.0, y = 0.0, radius = 0.0;
};
ProbeDisk ContactProbe(const GrainRecord& g, double ux, double uy, const ContactOptions& options);

// Mean of a CV_32FC1 map over the pixels whose centres lie within the disk; nullopt when none do
// (the disk is off the image).
std::optional<double> MeanInProbe(const cv::Mat& map, const ProbeDisk& disk);

// Sets `confirmed` on every contact from a G^2 map (CV_32FC1, 1/px^2, e.g.
// imaging/gradient_squared.h's FourDirectionGradientSquared of the unit polarized image).
// A probe off the image counts as not confirmed. Throws std::invalid_argument for a map of
// another type.
void ConfirmContacts(const std::vector<GrainRecord>& grains,
                     const cv::Mat& g2_map,
                     const ContactOptions& options,
                     std::vector<GrainContact>* contacts);

// The G^2 map used for confirmation: a gray (or colour: luminance) polarized image of any depth
// to [0, 1], then the four-direction G^2 (physics.md §4).
cv::Mat ContactG2Map(const cv::Mat& polarized);

}  // namespace fringe

#endif  // FRINGE_TRACKING_CONTACTS_H_
