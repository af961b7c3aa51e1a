// The circle of one detected grain, the common input of the per-grain measurements (G2,
// orientation). Image coordinates as docs/physics.md ("Coordinates and units") sets them: x the
// column, y the row, pixel centres on integers.
#ifndef FRINGE_IMAGING_GRAIN_CIRCLE_H_
#define FRINGE_IMAGING_GRAIN_CIRCLE_H_

namespace fringe {

struct GrainCircle {
  double x_px = 0.0;
  double y_px = 0.0;
  double radius_px = 0.0;
};

}  // namespace fringe

#endif  // FRINGE_IMAGING_GRAIN_CIRCLE_H_
