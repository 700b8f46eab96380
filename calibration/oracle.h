// The calibrated model a perfect photo set would give: O deformed by the
// calibrate stage's own non-rigid registration onto data taken from the truth
// itself, its whole surface (points at its vertices and face centres) and its
// landmark points exactly, with O first placed on the truth by a similarity
// on those landmarks. Its distance to the truth is what the method leaves
// when the photos leave nothing: the vertices between the landmarks slide
// along the surface wherever the regulariser, not the head, puts them. A
// floor for C's per-vertex error (issue 7), for `headfit eval --oracle`.
#ifndef HEADFIT_CALIBRATION_ORACLE_H_
#define HEADFIT_CALIBRATION_ORACLE_H_

#include "calibration/nonrigid.h"
#include "core/mesh.h"
#include "models/model.h"

namespace headfit {

// `base` (O) and `truth` share their topology; `landmarks` binds on it.
// Throws InputError when they do not, or when fewer than 3 landmarks bind.
Mesh OracleCalibration(const Mesh& base, const LandmarkMap& landmarks, const Mesh& truth,
                       const NonrigidOptions& options);

}  // namespace headfit

#endif  // HEADFIT_CALIBRATION_ORACLE_H_
