// Exact area of a disk inside an axis-aligned rectangle: the coverage of a pixel by a grain, so
// that rendered edges are exact area averages rather than sampled.
#ifndef FRINGE_IMAGING_CIRCLE_COVERAGE_H_
#define FRINGE_IMAGING_CIRCLE_COVERAGE_H_

namespace fringe {

// Area of {(x, y) : (x - cx)^2 + (y - cy)^2 <= r^2} within [x0, x1] x [y0, y1]. Exact up to
// rounding; 0 for empty rectangles or r <= 0.
double DiskRectangleArea(
    double cx, double cy, double r, double x0, double y0, double x1, double y1);

// Fraction of pixel (col, row) covered by the disk; the pixel is [col-0.5, col+0.5] x
// [row-0.5, row+0.5] (docs/physics.md, "Coordinates and units"). Fast paths for pixels wholly
// inside or outside.
double PixelCoverage(double cx, double cy, double r, int col, int row);

}  // namespace fringe

#endif  // FRINGE_IMAGING_CIRCLE_COVERAGE_H_
