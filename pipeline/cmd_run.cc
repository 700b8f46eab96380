// `headfit run` (the whole pipeline) and `headfit STAGE WORK_DIR`.
#include <algorithm>
#include <cstdio>
#include <iostream>

#include "core/error.h"
#include "core/log.h"
#include "fitting/fit_outputs.h"
#include "pipeline/cli_util.h"
#include "pipeline/commands.h"
#include "pipeline/workspace.h"

namespace headfit {
namespace {

void SaveEffectiveConfig(const fs::path& work_dir, const Config& config) {
  fs::create_directories(work_dir);
  WriteFileAtomic(EffectiveConfigPath(work_dir),
                  "# Effective configuration of the last run (defaults <- --config <- --set)\n" +
                      config.ToYaml());
}

void PrintResults(const fs::path& work_dir, const std::vector<StageOutcome>& outcomes) {
  const fs::path params_path = work_dir / "fit" / "params.json";
  if (fs::exists(params_path)) {
    const FitParamsFile params = ReadFitParamsFile(params_path);
    std::cout << "parameters (" << (params.model.empty() ? "?" : params.model) << "):\n";
    for (const auto& [name, alpha] : params.params) {
      std::printf("  %-32s %.4f\n", name.c_str(), alpha);
    }
    std::printf("loss: %.6g\n", params.loss);
  }
  std::cout << "stage times:\n";
  for (const auto& outcome : outcomes) {
    std::printf("  %-12s %8.2f s%s\n", outcome.stage.c_str(), outcome.duration_s,
                outcome.skipped ? "  (up to date, skipped)" : "");
  }
  // The verdict of the report's quality figures, when this run made or kept them.
  const fs::path quality_path = work_dir / "report" / "quality.json";
  const bool report_ran = std::any_of(outcomes.begin(), outcomes.end(),
                                      [](const StageOutcome& o) { return o.stage == "report"; });
  if (report_ran && fs::exists(quality_path)) {
    std::cout << "quality: " << ReadJsonFile(quality_path).value("verdict_line", "unknown")
              << " (headfit eval " << work_dir.string() << " for each view)\n";
  }
  std::cout << "workspace: " << work_dir.string() << "\n";
}

}  // namespace

int RunRunCommand(const Args& args) {
  CLI::App app(
      "Run the pipeline from a photo folder to model parameters:\n"
      "ingest -> landmarks -> reconstruct -> calibrate -> fit -> report.\n"
      "A stage whose inputs and options are unchanged is skipped.",
      "run");
  std::string photos_dir, work_dir, model, from, only, to;
  bool force = false;
  CommonOptions common;
  app.add_option("PHOTOS_DIR", photos_dir, "Folder of photos of one head")->required();
  app.add_option("-o,--output", work_dir, "Workspace folder (created)")->required();
  app.add_option("--model", model,
                 "Model folder, model.json or LAD avatar_lad.xml (default: the sample model)");
  auto* from_option = app.add_option("--from", from, "Rerun this stage and every stage after it");
  auto* only_option = app.add_option("--only", only, "Run only this stage");
  app.add_option("--to", to, "Stop after this stage");
  app.add_flag("--force", force, "Rerun stages even when up to date");
  from_option->excludes(only_option);
  AddCommonOptions(app, &common);
  if (auto code = ParseArgs(app, args)) return *code;
  ApplyVerbosity(common);
  for (const std::string* stage : {&from, &only, &to}) {
    if (!stage->empty() && !IsStageName(*stage)) {
      throw InputError("unknown stage '" + *stage +
                       "' (stages: ingest, landmarks, reconstruct, calibrate, fit, report)");
    }
  }
  const Config config = LoadConfig(common);
  // Out-of-range options fail here, before any stage runs or any file of the
  // workspace changes, rather than minutes later in the stage that reads them.
  CheckAllStageOptions(config);

  if (!fs::is_directory(photos_dir)) {
    throw InputError(photos_dir + ": photo folder does not exist");
  }
  WorkspaceInfo info;
  info.photos_dir = photos_dir;
  if (!model.empty()) {
    info.model_path = model;
  } else if (fs::exists(fs::path(work_dir) / "workspace.json")) {
    info.model_path = ReadWorkspaceInfo(work_dir).model_path;  // keep the earlier choice
  } else {
    info.model_path = DefaultModelPath();
  }
  if (!fs::exists(info.model_path)) {
    throw InputError(info.model_path.string() + ": model not found");
  }

  const auto& names = StageNames();
  const auto index_of = [&](const std::string& stage) {
    return static_cast<int>(std::find(names.begin(), names.end(), stage) - names.begin());
  };
  int first = 0, last = static_cast<int>(names.size()) - 1;
  if (!only.empty()) first = last = index_of(only);
  if (!from.empty()) first = index_of(from);
  if (!to.empty()) last = std::min(last, index_of(to));
  if (first > last) throw InputError("--to " + to + " comes before the first stage to run");
  if (last >= index_of("calibrate")) {
    // A broken model fails now, not after the photos were reconstructed.
    LoadModel(info.model_path, ModelOptionsFromConfig(config));
  }

  const WorkspaceLock lock(work_dir, "run " + photos_dir + " -o " + work_dir);
  RemoveLeftoverTemporaries(work_dir, /*recursive=*/false);  // of a killed run
  WriteWorkspaceInfo(work_dir, info);
  SaveEffectiveConfig(work_dir, config);

  std::vector<StageOutcome> outcomes;
  for (int i = first; i <= last; ++i) {
    // --from forces its stages; otherwise make-like skipping.
    const bool force_stage = force || !from.empty();
    outcomes.push_back(RunStage(work_dir, names[i], config, force_stage));
  }
  PrintResults(work_dir, outcomes);
  return 0;
}

int RunStageCommand(const std::string& stage, const Args& args) {
  if (stage == "fit" && std::find(args.begin(), args.end(), "--model") != args.end()) {
    return RunStandaloneFitCommand(args);
  }
  CLI::App app("Run the '" + stage + "' stage in an existing workspace" +
                   (stage == "fit" ? ".\nStandalone form: headfit fit --model MODEL "
                                     "--calibrated C.obj -o OUT_DIR "
                                     "[--correspondence dense|model-free]"
                                   : std::string(".")),
               stage);
  std::string work_dir;
  bool force = false;
  CommonOptions common;
  app.add_option("WORK_DIR", work_dir, "Workspace made by `headfit run`")->required();
  app.add_flag("--force", force, "Rerun even when up to date");
  AddCommonOptions(app, &common);
  if (auto code = ParseArgs(app, args)) return *code;
  ApplyVerbosity(common);
  ReadWorkspaceInfo(work_dir);  // a clear error when this is no workspace
  Config config = LoadConfig(common);
  CheckAllStageOptions(config);  // before the stage's manifest is touched
  const WorkspaceLock lock(work_dir, stage + " " + work_dir);
  RemoveLeftoverTemporaries(work_dir, /*recursive=*/false);
  SaveEffectiveConfig(work_dir, config);
  const StageOutcome outcome = RunStage(work_dir, stage, config, force);
  PrintResults(work_dir, {outcome});
  return 0;
}

}  // namespace headfit
