// headfit's own morph-target model format (headfit-model/1), see
// models/README.md: base.obj + MakeHuman-style .target files + model.json.
#ifndef HEADFIT_MODELS_MORPH_MODEL_H_
#define HEADFIT_MODELS_MORPH_MODEL_H_

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "core/file_util.h"
#include "models/linear_morphs.h"
#include "models/model.h"

namespace headfit {

// Reads a .target file: `vertex_index dx dy dz` lines (0-based), `#`
// comments, blank lines. Throws InputError naming file and line for a
// malformed line, a non-finite number or an index >= num_vertices.
SparseDelta ReadTargetFile(const std::filesystem::path& path, int num_vertices);
// Same, from text already in memory (`source` names it in errors; the
// delta is named after its stem).
SparseDelta ParseTarget(const std::string& text, const std::filesystem::path& source,
                        int num_vertices);

// Writes a .target file with `digits` significant digits (only the listed
// vertices; a morph's untouched vertices are simply absent).
std::string FormatTarget(const SparseDelta& delta, const std::string& comment, int digits = 5);

// Parses "+x", "-y", ... into a unit vector; InputError names `key`/`where`.
Eigen::Vector3d ParseAxis(const std::string& text, const std::string& where);
// Meters per unit for "mm", "cm", "m".
double MetersPerUnit(const std::string& units, const std::string& where);

class MorphModel : public HeadModel {
 public:
  // `model_json` is the path of model.json (already parsed as `json`).
  static std::unique_ptr<MorphModel> Load(const std::filesystem::path& model_json,
                                          const Json& json);

  std::string Kind() const override { return "morph"; }
  std::string Name() const override { return name_; }
  std::filesystem::path Source() const override { return source_; }
  const std::vector<ParamInfo>& Params() const override { return params_; }
  int NumVertices() const override { return static_cast<int>(morphs_.base().rows()); }
  const Faces& GetFaces() const override { return faces_; }
  bool HasJacobian() const override { return true; }
  Eigen::SparseMatrix<double> Jacobian(const Eigen::VectorXd& alpha) const override;
  const LandmarkMap& Landmarks() const override { return landmarks_; }
  const Eigen::VectorXd& Importance() const override { return importance_; }
  const ModelFrame& Frame() const override { return frame_; }

 protected:
  Vertices DoEvaluate(const Eigen::VectorXd& alpha) const override;

 private:
  std::string name_;
  std::filesystem::path source_;
  std::vector<ParamInfo> params_;
  LinearMorphs morphs_;
  Faces faces_;
  LandmarkMap landmarks_;
  Eigen::VectorXd importance_;
  ModelFrame frame_;
};

// Reads importance.txt: one finite, non-negative number per line (`#`
// comments allowed), exactly num_vertices of them.
Eigen::VectorXd ReadImportance(const std::filesystem::path& path, int num_vertices);

}  // namespace headfit

#endif  // HEADFIT_MODELS_MORPH_MODEL_H_
