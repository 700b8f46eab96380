// A black-box model: an external program that turns a parameter file into a
// mesh. headfit knows nothing else about it (no Jacobian). See the protocol
// in models/README.md and in command_model.cc.
#ifndef HEADFIT_MODELS_COMMAND_MODEL_H_
#define HEADFIT_MODELS_COMMAND_MODEL_H_

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "core/file_util.h"
#include "models/model.h"

namespace headfit {

class CommandModel : public HeadModel {
 public:
  static std::unique_ptr<CommandModel> Load(const std::filesystem::path& model_json,
                                            const Json& json, const ModelOptions& options);

  std::string Kind() const override { return "command"; }
  std::string Name() const override { return name_; }
  std::filesystem::path Source() const override { return source_; }
  const std::vector<ParamInfo>& Params() const override { return params_; }
  int NumVertices() const override { return num_vertices_; }
  const Faces& GetFaces() const override { return faces_; }
  const LandmarkMap& Landmarks() const override { return landmarks_; }
  const Eigen::VectorXd& Importance() const override { return importance_; }
  const ModelFrame& Frame() const override { return frame_; }

  // The resolved program and arguments (for reports and tests).
  const std::vector<std::string>& command() const { return command_; }

 protected:
  Vertices DoEvaluate(const Eigen::VectorXd& alpha) const override;

 private:
  // Runs the program once; returns the mesh it wrote.
  Mesh Run(const Eigen::VectorXd& alpha) const;

  std::string name_;
  std::filesystem::path source_;
  std::filesystem::path folder_;
  std::vector<std::string> command_;
  std::string output_name_ = "mesh.obj";
  double timeout_s_ = 60.0;
  std::vector<ParamInfo> params_;
  int num_vertices_ = 0;
  Faces faces_;
  LandmarkMap landmarks_;
  Eigen::VectorXd importance_;
  ModelFrame frame_;
};

}  // namespace headfit

#endif  // HEADFIT_MODELS_COMMAND_MODEL_H_
