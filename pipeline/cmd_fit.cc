// `headfit fit --model MODEL --calibrated C.obj -o OUT_DIR`: the fit stage
// without a workspace.
#include <CLI/CLI.hpp>
#include <iostream>

#include "core/error.h"
#include "core/log.h"
#include "core/mesh.h"
#include "fitting/fit.h"
#include "fitting/fit_outputs.h"
#include "pipeline/cli_util.h"
#include "pipeline/commands.h"
#include "pipeline/stage.h"

namespace headfit {

int RunStandaloneFitCommand(const Args& args) {
  CLI::App app(
      "Fit the model's parameters to a calibrated mesh C (same vertex order).\n"
      "Writes params.json, fitted.obj, residuals.ply and weights.ply.",
      "fit");
  std::string model_path, calibrated_path, out_dir;
  CommonOptions common;
  app.add_option("--model", model_path, "Model folder, model.json or LAD avatar_lad.xml")
      ->required();
  app.add_option("--calibrated", calibrated_path, "The calibrated model C (.obj/.ply)")->required();
  app.add_option("-o,--output", out_dir, "Output folder")->required();
  AddCommonOptions(app, &common);
  if (auto code = ParseArgs(app, args)) return *code;
  ApplyVerbosity(common);
  const Config config = LoadConfig(common);
  const FitOptions options = FitOptions::FromConfig(config);
  const auto model = LoadModel(model_path, ModelOptionsFromConfig(config));
  const Mesh calibrated = ReadMesh(calibrated_path);
  CheckCalibratedTopology(calibrated, *model, calibrated_path);
  const FitResult result = FitModel(*model, calibrated.vertices, options);
  WriteFitOutputs(out_dir, *model, result);
  LogInfo("fit: loss " + std::to_string(result.loss) + ", " + std::to_string(result.iterations) +
          " iterations, " + std::to_string(result.model_evaluations) + " model evaluations, " +
          std::to_string(result.time_ms) + " ms (" + result.termination + ")");
  std::cout << (std::filesystem::path(out_dir) / "params.json").string() << "\n";
  return 0;
}

}  // namespace headfit
