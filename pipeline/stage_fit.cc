// The fit stage: WORK_DIR/calibrate/calibrated.obj + the workspace's model
// -> WORK_DIR/fit/{params.json, fitted.obj, residuals.ply, weights.ply}, and
// its refinement (below), which also reads the reconstruct and landmarks
// stages' files -> fit/{refine.json, refined.obj}.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <optional>
#include <vector>

#include "calibration/calibrate.h"
#include "calibration/reconstruct_files.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/log.h"
#include "core/mesh.h"
#include "fitting/fit.h"
#include "fitting/fit_outputs.h"
#include "pipeline/stage.h"

namespace headfit {

namespace {

// How far each of C's landmark points is trusted, from the reconstruct
// stage's multi-view reprojection errors; nullopt (every landmark trusted)
// when the workspace has no completed reconstruct stage (a C brought from
// elsewhere).
std::optional<LandmarkConfidence> ReadLandmarkConfidence(StageContext& context,
                                                         const FitOptions& options) {
  const auto manifest = context.work_dir / "reconstruct" / "manifest.json";
  const auto path = context.work_dir / "reconstruct" / "landmarks3d.json";
  if (!std::filesystem::exists(manifest) || !std::filesystem::exists(path)) {
    LogInfo("fit: no reconstruct/landmarks3d.json; every landmark point of C trusted");
    return std::nullopt;
  }
  context.UpstreamOutput("reconstruct", "landmarks3d.json");
  const Landmarks3dFile landmarks = ReadLandmarks3dFile(path);
  LandmarkConfidence confidence;
  std::map<int, double> errors;  // triangulated landmarks only
  for (const Landmark3dEntry& entry : landmarks.landmarks) {
    // Not triangulated: C's point there rests on no landmark data.
    confidence[entry.ibug] = 0.0;
    if (entry.reprojection_error_px) errors[entry.ibug] = *entry.reprojection_error_px;
  }
  // A landmark is trusted no more than the set's median error says: a
  // detector's landmark that happens to triangulate well is still biased
  // like its neighbours (and the median is the detector's noise level).
  std::vector<double> sorted;
  for (const auto& [ibug, error] : errors) sorted.push_back(error);
  std::sort(sorted.begin(), sorted.end());
  double median = sorted.empty() ? 0.0 : sorted[sorted.size() / 2];
  // Measured before reconstruct's guidance kept the points that agree with
  // the geometry: a selection's agreement overstates its precision.
  if (landmarks.median_error_px_as_detected) {
    median = std::max(median, *landmarks.median_error_px_as_detected);
  }
  double sum = 0.0;
  for (const auto& [ibug, error] : errors) {
    confidence[ibug] = LandmarkConfidenceFromReprojection(std::max(error, median),
                                                          options.landmark_reprojection_px);
    sum += confidence[ibug];
  }
  LogInfo("fit: landmark term: median reprojection error " + std::to_string(median) +
          " px, mean confidence " + std::to_string(sum / std::max<size_t>(1, confidence.size())) +
          " over " + std::to_string(confidence.size()) + " landmarks (reprojection scale " +
          std::to_string(options.landmark_reprojection_px) + " px)");
  return confidence;
}

// The refinement: calibrate's registration run again from the fitted model
// T(alpha) instead of O, onto the same photo data, and the fit repeated on
// the result. Calibrate's C is model-free, so along the surface (where no
// photo pins them) its vertices stay where O's were; LAD's morphs slide the
// face's vertices between the landmarks, and C's vertex i is then not the
// model's vertex i. Starting from T(alpha) puts them where the model says,
// and the registration only corrects what the data show (fitting/README.md).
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

