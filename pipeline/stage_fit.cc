// The fit stage: WORK_DIR/calibrate/calibrated.obj + the workspace's model
// -> WORK_DIR/fit/{params.json, fitted.obj, residuals.ply, weights.ply}, and
// its refinement (below), which also reads the reconstruct and landmarks
// stages' files -> fit/{refine.json, refined.obj}, and the uncertainty by
// resampling on the same files -> fit/uncertainty.json (its figures also in
// params.json's identifiability).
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
#include "pipeline/calibrate_files.h"
#include "pipeline/refinement.h"
#include "pipeline/stage.h"
#include "pipeline/uncertainty.h"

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
  double median = MedianLandmarkTriangulationErrorPx(landmarks).value_or(0.0);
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

// The refinement's rounds (pipeline/refinement.h) on this workspace's photo
// data; writes the last round's mesh to refined.obj.
RefinementSummary RunRefinement(StageContext& context, const FitOptions& options,
                                const LandmarkConfidence* confidence, const RefineOptions& refine,
                                FitResult* result) {
  if (refine.rounds == 0) return SkippedRefinement(*result, refine, "fit.refine_rounds is 0");
  // A C brought into a workspace without photo data cannot be refined.
  if (!std::filesystem::exists(context.work_dir / "reconstruct" / "manifest.json")) {
    RefinementSummary summary =
        SkippedRefinement(*result, refine, "no reconstruct stage in this workspace");
    LogInfo("fit: " + *summary.skipped + "; no refinement");
    return summary;
  }
  const CalibrateOptions calibrate_options =
      RefinementCalibrateOptions(CalibrateOptions::FromConfig(*context.config), refine);
  const RefinementSummary summary =
      Refine(context.Model(), ReadCalibrationInput(context, calibrate_options), calibrate_options,
             options, confidence, refine, result);
  if (!summary.skipped) WriteMesh(context.stage_dir / "refined.obj", summary.refined);
  return summary;
}

// The uncertainty by resampling (pipeline/uncertainty.h) on this
// workspace's photo data, folded into result's identifiability; returns
// fit/uncertainty.json's content.
Json RunUncertainty(StageContext& context, const Mesh& calibrated, const FitOptions& options,
                    const LandmarkConfidence* confidence, const RefineOptions* refine,
                    FitResult* result) {
  const UncertaintyOptions uncertainty = UncertaintyOptions::FromConfig(*context.config);
  const HeadModel& model = context.Model();
  ResampledUncertainty resampled;
  resampled.resampled = Eigen::VectorXd::Zero(model.NumParams());
  if (uncertainty.samples == 0) {
    resampled.skipped = "fit.uncertainty_samples is 0";
  } else if (!std::filesystem::exists(context.work_dir / "reconstruct" / "manifest.json")) {
    resampled.skipped = "no reconstruct stage in this workspace";
  } else {
    const CalibrateOptions calibrate_options = CalibrateOptions::FromConfig(*context.config);
    const AlignmentFile alignment =
        ReadAlignmentFile(context.UpstreamOutput("calibrate", "alignment.json"));
    LogInfo("fit: uncertainty by resampling " + std::to_string(uncertainty.samples) +
            " faces around the fitted one (fit.uncertainty_samples)");
    resampled = ResampleUncertainty(model, ReadCalibrationInput(context, calibrate_options),
                                    alignment.world_from_model.Apply(calibrated.vertices),
                                    calibrate_options, options, confidence, refine, *result,
                                    uncertainty);
  }
  if (resampled.skipped) {
    LogInfo("fit: " + *resampled.skipped +
            ": the uncertainty is the residual-based figure alone, which misses C's errors "
            "inside the model's span");
  } else {
    CombineUncertainty(resampled.resampled, options, &result->identifiability,
                       &resampled.response);
  }
  return UncertaintyJson(resampled, model, uncertainty);
}

}  // namespace

void CheckRefineOptions(const Config& config) {
  RefinementCalibrateOptions(CalibrateOptions::FromConfig(config),
                             RefineOptions::FromConfig(config));
  UncertaintyOptions::FromConfig(config).Check();
}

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
  const RefinementSummary refinement_summary =
      RunRefinement(context, options, confidence ? &*confidence : nullptr, refine, &result);
  const Json refinement = RefinementJson(refinement_summary, model);
  const Json uncertainty =
      RunUncertainty(context, calibrated, options, confidence ? &*confidence : nullptr,
                     refinement_summary.skipped ? nullptr : &refine, &result);
  WriteJsonFile(context.stage_dir / "refine.json", refinement);
  WriteJsonFile(context.stage_dir / "uncertainty.json", uncertainty);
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
