#include "models/model.h"

#include <cmath>
#include <numeric>

#include "core/error.h"

namespace headfit {

Eigen::Vector3d LandmarkMap::Position(const LandmarkBinding& binding, const Vertices& vertices,
                                      const Faces& faces) const {
  if (binding.vertex >= 0) return vertices.row(binding.vertex).transpose();
  const Eigen::Vector3i face = faces.row(binding.face).transpose();
  return binding.barycentric[0] * vertices.row(face[0]).transpose() +
         binding.barycentric[1] * vertices.row(face[1]).transpose() +
         binding.barycentric[2] * vertices.row(face[2]).transpose();
}

int HeadModel::FindParam(const std::string& name_or_id) const {
  const auto& params = Params();
  for (size_t k = 0; k < params.size(); ++k) {
    if (params[k].name == name_or_id || params[k].id == name_or_id) {
      return static_cast<int>(k);
    }
  }
  return -1;
}

Eigen::VectorXd HeadModel::NeutralAlpha() const {
  const auto& params = Params();
  Eigen::VectorXd alpha(static_cast<Eigen::Index>(params.size()));
  for (size_t k = 0; k < params.size(); ++k) alpha[k] = params[k].NeutralAlpha();
  return alpha;
}

Vertices HeadModel::Evaluate(const Eigen::VectorXd& alpha) const {
  if (alpha.size() != NumParams()) {
    throw InputError("model " + Name() + ": expected " + std::to_string(NumParams()) +
                     " parameters, got " + std::to_string(alpha.size()));
  }
  for (Eigen::Index k = 0; k < alpha.size(); ++k) {
    if (!std::isfinite(alpha[k]) || alpha[k] < 0.0 || alpha[k] > 1.0) {
      throw InputError("model " + Name() + ": parameter '" + Params()[k].name +
                       "' = " + std::to_string(alpha[k]) + " is outside [0, 1]");
    }
  }
  ++evaluation_count_;
  return DoEvaluate(alpha);
}

Mesh HeadModel::EvaluateMesh(const Eigen::VectorXd& alpha) const {
  Mesh mesh;
  mesh.vertices = Evaluate(alpha);
  mesh.faces = GetFaces();
  return mesh;
}

Eigen::SparseMatrix<double> HeadModel::Jacobian(const Eigen::VectorXd&) const {
  throw NotImplementedError("model " + Name() + " (" + Kind() + ") does not provide a Jacobian");
}

std::vector<int> HeadModel::WeldMap() const {
  std::vector<int> weld(static_cast<size_t>(NumVertices()));
  std::iota(weld.begin(), weld.end(), 0);
  return weld;
}

const OptionSchema<ModelOptions>& ModelOptions::Schema() {
  using O = ModelOptions;
  static const OptionSchema<O> schema =
      OptionSchema<O>("model")
          .Flag("lad_head_size_bone_scale", &O::lad_head_size_bone_scale,
                "LAD: apply Head Size as a bone scale about the mHead pivot (spec step 5).")
          .Flag("lad_include_expressions", &O::lad_include_expressions,
                "LAD: expose the expression parameters (Express_*, Lipsync, Blink) for fitting.")
          .Text("lad_sex", &O::lad_sex, {"female", "male"},
                "LAD: the avatar's sex, a fixed choice that is not fitted.")
          .Number("command_timeout_s", &O::command_timeout_s, Range::Above(0),
                  "Black-box models: seconds before one generator run is killed.")
          .Text("landmarks", &O::landmarks, {},
                "A landmarks file that replaces the model's own binding (for example one "
                "written by `headfit model landmarks`); empty: the model's own.");
  return schema;
}

void ModelOptions::Check() const { Schema().CheckValues(*this); }

}  // namespace headfit
