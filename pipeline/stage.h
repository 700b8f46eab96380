// What every pipeline stage gets and gives.
//
// A stage is a free function `void RunXxxStage(StageContext& context)`. It
// reads its inputs (upstream stage outputs under context.work_dir, photos,
// the model) and registers each file it read with AddInput(), so that the
// manifest can hash them and a later `headfit run` can skip the stage when
// nothing changed (like make with dependency files). It writes its outputs
// into context.stage_dir with atomic writes (core/file_util.h). The runner
// (pipeline/workspace.h) writes manifest.json last, so an interrupted stage is
// never trusted. Throw InputError / StageError with a clear message on failure.
#ifndef HEADFIT_PIPELINE_STAGE_H_
#define HEADFIT_PIPELINE_STAGE_H_

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "core/config.h"
#include "core/file_util.h"
#include "core/mesh.h"
#include "core/options.h"
#include "models/model.h"

namespace headfit {

struct CalibrationInput;
struct CalibrateOptions;

struct StageContext {
  std::string stage;                 // "ingest", "landmarks", ...
  std::filesystem::path work_dir;    // WORK_DIR
  std::filesystem::path stage_dir;   // WORK_DIR/<stage>, exists
  std::filesystem::path photos_dir;  // from WORK_DIR/workspace.json
  std::filesystem::path model_path;  // the model recorded in the workspace
  const Config* config = nullptr;    // effective configuration

  // Registers a file the stage read (hashed into the manifest).
  void AddInput(const std::filesystem::path& path);
  // Loads the workspace's model once (options from config "model.*") and
  // registers its files as inputs.
  const HeadModel& Model();
  // Path of an upstream stage's output, registered as an input; throws
  // StageError("run `headfit <stage>` first") if it does not exist.
  std::filesystem::path UpstreamOutput(const std::string& upstream_stage,
                                       const std::string& file_name);

  // Facts the stage wants in its manifest ("summary"), e.g. figures.
  Json summary = Json::object();

  std::vector<std::filesystem::path> inputs;

 private:
  std::unique_ptr<HeadModel> model_;
};

// Reads the "model.*" config section.
ModelOptions ModelOptionsFromConfig(const Config& config);

// The landmarks of a model that has none, bound by detection on renders of
// its neutral head (landmark_binding.h) once per version of its files and
// kept as cache_dir/landmarks-<hash>.json (with a .report.json beside);
// returns that file. Warns when it binds, saying how to keep the result.
std::filesystem::path BindModelLandmarksOnce(const HeadModel& model,
                                             const std::filesystem::path& model_path,
                                             const Config& config,
                                             const std::filesystem::path& cache_dir);

// The model as a workspace's stages see it: LoadModel with the "model.*"
// options, and for a model without landmarks the binding of
// BindModelLandmarksOnce in work_dir/model (its path in *bound_landmarks).
std::unique_ptr<HeadModel> LoadWorkspaceModel(const std::filesystem::path& work_dir,
                                              const std::filesystem::path& model_path,
                                              const Config& config,
                                              std::filesystem::path* bound_landmarks = nullptr);

// Every file a model is made of (for hashing): a folder's files, or a LAD
// XML with its .llm files.
std::vector<std::filesystem::path> ModelInputFiles(const std::filesystem::path& model);

// Range checks of every stage's options (each stage's XxxOptions), so that
// `headfit run` fails before any stage runs rather than in the stage that
// reads a bad value minutes later. Throws InputError naming the option.
void CheckAllStageOptions(const Config& config);
void CheckIngestOptions(const Config& config);  // in stage_ingest.cc
void CheckReportOptions(const Config& config);  // in stage_report.cc
void CheckRefineOptions(const Config& config);  // in stage_fit.cc

// The schemas of the options the pipeline's own stages declare (the other
// modules' XxxOptions::Schema()), and all of them in the order of
// configs/default.yaml, which DefaultOptionsYaml() writes.
const OptionList& IngestOptionSchema();  // in stage_ingest.cc
const OptionList& ReportOptionSchema();  // in stage_report.cc
std::vector<const OptionList*> AllOptionSchemas();
std::string DefaultOptionsYaml();

// Throws InputError (naming `source`) unless C has O's vertex count and, if
// it has faces, O's faces: C must keep the model's vertex order.
void CheckCalibratedTopology(const Mesh& calibrated, const HeadModel& model,
                             const std::string& source);

// The calibrate stage's inputs from the workspace: the reconstruct and
// landmarks stages' files (registered as the context's inputs) and O as the
// template the registration deforms (the fit stage's refinement replaces
// its vertices by T(alpha)). In stage_calibrate.cc.
CalibrationInput ReadCalibrationInput(StageContext& context, const CalibrateOptions& options);

// The stages, in pipeline order; each is defined in pipeline/stage_<name>.cc.
void RunIngestStage(StageContext& context);
void RunLandmarksStage(StageContext& context);
void RunReconstructStage(StageContext& context);
void RunCalibrateStage(StageContext& context);
void RunFitStage(StageContext& context);
void RunReportStage(StageContext& context);

}  // namespace headfit

#endif  // HEADFIT_PIPELINE_STAGE_H_
