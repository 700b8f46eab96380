// Files of the fit stage (WORK_DIR/fit or the standalone OUT_DIR):
//   params.json   "headfit-params/1": {"model", "params": {name: alpha},
//                  "raw_values": {name: raw}, "loss", "solver", "iterations",
//                  "model_evaluations", "time_ms", "identifiability": {name: {...}}};
//                  the standalone form adds "correspondence" and "fit_options"
//   fitted.obj    T(alpha-hat) with the model's faces
//   residuals.ply T(alpha-hat) with per-vertex "residual" and a heatmap colour
//   weights.ply   the base mesh with per-vertex "nu", "phi", "omega"
//   pose.json     only when the pose was estimated: C' = s R C + t
//   archetype.xml LAD models only: the fit as a <linden_genepool> archetype
#ifndef HEADFIT_FITTING_FIT_OUTPUTS_H_
#define HEADFIT_FITTING_FIT_OUTPUTS_H_

#include <cstdint>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "core/file_format.h"
#include "fitting/fit.h"
#include "models/model.h"

namespace headfit {

extern const FileFormat kFitParamsFormat;  // headfit-params/1

// params.json: the fitted parameters, read by run's summary, eval, the report
// and the leave-one-view-out figures.
struct FitParamsFile {
  std::string model;
  std::map<std::string, double> params;      // name -> alpha in [0, 1]
  std::map<std::string, double> raw_values;  // name -> the model's own value
  double loss = 0.0;
  std::string solver;
  int iterations = 0;
  int64_t model_evaluations = 0;
  double time_ms = 0.0;
  // name -> IdentifiabilityInfo::ToJson(), kept as that module writes it;
  // null when read from a file that has none.
  nlohmann::json identifiability = nlohmann::json::object();

  bool operator==(const FitParamsFile& other) const;
};

FitParamsFile MakeFitParamsFile(const HeadModel& model, const FitResult& result);
nlohmann::json FitParamsFileToJson(const FitParamsFile& file);
// InputError naming the file and the field for a wrong tag, a newer version,
// a missing "params" or a value that is not a number. Files without a tag
// (headfit wrote none before headfit-params/1, and hand-written ones) are
// read as version 1.
FitParamsFile ReadFitParamsFile(const std::filesystem::path& path);
void WriteFitParamsFile(const std::filesystem::path& path, const FitParamsFile& file);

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
