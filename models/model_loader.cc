// LoadModel: picks the implementation from what the path names.
#include <algorithm>
#include <cctype>

#include "core/error.h"
#include "core/file_util.h"
#include "models/command_model.h"
#include "models/lad_model.h"
#include "models/landmarks_io.h"
#include "models/model.h"
#include "models/morph_model.h"

namespace headfit {

namespace {

// The model with another landmark binding; everything else is the inner one's.
class ReboundLandmarksModel : public ForwardingModel {
 public:
  ReboundLandmarksModel(std::unique_ptr<HeadModel> inner, LandmarkMap landmarks)
      : ForwardingModel(*inner), owned_(std::move(inner)), landmarks_(std::move(landmarks)) {}
  const LandmarkMap& Landmarks() const override { return landmarks_; }

 private:
  std::unique_ptr<HeadModel> owned_;
  LandmarkMap landmarks_;
};

std::unique_ptr<HeadModel> LoadModelFiles(const std::filesystem::path& path,
                                          const ModelOptions& options) {
  if (!std::filesystem::exists(path)) {
    throw InputError("model " + path.string() + ": no such file or folder");
  }
  std::filesystem::path file = path;
  if (std::filesystem::is_directory(path)) {
    file = path / "model.json";
    if (!std::filesystem::exists(file)) {
      if (std::filesystem::exists(path / "avatar_lad.xml")) {
        return LoadLadModel(path / "avatar_lad.xml", options);
      }
      throw InputError("model folder " + path.string() + " has no model.json (nor avatar_lad.xml)");
    }
  }
  std::string ext = file.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  if (ext == ".xml") return LoadLadModel(file, options);
  if (ext != ".json") {
    throw InputError("model " + file.string() +
                     ": expected a folder, a model.json or an avatar_lad.xml");
  }
  const Json json = ReadJsonFile(file);
  if (!json.is_object()) throw InputError(file.string() + ": must hold a JSON object");
  if (json.contains("type") && !json["type"].is_string()) {
    throw InputError(file.string() + ": \"type\" must be a string");
  }
  const std::string type = json.value("type", std::string("morph"));
  if (type == "command") return CommandModel::Load(file, json, options);
  if (type == "morph") return MorphModel::Load(file, json);
  throw InputError(file.string() + ": unknown model \"type\" \"" + type +
                   "\" (expected \"morph\" or \"command\")");
}

}  // namespace

std::unique_ptr<HeadModel> LoadModel(const std::filesystem::path& path,
                                     const ModelOptions& options) {
  options.Check();
  std::unique_ptr<HeadModel> model = LoadModelFiles(path, options);
  if (options.landmarks.empty()) return model;
  if (!std::filesystem::exists(options.landmarks)) {
    throw InputError(options.landmarks.string() + ": no such landmarks file (model.landmarks)");
  }
  LandmarkMap landmarks = ReadLandmarkMap(options.landmarks, model->NumVertices(),
                                          static_cast<int>(model->GetFaces().rows()));
  return WithLandmarks(std::move(model), std::move(landmarks));
}

std::unique_ptr<HeadModel> WithLandmarks(std::unique_ptr<HeadModel> model, LandmarkMap landmarks) {
  return std::make_unique<ReboundLandmarksModel>(std::move(model), std::move(landmarks));
}

}  // namespace headfit
