// The fit stage: WORK_DIR/calibrate/calibrated.obj + the workspace's model
// -> WORK_DIR/fit/{params.json, fitted.obj, residuals.ply, weights.ply}.
#include "core/error.h"
#include "core/log.h"
#include "core/mesh.h"
#include "fitting/fit.h"
#include "fitting/fit_outputs.h"
#include "pipeline/stage.h"

namespace headfit {

void RunFitStage(StageContext& context) {
  const FitOptions options = FitOptions::FromConfig(*context.config);
  const auto calibrated_path = context.UpstreamOutput("calibrate", "calibrated.obj");
  const Mesh calibrated = ReadMesh(calibrated_path);
  const HeadModel& model = context.Model();
  CheckCalibratedTopology(calibrated, model, calibrated_path.string());
  LogInfo("fit: " + std::to_string(model.NumParams()) + " parameters, solver " + options.solver);
  const FitResult result = FitModel(model, calibrated.vertices, options);
  WriteFitOutputs(context.stage_dir, model, result);
  context.summary = FitSummaryJson(model, result);
  LogInfo("fit: loss " + std::to_string(result.loss) + " after " +
          std::to_string(result.iterations) + " iterations, " +
          std::to_string(result.model_evaluations) + " model evaluations, " +
          std::to_string(result.time_ms) + " ms (" + result.termination + ")");
}

}  // namespace headfit
