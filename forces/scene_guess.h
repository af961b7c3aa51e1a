// The forces' starting scene from a detected step: `fringe forces --grains`.
// Grains (id, centre, radius) from a grains.json, contacts from the tracking rule or a
// contacts.csv, and the optics (image scale, material, the polarized image's description, the
// effects) from a template scene or the defaults. Forces start at zero; the fit finds them.
#ifndef FRINGE_FORCES_SCENE_GUESS_H_
#define FRINGE_FORCES_SCENE_GUESS_H_

#include <opencv2/core.hpp>
#include <vector>

#include "imaging/step_detector.h"
#include "imaging/synthetic/scene.h"

namespace fringe {

// One contact of the guess: grains a and b by index into the grain list, or grain a and a wall
// (b = -1).
struct ContactGuess {
  int a = 0;
  int b = -1;
  Wall wall = Wall::kNone;
};

// `optics` with its grains replaced by `grains` and their contacts: a pair's contact angle points
// from centre to centre on each grain (partner ids set), a wall's along the wall's outward normal
// (left: pi, right: 0, top: -pi/2, bottom: pi/2, y down). A pair given twice counts once.
// Forces zero; allow_unbalanced set. Throws std::invalid_argument naming the contact for an index
// out of range, a grain paired with itself, a wall contact without a wall, or two grains at one
// centre.
Scene SceneFromDetection(const std::vector<GrainRecord>& grains,
                         const std::vector<ContactGuess>& contacts,
                         const Scene& optics);

// The light level I0 of a dark-field frame in linear light, for a guess whose optics are the
// defaults: the 99th percentile of the pixels within 0.9 R of the scene's grains that have
// contacts (the brightest fringes, sin^2 = 1 at half orders), at least 0.01. The per-grain gain
// of the fit then starts from, and is pulled towards, the frame's own light rather than full
// scale. 0 when the scene has no such grain in view.
double EstimateLightLevel(const cv::Mat& linear, const Scene& scene);

}  // namespace fringe

#endif  // FRINGE_FORCES_SCENE_GUESS_H_
