// Coordination of a step: every contact (grain pairs and walls) counts once for each
// grain it touches. A grain with fewer than 2 contacts is a rattler; Z is the mean number of
// contacts of the force-bearing grains (>= 2 contacts), walls included, rattlers excluded (one
// pass, not iterated: the rule of imaging/synthetic/packing.h's report, so truth and tracking
// agree).
#ifndef FRINGE_TRACKING_COORDINATION_H_
#define FRINGE_TRACKING_COORDINATION_H_

#include <optional>
#include <vector>

#include "tracking/contacts.h"

namespace fringe {

struct Coordination {
  std::vector<int> contacts;  // per grain
  int rattlers = 0;           // grains with < 2 contacts
  int bearing = 0;            // grains with >= 2 contacts
  std::optional<double> z;    // mean contacts of the bearing grains; absent when none
};

// Over `contacts` of a step with `grains` grains; with only_confirmed, contacts whose confirmed is
// not true are left out.
Coordination ComputeCoordination(int grains,
                                 const std::vector<GrainContact>& contacts,
                                 bool only_confirmed = false);

}  // namespace fringe

#endif  // FRINGE_TRACKING_COORDINATION_H_