  static const OptionSchema<RefineOptions>& Schema() {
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
  void Check() const { Schema().CheckValues(*this); }
  static RefineOptions FromConfig(const Config& config) {
    RefineOptions o;
    Schema().Read(config, &o);
    o.Check();
    return o;
  }
};

// calibrate's options with the refinement's shorter schedule.
CalibrateOptions RefineCalibrateOptions(const Config& config, const RefineOptions& refine) {
  CalibrateOptions options = CalibrateOptions::FromConfig(config);
  std::vector<double>& schedule = options.nonrigid.deformation == "displacement"
                                      ? options.nonrigid.displacement_stiffness_schedule
                                      : options.nonrigid.stiffness_schedule;
  if (static_cast<int>(schedule.size()) > refine.levels) {
    schedule.erase(schedule.begin(), schedule.end() - refine.levels);
  }
  options.nonrigid.iterations_per_level = refine.iterations_per_level;
  options.Check();
  return options;
}

// Alpha as a JSON array.
Json AlphaJson(const Eigen::VectorXd& alpha) {
  return std::vector<double>(alpha.data(), alpha.data() + alpha.size());
}

// Runs the refinement's rounds after the fit `result` to C, replacing it by
// the last round's; writes the last round's mesh to refined.obj. Returns the
// record of refine.json, with the reason in "skipped" when no round ran.
Json Refine(StageContext& context, const HeadModel& model, const FitOptions& options,
            const LandmarkConfidence* confidence, const RefineOptions& refine, FitResult* result) {
  std::vector<std::string> names;
  for (const ParamInfo& p : model.Params()) names.push_back(p.name);
  Json record = {{"format", "headfit-refine/1"},
                 {"description",
                  "round 0: the fit to calibrate/calibrated.obj; round r: calibrate's "
                  "registration from T(alpha of round r - 1) onto the photo data, then the fit "
                  "to it (refined.obj: the last round's mesh)"},
                 {"parameter_names", names},
                 {"landmark_trust", nullptr},
                 {"warm_start", refine.warm_start},
                 {"skipped", nullptr},
                 {"rounds", Json::array({{{"round", 0},
                                          {"alpha", AlphaJson(result->alpha)},
                                          {"loss", result->loss},
                                          {"fit_ms", result->time_ms},
                                          {"fit_iterations", result->iterations},
                                          {"model_evaluations", result->model_evaluations}}})}};
  if (refine.rounds == 0) {
    record["skipped"] = "fit.refine_rounds is 0";
    return record;
  }
  // A C brought into a workspace without photo data cannot be refined.
  if (!std::filesystem::exists(context.work_dir / "reconstruct" / "manifest.json")) {
    record["skipped"] = "no reconstruct stage in this workspace";
    LogInfo("fit: " + record["skipped"].get<std::string>() + "; no refinement");
    return record;
  }
  const CalibrateOptions calibrate_options = RefineCalibrateOptions(*context.config, refine);
  CalibrationInput input = ReadCalibrationInput(context, calibrate_options);
  const double trust = LandmarkTrust(input, calibrate_options);
  record["landmark_trust"] = trust;
  if (trust < refine.min_landmark_trust) {
    record["skipped"] = "landmark trust " + std::to_string(trust) +
                        " < fit.refine_min_landmark_trust " +
                        std::to_string(refine.min_landmark_trust);
    LogInfo("fit: " + record["skipped"].get<std::string>() +
            ": no refinement (measured no better with detected landmarks; fitting/README.md)");
    return record;
  }
  FitOptions round_options = options;
  round_options.landmark_share = refine.landmark_share;
  Mesh refined;
  for (int round = 1; round <= refine.rounds; ++round) {
    input.base.vertices = result->fitted;  // T(alpha) of the last fit
    const CalibrationResult registration = Calibrate(input, calibrate_options);
    FitResult next = FitModel(model, registration.calibrated.vertices, round_options, confidence,
                              refine.warm_start ? &result->alpha : nullptr);
    const double change = (next.alpha - result->alpha).cwiseAbs().maxCoeff();
    const double moved = std::sqrt((next.fitted - result->fitted).rowwise().squaredNorm().mean()) /
                         input.model_height;
    const double seconds = registration.diagnostics.value("seconds", 0.0);
    LogInfo("fit: refinement round " + std::to_string(round) + ": registration from T(alpha) in " +
            std::to_string(seconds) + " s, loss " + std::to_string(next.loss) +
            ", largest parameter change " + std::to_string(change) + ", T(alpha) moved " +
            std::to_string(100.0 * moved) + " % of the head height (RMS)");
    record["rounds"].push_back({{"round", round},
                                {"alpha", AlphaJson(next.alpha)},
                                {"loss", next.loss},
                                {"largest_parameter_change", change},
                                {"fitted_rms_change_rel_height", moved},
                                {"registration_seconds", seconds},
                                {"fit_ms", next.time_ms},
                                {"fit_iterations", next.iterations},
                                {"model_evaluations", next.model_evaluations},
                                {"warnings", registration.warnings}});
    *result = std::move(next);
    refined = registration.calibrated;
    if (moved <= refine.tolerance) break;
  }
  WriteMesh(context.stage_dir / "refined.obj", refined);
  return record;
}

}  // namespace

void CheckRefineOptions(const Config& config) {
  RefineCalibrateOptions(config, RefineOptions::FromConfig(config));
}

const OptionList& RefineOptionSchema() { return RefineOptions::Schema(); }

void RunFitStage(StageContext& context) {
  const FitOptions options = FitOptions::FromConfig(*context.config);
  const auto calibrated_path = context.UpstreamOutput("calibrate", "calibrated.obj");
  const Mesh calibrated = ReadMesh(calibrated_path);
  const HeadModel& model = context.Model();
  CheckCalibratedTopology(calibrated, model, calibrated_path.string());
  LogInfo("fit: " + std::to_string(model.NumParams()) + " parameters, solver " + options.solver);
  const RefineOptions refine = RefineOptions::FromConfig(*context.config);
  // Read whenever a fit uses the landmark term: without it every landmark
  // would count as trusted.
  std::optional<LandmarkConfidence> confidence;
  if (options.landmark_share > 0.0 || (refine.rounds > 0 && refine.landmark_share > 0.0)) {
    confidence = ReadLandmarkConfidence(context, options);
  }
  FitResult result =
      FitModel(model, calibrated.vertices, options, confidence ? &*confidence : nullptr);

  // The previous run's refinement must not outlive this one.
  std::filesystem::remove(context.stage_dir / "refined.obj");
  const Json refinement =
      Refine(context, model, options, confidence ? &*confidence : nullptr, refine, &result);
  WriteJsonFile(context.stage_dir / "refine.json", refinement);
  WriteFitOutputs(context.stage_dir, model, result);
  context.summary = FitSummaryJson(model, result);
  context.summary["refine"] = {{"rounds", refinement["rounds"].size() - 1},
                               {"landmark_trust", refinement["landmark_trust"]},
                               {"skipped", refinement["skipped"]}};
  LogInfo("fit: loss " + std::to_string(result.loss) + " after " +
          std::to_string(result.iterations) + " iterations, " +
          std::to_string(result.model_evaluations) + " model evaluations, " +
          std::to_string(result.time_ms) + " ms (" + result.termination + ")");
}

}  // namespace headfit
