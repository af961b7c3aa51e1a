#include "tracking/coordination.h"

namespace fringe {

Coordination ComputeCoordination(int grains,
                                 const std::vector<GrainContact>& contacts,
                                 bool only_confirmed) {
  Coordination c;
  c.contacts.assign(grains, 0);
  for (const GrainContact& k : contacts) {
    if (only_confirmed && !(k.confirmed && *k.confirmed)) continue;
    ++c.contacts[k.a];
    if (k.b >= 0) ++c.contacts[k.b];
  }
  long long sum = 0;
  for (const int n : c.contacts) {
    if (n < 2) {
      ++c.rattlers;
    } else {
      ++c.bearing;
      sum += n;
    }
  }
  if (c.bearing > 0) c.z = static_cast<double>(sum) / c.bearing;
  return c;
}

}  // namespace fringe
