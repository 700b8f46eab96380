#include <algorithm>

#include "calibration/calibrate.h"
#include "calibration/landmarks.h"
#include "calibration/reconstruction.h"
#include "core/error.h"
#include "core/log.h"
#include "fitting/fit_options.h"
#include "pipeline/stage.h"

namespace headfit {

void StageContext::AddInput(const std::filesystem::path& path) {
  inputs.push_back(std::filesystem::absolute(path).lexically_normal());
}

const HeadModel& StageContext::Model() {
  if (!model_) {
    if (model_path.empty()) {
      throw InputError(work_dir.string() + ": the workspace records no model");
    }
    LogVerbose("loading model " + model_path.string());
    model_ = LoadModel(model_path, ModelOptionsFromConfig(*config));
    for (const auto& file : ModelInputFiles(model_path)) AddInput(file);
    const std::string landmarks = config->GetString("model.landmarks");
    if (!landmarks.empty()) AddInput(landmarks);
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
  ModelOptions options;
  options.lad_head_size_bone_scale = config.GetBool("model.lad_head_size_bone_scale");
  options.lad_include_expressions = config.GetBool("model.lad_include_expressions");
  options.lad_sex = config.GetString("model.lad_sex");
  options.command_timeout_s = config.GetDouble("model.command_timeout_s");
  options.landmarks = config.GetString("model.landmarks");
  options.Check();
  return options;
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
