// The refinement: calibrate's registration run again from the fitted model
// T(alpha) instead of O, onto the same photo data, and the fit repeated on
// the result, a few rounds. Calibrate's C is model-free, so along the surface
// (where no photo pins them) its vertices stay where O's were; a model's
// morphs (LAD's most) slide the face's vertices between the landmarks, and
// C's vertex i is then not the model's vertex i. Starting from T(alpha) puts
// them where the model says, and the registration corrects only what the
// data show (fitting/README.md).
//
// Inputs are values (no workspace): the fit stage reads them and writes
// fit/refine.json (RefinementJson) and fit/refined.obj.
#ifndef HEADFIT_PIPELINE_REFINEMENT_H_
#define HEADFIT_PIPELINE_REFINEMENT_H_

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "calibration/calibrate.h"
#include "core/options.h"
#include "fitting/fit.h"

namespace headfit {

struct RefineOptions {
  // At most this many rounds; ...
  int rounds = 5;
  // ... the next runs only while the last one moved T(alpha) by more than
  // this fraction of the head height (RMS over the vertices): the rounds
  // are a fixed-point iteration, stopped when the template settles.
  double tolerance = 0.0015;
  // The registration of a round runs the last `levels` of calibrate's
  // stiffness schedule (the template is already close), ...
  int levels = 4;
  // ... with this many correspondence + solve rounds per level.
  int iterations_per_level = 1;
  // Rounds run only when the registration trusts the landmarks at least this
  // much (LandmarkTrust): they pin the template's face in place.
  double min_landmark_trust = 0.5;
  // The rounds' fits weigh the landmark points by this share instead of
  // fit.landmark_share (FitOptions::landmark_share): calibrate pins model-free
  // C only at the landmarks, the refinement's mesh along the whole surface.
  double landmark_share = 5.0;
  // Each round's fit starts from the last round's alpha (FitModel's
  // start_alpha) instead of the neutral one.
  bool warm_start = true;

  static const OptionSchema<RefineOptions>& Schema();  // section "fit"
  void Check() const;
  static RefineOptions FromConfig(const Config& config);
};

// calibrate's options with the refinement's shorter schedule.
CalibrateOptions RefinementCalibrateOptions(CalibrateOptions calibrate,
                                            const RefineOptions& refine);

struct RefinementRound {
  int round = 0;  // 0: the fit to C
  Eigen::VectorXd alpha;
  double loss = 0;
  double fit_ms = 0;
  int fit_iterations = 0;
  int64_t model_evaluations = 0;
  // Rounds >= 1 only:
  double largest_parameter_change = 0;
  double fitted_rms_change_rel_height = 0;  // how far T(alpha) moved
  double registration_seconds = 0;
  std::vector<std::string> warnings;  // the registration's
};

struct RefinementSummary {
  std::optional<double> landmark_trust;  // measured when rounds were possible
  bool warm_start = true;
  std::optional<std::string> skipped;   // why no round ran
  std::vector<RefinementRound> rounds;  // round 0 first
  Mesh refined;                         // the last round's registration; empty when none ran
};

// A summary of the fit `first` alone, no round run for `reason`.
RefinementSummary SkippedRefinement(const FitResult& first, const RefineOptions& refine,
                                    std::string reason);

// Runs the rounds after the fit `result` to C (which was fitted with
// `fit_options`), replacing *result by the last round's fit. `input` is
// calibrate's input whose base the rounds replace by T(alpha); `height` of
// it scales the tolerance.
RefinementSummary Refine(const HeadModel& model, CalibrationInput input,
                         const CalibrateOptions& calibrate_options, const FitOptions& fit_options,
                         const LandmarkConfidence* confidence, const RefineOptions& refine,
                         FitResult* result);

// fit/refine.json (format headfit-refine/1).
nlohmann::json RefinementJson(const RefinementSummary& summary, const HeadModel& model);

}  // namespace headfit

#endif  // HEADFIT_PIPELINE_REFINEMENT_H_
