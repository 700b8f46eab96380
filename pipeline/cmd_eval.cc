// `headfit eval WORK_DIR [--truth PHOTOS_DIR/truth.json]`: how well the fit
// explains the photos (pipeline/quality.h, always) and, for synthetic photos,
// the comparison with their ground truth; writes WORK_DIR/eval.json.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>
#include <optional>
#include <string>

#include "calibration/calibrate.h"
#include "calibration/oracle.h"
#include "core/error.h"
#include "core/log.h"
#include "evaluation/evaluation.h"
#include "pipeline/cli_util.h"
#include "pipeline/commands.h"
#include "pipeline/quality.h"
#include "pipeline/stage.h"
#include "pipeline/workspace.h"

namespace headfit {
namespace {

// A figure for the console: "n/a" when null (stage output missing).
std::string Figure(const Json& value, const std::string& units = "") {
  if (!value.is_number()) return "n/a";
  char text[64];
  std::snprintf(text, sizeof(text), "%.6g", value.get<double>());
  return units.empty() ? std::string(text) : std::string(text) + " " + units;
}

// What `headfit eval` was asked for.
struct EvalRequest {
  std::string work_dir;
  std::string truth_path;  // empty: quality figures only
  bool loo = false;
  bool oracle = false;
  CommonOptions common;
};

// Parses the command line; nullopt with the exit code in `exit_code` when
// the parser answered itself (--help, an error).
std::optional<EvalRequest> ParseEvalRequest(const Args& args, int* exit_code) {
  CLI::App app(
      "How well WORK_DIR's fit explains its photos, without ground truth: per view\n"
      "the fitted T(alpha)'s landmarks against the photo's (inner points and jaw\n"
      "apart, in pixels and as a fraction of the outer-eye distance) and its\n"
      "silhouette against the head mask (IoU), with a verdict.\n"
      "With --truth (written by `headfit synth`), also the parameter errors\n"
      "(fit/params.json), and RMSE of T(alpha_hat) (fit/fitted.obj) and of C\n"
      "(calibrate/calibrated.obj) against truth.obj, overall, relative to the head\n"
      "height and per region. Writes WORK_DIR/eval.json. Missing stage outputs\n"
      "are reported (figures null), not guessed.",
      "eval");
  EvalRequest request;
  app.add_option("WORK_DIR", request.work_dir, "Workspace folder")->required();
  app.add_option("--truth", request.truth_path, "truth.json written by headfit synth");
  app.add_flag("--loo", request.loo,
               "Also calibrate and fit again once per registered view without that view's "
               "landmarks and outline, and report how far each parameter moves (the spread "
               "over the folds): a parameter that one photo decides is not pinned by the others");
  app.add_flag("--oracle", request.oracle,
               "Also deform O onto the truth itself (its whole surface and its landmark "
               "points, exactly) by calibrate's non-rigid registration, and report that "
               "mesh as oracle_* (and WORK_DIR/oracle_calibrated.obj): the floor of C's "
               "error for this method, whatever the photos");
  AddCommonOptions(app, &request.common);
  if (auto code = ParseArgs(app, args)) {
    *exit_code = *code;
    return std::nullopt;
  }
  return request;
}

// Without truth: the quality figures (and the folds with --loo) only.
void EvaluateQualityOnly(const EvalRequest& request, const Config& config) {
  const WorkspaceInfo info = ReadWorkspaceInfo(request.work_dir);
  const auto model = LoadWorkspaceModel(request.work_dir, info.model_path, config);
  Json quality = EvaluateWithoutTruth(request.work_dir, *model);
  if (request.loo) AddStability(LeaveOneViewOut(request.work_dir, config), &quality);
  WriteJsonFile(fs::path(request.work_dir) / "eval.json", Json{{"quality", quality}});
  PrintQuality(quality, std::cout);
  std::cout << (fs::path(request.work_dir) / "eval.json").string() << "\n";
}

// The truth figures, the quality figures when the workspace has a fit, and
// with --oracle the floor of calibrate's error.
Json EvaluateWithTruth(const EvalRequest& request, const Config& config) {
  const fs::path model_path = ResolveTruthModel(request.truth_path);
  const auto model = LoadWorkspaceModel(request.work_dir, model_path, config);
  Json result = EvaluateAgainstTruth(request.work_dir, request.truth_path, *model);
  try {
    result["quality"] = EvaluateWithoutTruth(request.work_dir, *model);
    if (request.loo) {
      AddStability(LeaveOneViewOut(request.work_dir, config), &result["quality"]);
    }
  } catch (const std::runtime_error& e) {  // a workspace without a fit: truth figures only
    result["quality"] = nullptr;
  }
  if (request.oracle) {
    const Mesh truth_mesh = ReadTruthMesh(request.truth_path, ReadJsonFile(request.truth_path));
    const Mesh oracle_mesh =
        OracleCalibration(model->EvaluateMesh(model->NeutralAlpha()), model->Landmarks(),
                          truth_mesh, CalibrateOptions::FromConfig(config).nonrigid);
    EvaluateMeshAgainstTruth(oracle_mesh, "oracle", truth_mesh, *model, &result);
    WriteMesh(fs::path(request.work_dir) / "oracle_calibrated.obj", oracle_mesh);
  }
  return result;
}

// The truth comparison's figures on the console. By value: a figure that is
// absent reads as null (operator[] adds it), which only a copy may do.
void PrintTruthFigures(Json result) {
  const std::string units = result.value("units", std::string());
  std::cout << "param_mae            " << Figure(result["param_mae"]) << "\n"
            << "param_max_err        " << Figure(result["param_max_err"]) << "\n"
            << "param_mae_identifiable " << Figure(result["param_mae_identifiable"]) << " ("
            << result.value("param_count_identifiable", 0) << " of "
            << result.value("param_count", 0) << " parameters)\n";
  if (result.contains("uncertainty_coverage")) {
    std::cout << "uncertainty_coverage " << Figure(result["uncertainty_coverage"]) << " ("
              << result.value("uncertainty_covered", 0) << " of "
              << result.value("uncertainty_count", 0) << " errors within 2 uncertainties)\n";
  }
  std::cout << "fitted_rmse          " << Figure(result["fitted_rmse"], units) << "\n"
            << "fitted_rmse_rel      " << Figure(result["fitted_rmse_rel"]) << "\n"
            << "calibrated_rmse      " << Figure(result["calibrated_rmse"], units) << "\n"
            << "calibrated_rmse_rel  " << Figure(result["calibrated_rmse_rel"]) << "\n"
            << "calibrated_rmse_rel_face " << Figure(result["calibrated_rmse_rel_face"]) << "\n"
            << "calibrated_surface_rmse_rel_face "
            << Figure(result["calibrated_surface_rmse_rel_face"])
            << " (distance to the truth's surface)\n";
  if (result.contains("refined_rmse_rel_face")) {
    std::cout << "refined_rmse_rel_face " << Figure(result["refined_rmse_rel_face"])
              << " (fit/refined.obj: the refinement's registration from T(alpha))\n";
  }
  if (result.contains("calibrated_aligned_rmse_rel_face")) {
    std::cout << "calibrated_aligned_rmse_rel_face "
              << Figure(result["calibrated_aligned_rmse_rel_face"]) << " (across "
              << Figure(result["calibrated_aligned_across_rmse_rel_face"]) << ", along "
              << Figure(result["calibrated_aligned_along_rmse_rel_face"])
              << "; C's face after a similarity onto the truth's)\n";
  }
  if (result.contains("oracle_rmse_rel_face")) {
    std::cout << "oracle_rmse_rel_face " << Figure(result["oracle_rmse_rel_face"]) << " (aligned "
              << Figure(result["oracle_aligned_rmse_rel_face"]) << ": across "
              << Figure(result["oracle_aligned_across_rmse_rel_face"]) << ", along "
              << Figure(result["oracle_aligned_along_rmse_rel_face"])
              << "; O deformed onto the truth itself)\n";
  }
  if (result.contains("calibrated_posed_rmse_rel_face")) {
    std::cout << "calibrated_posed_rmse_rel_face "
              << Figure(result["calibrated_posed_rmse_rel_face"])
              << " (C placed by the fit's pose)\n";
  }
  for (const char* mesh : {"fitted", "calibrated"}) {
    if (!result["regions"].contains(mesh)) continue;
    std::cout << mesh << " rmse by region:";
    for (const char* region : {"face", "side", "back"}) {
      std::cout << "  " << region << " " << Figure(result["regions"][mesh][region]["rmse"], units);
    }
    std::cout << "\n";
  }
  if (result["quality"].is_object()) {
    std::cout << "quality: " << result["quality"].value("verdict_line", std::string()) << "\n";
  }
  for (const auto& message : result["missing"]) {
    LogWarning("eval: " + message.get<std::string>());
  }
}

}  // namespace

int RunEvalCommand(const Args& args) {
  int exit_code = 0;
  const std::optional<EvalRequest> request = ParseEvalRequest(args, &exit_code);
  if (!request) return exit_code;
  ApplyVerbosity(request->common);
  if (!fs::is_directory(request->work_dir)) {
    throw InputError(request->work_dir + ": workspace does not exist");
  }
  const Config config = LoadConfig(request->common);
  if (request->truth_path.empty()) {
    if (request->oracle) throw InputError("--oracle needs --truth");
    EvaluateQualityOnly(*request, config);
    return 0;
  }
  const Json result = EvaluateWithTruth(*request, config);
  WriteJsonFile(fs::path(request->work_dir) / "eval.json", result);
  PrintTruthFigures(result);
  std::cout << (fs::path(request->work_dir) / "eval.json").string() << "\n";
  return 0;
}

}  // namespace headfit
