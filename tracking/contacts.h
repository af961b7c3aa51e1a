// Contacts of one step. Candidates: grain pairs whose centre distance is
// below R_i + R_j + tolerance, and grains within R + tolerance of a known wall. Optionally each
// candidate is checked on the G^2 map of the step's polarized image (the PEGS approach): the mean
// G^2 in a small disk just inside each grain at the contact point must reach a threshold on both
// grains (on the one grain for a wall). Coordination Z (tracking/coordination.h) counts the
// candidates.
//
// Both thresholds come from the frame by default, since neither is a constant of the rig. The
// tolerance: on real frames the visible edge lies inside the physical one, so touching grains
// look a few px apart (3-7 px on the PeGS frame tests/data/pegs/pegs_step09-0001.jpg, while
// renders touch at 0). In a packing nearly every grain touches its nearest neighbour, so the
// median nearest-neighbour gap is the frame's contact offset; edge offsets vary grain to grain,
// and touching grains' gaps reach about twice it (2.6-6.3 px around a median of 3.6 on that
// frame), hence tolerance = offset + max(gap_px, offset). The G^2 threshold: a multiple of the
// frame's rim baseline, the lowest decile of the same probe placed at 16 angles round every
// grain, whatever the camera's gain, bit depth and noise (JPEG noise alone makes 3e-5 /px^2 on
// that frame, loaded contacts 1e-4 - 6e-4; renders at sigma 0.02 differ by orders).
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
  // The tolerance: gap_px alone, or with gap_auto the frame's contact offset + max(gap_px,
  // offset), capped at max_gap_radius_factor x the median radius. px, [0, 1000].
  double gap_px = 1.0;
  bool gap_auto = true;
  double max_gap_radius_factor = 0.2;  // (0, 1]
  bool walls = true;                   // wall contacts, on steps whose walls are known
  bool confirm = true;  // check candidates on G^2 when the step has a polarized image
  double confirm_radius_factor = 0.15;  // G^2 disk radius, in radii of its grain, (0, 0.5]
  double confirm_g2 = 0.0;              // least mean G^2 in each disk, 1/px^2, >= 0
  double confirm_relative = 3.0;        // and at least this x the frame's rim baseline, >= 0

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

// What the rule chose on one frame.
struct ContactRule {
  double offset_px = 0.0;     // median nearest-neighbour gap, >= 0 (0 without gap_auto)
  double tolerance_px = 0.0;  // the candidates' gap bound
  double baseline_g2 = 0.0;   // rim baseline of the G^2 map, 1/px^2 (set by ConfirmContacts)
  double threshold_g2 = 0.0;  // the probes' bound, max(confirm_g2, confirm_relative x baseline)
};

// Walls at the packing's extremes: the box of the grains' edges (min x - R, max x + R, ...), for
// a frame whose cell walls are not known (a confined packing's outer grains press on them; in a
// crop of a larger packing, on grains outside the view). Confirmation sorts out which carry
// load. Throws std::invalid_argument without grains.
Walls WallsFromPacking(const std::vector<GrainRecord>& grains);

// The tolerance of FindContacts on these grains (offset_px and tolerance_px).
ContactRule ContactGapRule(const std::vector<GrainRecord>& grains, const ContactOptions& options);

// Candidates, pairs first (a < b by index, sorted), then wall contacts (sorted by grain, wall).
// O(N) through a cell list. `walls` may be absent. `rule`, when given, receives the tolerance.
std::vector<GrainContact> FindContacts(const std::vector<GrainRecord>& grains,
                                       const std::optional<Walls>& walls,
                                       const ContactOptions& options,
                                       ContactRule* rule = nullptr);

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
// another type. `rule`, when given, receives the baseline and the threshold.
void ConfirmContacts(const std::vector<GrainRecord>& grains,
                     const cv::Mat& g2_map,
                     const ContactOptions& options,
                     std::vector<GrainContact>* contacts,
                     ContactRule* rule = nullptr);

// The rim baseline: the lowest decile of the probe's mean G^2 at 16 rim angles of every grain
// (probes off the image skipped); 0 without grains.
double RimBaselineG2(const std::vector<GrainRecord>& grains,
                     const cv::Mat& g2_map,
                     const ContactOptions& options);

// The G^2 map used for confirmation: a gray (or colour: luminance) polarized image of any depth
// to [0, 1], then the four-direction G^2 (docs/physics.md, "Grain pressure, energy and G²").
cv::Mat ContactG2Map(const cv::Mat& polarized);

}  // namespace fringe

#endif  // FRINGE_TRACKING_CONTACTS_H_
