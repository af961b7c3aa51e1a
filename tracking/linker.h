// Persistent grain ids across shear steps. Each step, every live track's last centre
// is carried forward by the step's affine map (tracking/affine.h: from the walls, or fitted to a
// first pass of confident matches), and the new step's grains are assigned to those predictions
// globally (tracking/assignment.h) within a gating radius (and between grains of about the same
// radius), minimising the sum of squared residuals with a cost of gate^2 / 2 for each track or
// grain left over. A second assignment, over what is
// left, links tracks that were missed at the previous step (bridging, one step at most, predicted
// through both steps' maps). Grains left after both start new tracks (ids in the order of their
// ids in the step's table); tracks missed twice end.
#ifndef FRINGE_TRACKING_LINKER_H_
#define FRINGE_TRACKING_LINKER_H_

#include <optional>
#include <string>
#include <vector>

#include "imaging/step_detector.h"
#include "tracking/affine.h"
#include "tracking/assignment.h"
#include "tracking/experiment.h"

namespace fringe {

// Where a step's affine map comes from.
enum class AffineSource {
  kAuto,   // walls when this step and the previous one both give them, else a fit
  kWalls,  // the walls (an error when a step lacks them)
  kFit,    // least squares to confident matches, always (walls ignored)
  kNone,   // identity: no affine correction (non-affine = measured displacement)
  kBox,    // a simulation's periodic box (fringe import dem; not a linking option)
};
std::string ToString(AffineSource source);                     // ..., "none", "box"
AffineSource AffineSourceFromString(const std::string& name);  // throws std::invalid_argument

struct LinkOptions {
  double gate_px = 0.0;  // largest residual |centre - prediction| of a link, px; 0 = the factor
                         // below x the median radius of the earlier step's grains; >= 0
  double gate_radius_factor = 1.0;  // gate in grain radii when gate_px = 0, (0, 10]; 1 = half
                                    // the centre spacing of touching equal grains
  bool bridge = true;               // link a grain missed for one step
  AffineSource affine = AffineSource::kAuto;  // where each step's affine map comes from
  double fit_ratio = 0.5;  // fit's first pass: a link is confident when its grain is nearer than
                           // this x the second-nearest one (and no other track chose it), (0, 1]
  double fit_min_spread_px = 1.0;  // the fit's points must spread at least this far across
                                   // their principal axis (else: degenerate, an error), > 0
  double fit_trim = 3.0;           // the refit drops links whose residual exceeds this x the RMS
                                   // residual (and 2% of the gate), >= 1
  double radius_tolerance = 0.15;  // no link between grains whose radii differ by more than this
                                   // fraction of the larger (grains keep their size), (0, 10]

  // Throws std::invalid_argument "LinkOptions.<field> = <value>: must be ...".
  void Check() const;
};

// One grain of the new step, in the order of the step's table.
struct LinkedGrain {
  int track_id = -1;
  bool has_previous = false;  // false: it starts a track
  bool bridged = false;       // linked across one missed step
  GrainRecord previous;       // the track's previous appearance (when has_previous)
  double affine_x_px = 0.0;   // `previous` carried to this step by the affine map(s)
  double affine_y_px = 0.0;
};

struct LinkStats {
  int grains = 0;
  int matched = 0;     // grains linked to an existing track (bridged included)
  int bridged = 0;     // of those, across a missed step
  int new_tracks = 0;  // grains starting a track
  int lost = 0;        // tracks present at the previous step not found at this one
  int ended = 0;       // tracks that end here (missed twice, or once without bridging)
  std::optional<double> max_residual_px;  // largest |centre - prediction| over the links
  std::optional<double> rms_residual_px;
  AffineSource affine_source = AffineSource::kNone;  // kWalls, kFit or kNone (first step)
  Affine affine;                                     // previous step -> this step
  int fit_links = 0;                                 // links the final fit used (kFit)
  double gate_px = 0.0;
  AssignmentStats assignment;
};

struct LinkResult {
  std::vector<LinkedGrain> grains;
  LinkStats stats;
};

class Linker {
 public:
  // Throws from options.Check().
  explicit Linker(const LinkOptions& options);

  // Links the next step's grains. `walls` are this step's (if known); `what` names the step in
  // error messages ("step 12"). Throws std::runtime_error for a degenerate or impossible affine
  // fit and when kWalls lacks walls.
  LinkResult Add(const std::vector<GrainRecord>& grains,
                 const std::optional<Walls>& walls,
                 const std::string& what);

  int tracks_started() const { return next_id_; }

 private:
  struct Track {
    int id = 0;
    GrainRecord last;               // last appearance
    double at_x = 0.0, at_y = 0.0;  // `last` carried to the latest step (== last if seen there)
    int missed = 0;                 // steps missed since `last` (0 or 1)
  };

  Affine ChooseMap(const std::vector<GrainRecord>& grains,
                   const std::optional<Walls>& walls,
                   const std::string& what,
                   LinkStats* stats);
  // Assigns `grains[free]` to `rows` predictions within `gate`; returns per row the grain index.
  std::vector<int> Assign(const std::vector<double>& px,
                          const std::vector<double>& py,
                          const std::vector<double>& radius,
                          const std::vector<GrainRecord>& grains,
                          const std::vector<int>& free,
                          double gate,
                          AssignmentStats* stats);

  LinkOptions options_;
  std::vector<Track> tracks_;
  std::optional<Walls> last_walls_;
  Affine last_map_;
  bool started_ = false;
  int next_id_ = 0;
  // Scratch, reused between steps.
  std::vector<double> gx_, gy_;
};

}  // namespace fringe

#endif  // FRINGE_TRACKING_LINKER_H_
