#include "pipeline/refinement.h"

#include <cmath>
#include <utility>

#include "core/log.h"

namespace headfit {
namespace {

using Json = nlohmann::json;

RefinementRound RoundOf(int round, const FitResult& fit) {
  RefinementRound record;
  record.round = round;
  record.alpha = fit.alpha;
  record.loss = fit.loss;
  record.fit_ms = fit.time_ms;
  record.fit_iterations = fit.iterations;
  record.model_evaluations = fit.model_evaluations;
  return record;
}

Json AlphaJson(const Eigen::VectorXd& alpha) {
  return std::vector<double>(alpha.data(), alpha.data() + alpha.size());
}

}  // namespace

const OptionSchema<RefineOptions>& RefineOptions::Schema() {
  using O = RefineOptions;
  static const OptionSchema<O> schema =
      OptionSchema<O>("fit")
          .Number("refine_rounds", &O::rounds, Range::Closed(0, 10),
                  "Refinement: calibrate's registration runs again from the fitted T(alpha) "
                  "instead of O and the fit is repeated, at most this many rounds (0 = off): "
                  "along the surface C's vertices sit where O's were, where the model's "
                  "morphs slide them.")
          .Number("refine_tolerance", &O::tolerance, Range::AtLeast(0),
                  "A next round runs only while the last moved T(alpha) by more than this "
                  "fraction of the head height (RMS).")
          .Number("refine_levels", &O::levels, Range::AtLeast(1),
                  "A round's registration runs the last this many levels of calibrate's "
                  "schedule (the template is already close) ...")
          .Number("refine_iterations_per_level", &O::iterations_per_level, Range::AtLeast(1),
                  "... with this many correspondence and solve rounds per level.")
          .Number("refine_min_landmark_trust", &O::min_landmark_trust, Range::Closed(0, 1),
                  "Rounds run only when calibrate trusts the landmarks at least this much: "
                  "they pin the template's face in place.")
          .Number("refine_landmark_share", &O::landmark_share, Range::Closed(0, 1e6),
                  "fit.landmark_share of the rounds' fits: the refinement's mesh follows the "
                  "model along the whole surface, so the landmarks' noise would outweigh it "
                  "at the first fit's share. 0 = no landmark term in the rounds.")
          .Flag("refine_warm_start", &O::warm_start,
                "A round's fit starts from the last round's alpha (black boxes pay for every "
                "step with a generator call); false: from neutral.");
  return schema;
}

void RefineOptions::Check() const { Schema().CheckValues(*this); }

RefineOptions RefineOptions::FromConfig(const Config& config) {
  return ReadOptions<RefineOptions>(config);
}

CalibrateOptions RefinementCalibrateOptions(CalibrateOptions calibrate,
                                            const RefineOptions& refine) {
  std::vector<double>& schedule = calibrate.nonrigid.deformation == "displacement"
                                      ? calibrate.nonrigid.displacement_stiffness_schedule
                                      : calibrate.nonrigid.stiffness_schedule;
  if (static_cast<int>(schedule.size()) > refine.levels) {
    schedule.erase(schedule.begin(), schedule.end() - refine.levels);
  }
  calibrate.nonrigid.iterations_per_level = refine.iterations_per_level;
  calibrate.Check();
  return calibrate;
}

RefinementSummary SkippedRefinement(const FitResult& first, const RefineOptions& refine,
                                    std::string reason) {
  RefinementSummary summary;
  summary.warm_start = refine.warm_start;
  summary.skipped = std::move(reason);
  summary.rounds.push_back(RoundOf(0, first));
  return summary;
}

RefinementSummary Refine(const HeadModel& model, CalibrationInput input,
                         const CalibrateOptions& calibrate_options, const FitOptions& fit_options,
                         const LandmarkConfidence* confidence, const RefineOptions& refine,
                         FitResult* result) {
  if (refine.rounds == 0) return SkippedRefinement(*result, refine, "fit.refine_rounds is 0");
  const double trust = LandmarkTrust(input, calibrate_options);
  if (trust < refine.min_landmark_trust) {
    RefinementSummary summary = SkippedRefinement(*result, refine,
                                                  "landmark trust " + std::to_string(trust) +
                                                      " < fit.refine_min_landmark_trust " +
                                                      std::to_string(refine.min_landmark_trust));
    summary.landmark_trust = trust;
    LogInfo("fit: " + *summary.skipped +
            ": no refinement (measured no better with detected landmarks; fitting/README.md)");
    return summary;
  }
  RefinementSummary summary;
  summary.warm_start = refine.warm_start;
  summary.landmark_trust = trust;
  summary.rounds.push_back(RoundOf(0, *result));
  FitOptions round_options = fit_options;
  round_options.landmark_share = refine.landmark_share;
  for (int round = 1; round <= refine.rounds; ++round) {
    input.base.vertices = result->fitted;  // T(alpha) of the last fit
    const CalibrationResult registration = Calibrate(input, calibrate_options);
    FitResult next = FitModel(model, registration.calibrated.vertices, round_options, confidence,
                              refine.warm_start ? &result->alpha : nullptr);
    RefinementRound record = RoundOf(round, next);
    record.largest_parameter_change = (next.alpha - result->alpha).cwiseAbs().maxCoeff();
    record.fitted_rms_change_rel_height =
        std::sqrt((next.fitted - result->fitted).rowwise().squaredNorm().mean()) /
        input.model_height;
    record.registration_seconds = registration.diagnostics.value("seconds", 0.0);
    record.warnings = registration.warnings;
    LogInfo("fit: refinement round " + std::to_string(round) + ": registration from T(alpha) in " +
            std::to_string(record.registration_seconds) + " s, loss " + std::to_string(next.loss) +
            ", largest parameter change " + std::to_string(record.largest_parameter_change) +
            ", T(alpha) moved " + std::to_string(100.0 * record.fitted_rms_change_rel_height) +
            " % of the head height (RMS)");
    const bool settled = record.fitted_rms_change_rel_height <= refine.tolerance;
    summary.rounds.push_back(std::move(record));
    *result = std::move(next);
    summary.refined = registration.calibrated;
    if (settled) break;
  }
  return summary;
}

Json RefinementJson(const RefinementSummary& summary, const HeadModel& model) {
  std::vector<std::string> names;
  for (const ParamInfo& p : model.Params()) names.push_back(p.name);
  Json rounds = Json::array();
  for (const RefinementRound& r : summary.rounds) {
    Json round = {{"round", r.round},
                  {"alpha", AlphaJson(r.alpha)},
                  {"loss", r.loss},
                  {"fit_ms", r.fit_ms},
                  {"fit_iterations", r.fit_iterations},
                  {"model_evaluations", r.model_evaluations}};
    if (r.round > 0) {
      round["largest_parameter_change"] = r.largest_parameter_change;
      round["fitted_rms_change_rel_height"] = r.fitted_rms_change_rel_height;
      round["registration_seconds"] = r.registration_seconds;
      round["warnings"] = r.warnings;
    }
    rounds.push_back(std::move(round));
  }
  return {{"format", "headfit-refine/1"},
          {"description",
           "round 0: the fit to calibrate/calibrated.obj; round r: calibrate's registration "
           "from T(alpha of round r - 1) onto the photo data, then the fit to it (refined.obj: "
           "the last round's mesh)"},
          {"parameter_names", names},
          {"landmark_trust", summary.landmark_trust ? Json(*summary.landmark_trust) : Json()},
          {"warm_start", summary.warm_start},
          {"skipped", summary.skipped ? Json(*summary.skipped) : Json()},
          {"rounds", rounds}};
}

}  // namespace headfit
