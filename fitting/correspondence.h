// What the calibrated mesh C of a standalone fit is (`headfit fit --model M
// --calibrated C --correspondence MODE`), and the fit options that implies.
//
//   dense       C's vertex i is the model's vertex i everywhere (a registered
//               scan, a mesh from another fitting tool): every vertex is
//               placed along the surface as well as across it, so the fit is
//               the plain Euclidean one (fit.tangential_weight 1) without a
//               landmark term built from C's own vertices
//               (fit.landmark_share 0). The standalone form's default.
//   model-free  C came from photos by calibrate's registration: its vertices
//               are placed along the surface only near the landmarks, which
//               the photos pin. The defaults of configs/default.yaml, what
//               the pipeline's fit stage uses.
//
// Precedence (lowest first): configs/default.yaml <- the mode's implied
// options <- --config FILE <- --set key=value. So a user overrides any
// single option, and the mode only replaces defaults.
#ifndef HEADFIT_FITTING_CORRESPONDENCE_H_
#define HEADFIT_FITTING_CORRESPONDENCE_H_

#include <string>

#include "fitting/fit_options.h"

namespace headfit {

enum class Correspondence { kDense, kModelFree };

// "dense" or "model-free"; anything else throws InputError naming `flag`.
Correspondence ParseCorrespondence(const std::string& name,
                                   const std::string& flag = "--correspondence");
std::string CorrespondenceName(Correspondence mode);

// The options `mode` implies, as a YAML "fit:" section to overlay onto the
// defaults before the user's --config and --set (empty for model-free).
std::string CorrespondenceDefaultsYaml(Correspondence mode);

// Throws InputError when `options` (after every override) contradict `mode`:
// a dense C's landmark vertices are as noisy as its others, so a landmark
// term built from them (fit.landmark_share > 0) would fit that noise 30x
// over. Independent landmark data is what a landmark term needs there.
void CheckOptionsForCorrespondence(const FitOptions& options, Correspondence mode);

}  // namespace headfit

#endif  // HEADFIT_FITTING_CORRESPONDENCE_H_
