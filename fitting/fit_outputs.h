// Files of the fit stage (WORK_DIR/fit or the standalone OUT_DIR):
//   params.json   {"model", "params": {name: alpha}, "raw_values": {name: raw},
//                  "loss", "solver", "iterations", "model_evaluations",
//                  "time_ms", "identifiability": {name: {...}}}; the
//                  standalone form adds "correspondence" and "fit_options"
//   fitted.obj    T(alpha-hat) with the model's faces
//   residuals.ply T(alpha-hat) with per-vertex "residual" and a heatmap colour
//   weights.ply   the base mesh with per-vertex "nu", "phi", "omega"
//   pose.json     only when the pose was estimated: C' = s R C + t
//   archetype.xml LAD models only: the fit as a <linden_genepool> archetype
#ifndef HEADFIT_FITTING_FIT_OUTPUTS_H_
#define HEADFIT_FITTING_FIT_OUTPUTS_H_

#include <filesystem>
#include <nlohmann/json.hpp>

#include "fitting/fit.h"
#include "models/model.h"

namespace headfit {

// params.json's content.
nlohmann::json FitParamsJson(const HeadModel& model, const FitResult& result);

// Writes the files above atomically into `dir` (created if missing).
// `params_extra`'s keys are added to params.json (the standalone fit's
// record of how it was set up).
void WriteFitOutputs(const std::filesystem::path& dir, const HeadModel& model,
                     const FitResult& result,
                     const nlohmann::json& params_extra = nlohmann::json::object());

// A short summary for the stage manifest.
nlohmann::json FitSummaryJson(const HeadModel& model, const FitResult& result);

}  // namespace headfit

#endif  // HEADFIT_FITTING_FIT_OUTPUTS_H_
