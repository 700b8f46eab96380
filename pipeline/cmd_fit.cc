// `headfit fit --model MODEL --calibrated C.obj -o OUT_DIR`: the fit stage
// without a workspace.
#include <CLI/CLI.hpp>
#include <filesystem>
#include <iostream>

#include "core/error.h"
#include "core/log.h"
#include "core/mesh.h"
#include "fitting/correspondence.h"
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
  std::string correspondence_name = "dense";
  CommonOptions common;
  app.add_option("--model", model_path, "Model folder, model.json or LAD avatar_lad.xml")
      ->required();
  app.add_option("--calibrated", calibrated_path, "The calibrated model C (.obj/.ply)")->required();
  app.add_option("-o,--output", out_dir, "Output folder")->required();
  app.add_option("--correspondence", correspondence_name,
                 "What C's vertices are: 'dense' (default; vertex i is the model's vertex i "
                 "everywhere, e.g. a registered scan: fit.landmark_share 0, "
                 "fit.tangential_weight 1) or 'model-free' (C from photos, as the pipeline "
                 "makes it: configs/default.yaml as it is). --config and --set still win.");
  AddCommonOptions(app, &common);
  if (auto code = ParseArgs(app, args)) return *code;
  ApplyVerbosity(common);
  const Correspondence correspondence = ParseCorrespondence(correspondence_name);
  const Config config = LoadConfig(common, CorrespondenceDefaultsYaml(correspondence),
                                   "--correspondence " + CorrespondenceName(correspondence));
  const FitOptions options = FitOptions::FromConfig(config);
  options.Check();
  CheckOptionsForCorrespondence(options, correspondence);
  const auto model = LoadModel(model_path, ModelOptionsFromConfig(config));
  const Mesh calibrated = ReadMesh(calibrated_path);
  CheckCalibratedTopology(calibrated, *model, calibrated_path);
  const FitResult result = FitModel(*model, calibrated.vertices, options);
  // The effective fit options beside the mode: --config and --set may have
  // changed what the mode implies.
  WriteFitOutputs(out_dir, *model, result,
                  {{"correspondence", CorrespondenceName(correspondence)},
                   {"fit_options", config.Section("fit")}});
  LogInfo(
      "fit (" + CorrespondenceName(correspondence) + " correspondence: landmark_share " +
      std::to_string(options.landmark_share) + ", tangential_weight " +
      std::to_string(options.tangential_weight) + ", pose " +
      (options.estimate_pose ? (options.estimate_scale ? "and scale" : "without scale") : "off") +
      "): loss " + std::to_string(result.loss) + ", " + std::to_string(result.iterations) +
      " iterations, " + std::to_string(result.model_evaluations) + " model evaluations, " +
      std::to_string(result.time_ms) + " ms (" + result.termination + ")");
  std::cout << (std::filesystem::path(out_dir) / "params.json").string() << "\n";
  return 0;
}

}  // namespace headfit
