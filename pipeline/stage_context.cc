#include <algorithm>

#include "calibration/calibrate.h"
#include "calibration/landmarks.h"
#include "calibration/reconstruction.h"
#include "core/error.h"
#include "core/log.h"
#include "core/file_util.h"
#include "fitting/fit_options.h"
#include "models/landmarks_io.h"
#include "pipeline/landmark_binding.h"
#include "pipeline/stage.h"

namespace headfit {

std::filesystem::path BindModelLandmarksOnce(const HeadModel& model,
                                             const std::filesystem::path& model_path,
                                             const Config& config,
                                             const std::filesystem::path& cache_dir) {
  // One binding per version of the model's files.
  std::string digest;
  for (const auto& file : ModelInputFiles(model_path)) digest += Sha256OfFile(file);
  const std::string key = Sha256Hex(digest).substr(0, 12);
  const std::filesystem::path path = cache_dir / ("landmarks-" + key + ".json");
  if (std::filesystem::exists(path)) {
    LogInfo("model " + model.Name() + ": landmarks bound earlier, " + path.string());
    return path;
  }
  LogWarning("model " + model.Name() + " (" + model_path.string() +
             ") has no landmarks; binding them by detection on renders of its neutral head, "
             "once (" + path.string() + "). To keep them, pass --set model.landmarks=" +
             path.string() + " or write them beside the model with `headfit model landmarks`");
  const LandmarkBindingResult result =
      BindLandmarksByDetection(model, LandmarksOptions::FromConfig(config), {});
  std::filesystem::create_directories(cache_dir);
  Json report = result.ToJson();
  report["model"] = model_path.string();
  WriteJsonFile(cache_dir / ("landmarks-" + key + ".report.json"), report);
  WriteLandmarkMap(path, result.map);  // last: its presence means done
  return path;
}

std::unique_ptr<HeadModel> LoadWorkspaceModel(const std::filesystem::path& work_dir,
                                              const std::filesystem::path& model_path,
                                              const Config& config,
                                              std::filesystem::path* bound_landmarks) {
  std::unique_ptr<HeadModel> model = LoadModel(model_path, ModelOptionsFromConfig(config));
  if (!model->Landmarks().bindings.empty()) return model;
  const std::filesystem::path bound =
      BindModelLandmarksOnce(*model, model_path, config, work_dir / "model");
  if (bound_landmarks) *bound_landmarks = bound;
  LandmarkMap map =
      ReadLandmarkMap(bound, model->NumVertices(), static_cast<int>(model->GetFaces().rows()));
  return WithLandmarks(std::move(model), std::move(map));
}

void StageContext::AddInput(const std::filesystem::path& path) {
  inputs.push_back(std::filesystem::absolute(path).lexically_normal());
}

const HeadModel& StageContext::Model() {
  if (!model_) {
    if (model_path.empty()) {
      throw InputError(work_dir.string() + ": the workspace records no model");
    }
    LogVerbose("loading model " + model_path.string());
    std::filesystem::path bound;
    model_ = LoadWorkspaceModel(work_dir, model_path, *config, &bound);
    for (const auto& file : ModelInputFiles(model_path)) AddInput(file);
    const std::string landmarks = config->GetString("model.landmarks");
    if (!landmarks.empty()) AddInput(landmarks);
    if (!bound.empty()) AddInput(bound);
  }
  return *model_;
}

std::filesystem::path StageContext::UpstreamOutput(const std::string& upstream_stage,
                                                   const std::string& file_name) {
  const std::filesystem::path dir = work_dir / upstream_stage;
  const std::filesystem::path manifest = dir / "manifest.json";
  bool done = false;
  if (std::filesystem::exists(manifest)) {
    try {
      done = ReadJsonFile(manifest).value("status", "") == "done";
    } catch (const InputError&) {
      done = false;
    }
  }
  if (!done) {
    throw StageError("stage '" + stage + "' needs the output of '" + upstream_stage +
                     "', which has not completed: run `headfit " + upstream_stage + " " +
                     work_dir.string() + "` first");
  }
  const std::filesystem::path path = dir / file_name;
  if (!std::filesystem::exists(path)) {
    throw StageError(path.string() + ": missing output of stage '" + upstream_stage +
                     "'; rerun it with `headfit " + upstream_stage + " " + work_dir.string() +
                     " --force`");
  }
  AddInput(path);
  return path;
}

ModelOptions ModelOptionsFromConfig(const Config& config) {
  return ReadOptions<ModelOptions>(config);
}

void CheckAllStageOptions(const Config& config) {
  ModelOptionsFromConfig(config);
  CheckIngestOptions(config);
  LandmarksOptions::FromConfig(config);
  ReconstructOptions::FromConfig(config);
  CalibrateOptions::FromConfig(config);
  FitOptions::FromConfig(config);
  CheckRefineOptions(config);
  CheckReportOptions(config);
}

void CheckCalibratedTopology(const Mesh& calibrated, const HeadModel& model,
                             const std::string& source) {
  const std::string fix =
      "; C must keep the model's vertex order and faces (as the calibrate "
      "stage's calibrated.obj does)";
  if (calibrated.num_vertices() != model.NumVertices()) {
    throw InputError(source + ": " + std::to_string(calibrated.num_vertices()) +
                     " vertices, but model " + model.Name() + " has " +
                     std::to_string(model.NumVertices()) + fix);
  }
  if (calibrated.num_faces() == 0) return;  // a point set in the model's order
  const Faces& faces = model.GetFaces();
  if (calibrated.faces.rows() != faces.rows()) {
    throw InputError(source + ": " + std::to_string(calibrated.num_faces()) + " faces, but model " +
                     model.Name() + " has " + std::to_string(faces.rows()) + fix);
  }
  for (int f = 0; f < faces.rows(); ++f) {
    if (calibrated.faces.row(f) != faces.row(f)) {
      throw InputError(source + ": face " + std::to_string(f + 1) + " differs from model " +
                       model.Name() + "'s (another topology or vertex order)" + fix);
    }
  }
}

std::vector<std::filesystem::path> ModelInputFiles(const std::filesystem::path& model) {
  namespace fs = std::filesystem;
  std::vector<fs::path> files;
  std::error_code ec;
  fs::path dir = model;
  if (fs::is_regular_file(model, ec)) {
    dir = model.parent_path();
    const std::string ext = model.extension().string();
    if (ext == ".xml") {
      // A LAD definition: the XML and the mesh files beside it.
      files.push_back(model);
      for (const auto& entry : fs::directory_iterator(dir, ec)) {
        if (entry.path().extension() == ".llm") files.push_back(entry.path());
      }
      std::sort(files.begin(), files.end());
      return files;
    }
  }
  if (!fs::is_directory(dir, ec)) return files;
  for (const auto& entry : fs::recursive_directory_iterator(dir, ec)) {
    if (entry.is_regular_file()) files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

}  // namespace headfit
