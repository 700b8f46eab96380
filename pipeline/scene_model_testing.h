// A morph model over calibrate's test scene (calibration/calibrate_test_scene.h)
// for the tests of the stages that need a model: refinement, uncertainty.
#ifndef HEADFIT_PIPELINE_SCENE_MODEL_TESTING_H_
#define HEADFIT_PIPELINE_SCENE_MODEL_TESTING_H_

#include <Eigen/SparseCore>
#include <filesystem>
#include <string>
#include <vector>

#include "calibration/calibrate_test_scene.h"
#include "models/model.h"

namespace headfit::test_scene {

// A morph model over the calibrate tests' head: parameter 0 adds the
// scene's smooth deformation (2 alpha_0 of it; the scene's truth is
// alpha_0 = 0.5), parameter 1 widens the head about its centre (neutral
// 0.5). With `with_back`, parameter 2 raises a bump on the back of the head,
// where the scene has no datum (neutral 0.5, flat).
class SceneModel : public HeadModel {
 public:
  explicit SceneModel(const Scene& scene, bool with_back = false)
      : base_(scene.base), landmarks_(scene.input.landmark_map) {
    deform_ = scene.truth_model.vertices - scene.base.vertices;
    widen_ = Vertices::Zero(base_.num_vertices(), 3);
    widen_.col(0) = 0.2 * base_.vertices.col(0);
    back_ = Vertices::Zero(base_.num_vertices(), 3);
    params_ = {{"deform", "deform", "deform", 0.0, 1.0, 0.0, true},
               {"width", "width", "width", 0.0, 1.0, 0.5, true}};
    if (with_back) {
      for (int i = 0; i < base_.num_vertices(); ++i) {
        const Eigen::Vector3d p = base_.vertices.row(i);
        // A smooth 30-unit bump centred on the back (z < 0), nothing in front.
        const double along = -p.normalized().z();
        if (along > 0.5) back_.row(i) = 30.0 * (along - 0.5) * 2.0 * p.normalized().transpose();
      }
      params_.push_back({"back", "back", "back", 0.0, 1.0, 0.5, true});
    }
  }
  std::string Kind() const override { return "morph"; }
  std::string Name() const override { return "scene"; }
  std::filesystem::path Source() const override { return "scene"; }
  const std::vector<ParamInfo>& Params() const override { return params_; }
  int NumVertices() const override { return base_.num_vertices(); }
  const Faces& GetFaces() const override { return base_.faces; }
  bool HasJacobian() const override { return true; }
  Eigen::SparseMatrix<double> Jacobian(const Eigen::VectorXd&) const override {
    Eigen::SparseMatrix<double> jacobian(3 * NumVertices(), NumParams());
    std::vector<Eigen::Triplet<double>> entries;
    for (int i = 0; i < NumVertices(); ++i) {
      for (int c = 0; c < 3; ++c) {
        entries.emplace_back(3 * i + c, 0, 2.0 * deform_(i, c));
        if (widen_(i, c) != 0.0) entries.emplace_back(3 * i + c, 1, widen_(i, c));
        if (NumParams() > 2 && back_(i, c) != 0.0) {
          entries.emplace_back(3 * i + c, 2, 2.0 * back_(i, c));
        }
      }
    }
    jacobian.setFromTriplets(entries.begin(), entries.end());
    return jacobian;
  }
  const LandmarkMap& Landmarks() const override { return landmarks_; }
  const Eigen::VectorXd& Importance() const override { return importance_; }
  const ModelFrame& Frame() const override { return frame_; }

 protected:
  Vertices DoEvaluate(const Eigen::VectorXd& alpha) const override {
    Vertices v = base_.vertices + 2.0 * alpha[0] * deform_ + (alpha[1] - 0.5) * widen_;
    if (NumParams() > 2) v += 2.0 * (alpha[2] - 0.5) * back_;
    return v;
  }

 private:
  Mesh base_;
  LandmarkMap landmarks_;
  Vertices deform_, widen_, back_;
  std::vector<ParamInfo> params_;
  Eigen::VectorXd importance_;
  ModelFrame frame_;
};

}  // namespace headfit::test_scene

#endif  // HEADFIT_PIPELINE_SCENE_MODEL_TESTING_H_
