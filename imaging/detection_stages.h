// The stages of grain detection (imaging/disk_finder.h), each a function of its own so that a
// detection mode is a choice of stages: foreground model, threshold, radius estimate, disk or rim
// score, peak picking, sub-pixel fit, self-check. FindGrains strings them together; the tests
// (tests/imaging/detection_stages_test.cc) check each alone.
//
// Conventions: images are in OpenCV's layout; "map" is a CV_32FC1 foreground map normalised so
// that background ~ 0 and grain ~ 1; "binary" is CV_8UC1 with 255 for grain; "region" is the
// rectangle of pixel centres grains may occupy (the image, or the cell inside the walls).
#ifndef FRINGE_IMAGING_DETECTION_STAGES_H_
#define FRINGE_IMAGING_DETECTION_STAGES_H_

#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace fringe {
namespace detection {

double Median(std::vector<double> v);

struct OtsuSplit {
  double threshold = 0.0;
  double low_mean = 0.0;   // mean of the values below the threshold
  double high_mean = 0.0;  // and above
};
// Otsu's threshold of a CV_32FC1 map over 1024 bins between its minimum and maximum (a regular
// subsample of about 1e6 values for larger maps).
OtsuSplit Otsu(const cv::Mat& map);

// ---- 1. Foreground model -------------------------------------------------------------------
// Two intensity/colour classes of the whole frame, and which of them is the grain class. The
// border plays no part: the frame is split into two classes (Otsu along the principal colour
// axis), and each class in turn is tried as the grain class on a reduced copy: the one whose
// regions the disks of the estimated (or given) radii explain best (DiskEvidence) is the grain
// class.
enum class Polarity { kAuto, kGrainDarker, kGrainBrighter };
std::string ToString(Polarity polarity);  // "auto", "dark", "bright"

struct ColourClasses {
  std::vector<double> low;   // mean colour of the class below the split (BGR or gray), [0, 1]
  std::vector<double> high;  // and above
  double separation = 0.0;   // |high - low|, fraction of full scale
};
// The two classes of `image` (8/16-bit or float, 1 or 3 channels) along its first principal
// colour axis, from a subsample of about `max_samples` pixels.
ColourClasses SplitColourClasses(const cv::Mat& image, int max_samples = 200000);

// Robust pixel noise of a frame, fraction of full scale: 1.4826 MAD of horizontal neighbour
// differences / sqrt 2 (edges are a small minority of pixels), on the first channel.
double PixelNoiseSigma(const cv::Mat& image);

// The projection map: 0 at colour `background`, 1 at colour `grain`, linear in between (BGR
// order for colour images). CV_32FC1 at the image's size.
cv::Mat ProjectionMap(const cv::Mat& image,
                      const std::vector<double>& background,
                      const std::vector<double>& grain);

struct DiskEvidence {
  double explained = 0.0;  // share of the binary's grain pixels inside the disks found
  double purity = 0.0;     // share of the disks' pixels that the binary calls grain
  int disks = 0;
  std::vector<double> radii_px;  // estimated (or given) radii at full resolution
  double Score() const { return explained * purity; }
};
// How well disks explain the grain class of `binary` (full resolution): on a copy reduced to
// about 0.3 MP, radii estimated (or the given ones), disks scored, peaks picked, and the union of
// the disks compared with the binary. Cheap: a few ms on an 18 MP frame.
DiskEvidence MeasureDiskEvidence(const cv::Mat& binary, const std::vector<double>& given_radii);

// ---- 2. Threshold --------------------------------------------------------------------------
// The particle / background binary of a normalised map: `map > level`, or (adaptive, needs
// `window_radius_px` > 0) `map > local mean over 8 radii` clamped to [0.2, 0.8]; ANDed with
// `inside_region` when it is not empty.
cv::Mat Binarize(const cv::Mat& map,
                 double level,
                 bool adaptive,
                 double window_radius_px,
                 const cv::Mat& inside_region);

// ---- 3. Radius estimate --------------------------------------------------------------------
// One or two size classes from the distance transform of the opened binary: one peak per
// grain, peaks of grains cut by `region`'s border left out, fragments dropped, then the best
// 1-D two-means split. Empty when no region is 4 px or more across.
std::vector<double> EstimateRadii(const cv::Mat& binary,
                                  const cv::Rect2d& region,
                                  double max_radius_px);

// ---- 4. Scores -----------------------------------------------------------------------------
// A score map at a coarse level s: score(x, y) belongs to the full-resolution centre
// (s x + (s - 1) / 2 - s * pad, ...) : the map extends `pad` coarse pixels beyond the image on
// every side, so grains whose centre lies just outside the image can be found.
struct ScoreMap {
  cv::Mat score;  // CV_32FC1; -1 where no centre is possible
  int scale = 1;
  int pad = 0;
  cv::Point2d FullResolution(double x, double y) const {
    return {scale * (x - pad) + 0.5 * (scale - 1), scale * (y - pad) + 0.5 * (scale - 1)};
  }
};

// Disk-minus-ring score of a binary for each radius (full-resolution px): the fraction of grain
// in the disk minus that in a ring of `ring_width` x r around it, each normalised by its part
// inside `inside_region` (so cut grains score like whole ones). A centre needs `min_inside` of
// its disk inside the region.
std::vector<ScoreMap> DiskScores(const cv::Mat& binary,
                                 const cv::Mat& inside_region,
                                 const std::vector<double>& radii_px,
                                 int scale,
                                 double ring_width,
                                 double min_inside);

// Rim evidence of a gray image for each radius: the mean over a thin ring of w cos 2(psi - phi),
// where psi is the gradient direction at a ring pixel, phi its angle seen from the centre and
// w = |g|^2 / (|g|^2 + g0^2) a saturating edge weight (g0 from the image's gradient noise). A
// full circle of edges scores about the ring's edge fill; isotropic texture (fringes, noise)
// scores about 0 whatever its contrast, so bright fringes inside a grain do not make a centre.
std::vector<ScoreMap> RimScores(const cv::Mat& gray_unit,
                                const cv::Mat& inside_region,
                                const std::vector<double>& radii_px,
                                int scale);

// ---- 5. Peak picking -----------------------------------------------------------------------
struct Candidate {
  double x = 0.0, y = 0.0;  // full-resolution px
  int size_class = 0;
  double score = 0.0;
};
// Local maxima of each class's score above `min_score` (parabolic sub-cell position), then the
// greedy suppression across classes, best score first: no two accepted circles overlap by more
// than `max_overlap` of the smaller radius (plus one coarse pixel of slack).
std::vector<Candidate> PickPeaks(const std::vector<ScoreMap>& scores,
                                 const std::vector<double>& radii_px,
                                 double min_score,
                                 double max_overlap);

// ---- 6. Sub-pixel fit ----------------------------------------------------------------------
struct CircleFit {
  double x = 0.0, y = 0.0, r = 0.0, rms = 0.0;
  int points = 0;
  bool ok = false;
};
// Least-squares circle through points (algebraic start, then Gauss-Newton on the geometric
// distances, points beyond 3 robust sigmas rejected). With `fixed_radius` > 0 only the centre is
// fitted: the fit a short visible arc needs, where centre and radius trade off.
CircleFit FitCircle(std::vector<cv::Point2d> points, double fixed_radius = 0.0);

// Sub-pixel positions along rays from (cx, cy) where the normalised map falls through the level
// half-way between `inside_level` and `background_level`, between radii r_lo and r_hi; rays that
// leave `region` before the edge give no point (and set *cut); a ray that starts outside
// `region` (a centre beyond the image edge) starts where it enters it, inside the grain.
// With level_radius > 0 each ray uses its own plateaus 3-6 px either side of that radius.
struct EdgeScan {
  double r_lo = 0.0, r_hi = 0.0;
  double inside_level = 1.0, background_level = 0.0;
  int rays = 64;
  double level_radius = 0.0;
};
std::vector<cv::Point2d> EdgePoints(const cv::Mat& map,
                                    const cv::Rect2d& region,
                                    double cx,
                                    double cy,
                                    const EdgeScan& scan,
                                    bool* cut);

struct Circle {
  double x = 0.0, y = 0.0, r = 0.0;
};

// What a frame's rims look like, measured around fitted circles.
struct RimModel {
  // Outward step of a rim's outer boundary: +1 rising, -1 falling, 0 unknown (either sign).
  int sign = 0;
  double rim_level = 0.0;  // median over the circles of their median level 1 px inside the edge
  double gap_level = 0.0;  // median of the pixels more than 1.05 r (and 2 px) from all grains
  // The typical edge: the median over circles of their median radial derivative at r (the
  // strongest within 1 px), per px; 0 unknown.
  double edge_strength = 0.0;
};
// The sign comes from the two levels (gaps brighter than rims: rising): on one grain of a dense
// packing the edges of its neighbours' rims can outweigh its own outer boundary, the frame's
// levels cannot. `circles` are fitted rims; `all_grains` every grain there may be (candidates
// will do), which the gaps avoid. Unknown with fewer than 8 circles or 64 gap samples in
// `region`.
RimModel MeasureRimModel(const cv::Mat& gray_unit,
                         const cv::Rect2d& region,
                         const std::vector<Circle>& circles,
                         const std::vector<Circle>& all_grains,
                         int rays);

// Sub-pixel rim positions of a gray image along rays from (cx, cy) within +-20 % of `radius`.
// The grain's edge is the outermost strong extremum of its median radial-derivative profile (a
// rim's outer boundary): of the model's sign and at least half its edge strength, or with an
// unknown model of either sign and at least half the profile's largest. On each ray
// the edge taken is, of the derivative's extrema of that sign standing 4 noise levels above zero
// and with the grain's rim level just inside them, the one nearest the grain's edge (parabolic
// interpolation): the inner boundary of a rim over a bright fringe, or a neighbour's rim, is
// not. `gray_unit` is smoothed by a 1 px Gaussian; `pixel_noise` is the unsmoothed frame's
// (PixelNoiseSigma).
std::vector<cv::Point2d> RimPoints(const cv::Mat& gray_unit,
                                   const cv::Rect2d& region,
                                   double cx,
                                   double cy,
                                   double radius,
                                   int rays,
                                   double pixel_noise,
                                   const RimModel& model,
                                   bool* cut);

// Share of a circle's rim (fraction of its length) that lies inside `region`.
double VisibleRimFraction(double cx, double cy, double r, const cv::Rect2d& region);

// ---- 7. Self-check -------------------------------------------------------------------------
// Share of `binary`'s grain pixels inside the union of `circles` (explained) and share of the
// union's pixels (inside `inside_region`) that are grain (purity), on a regular subsample.
void ExplainedAndPurity(const cv::Mat& binary,
                        const cv::Mat& inside_region,
                        const std::vector<Circle>& circles,
                        double* explained,
                        double* purity);

}  // namespace detection
}  // namespace fringe

#endif  // FRINGE_IMAGING_DETECTION_STAGES_H_
