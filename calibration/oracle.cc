#include "calibration/oracle.h"

#include <string>
#include <vector>

#include "calibration/calibrate.h"
#include "calibration/rigid_alignment.h"
#include "core/error.h"

namespace headfit {

Mesh OracleCalibration(const Mesh& base, const LandmarkMap& landmarks, const Mesh& truth,
                       const NonrigidOptions& options) {
  if (base.num_vertices() != truth.num_vertices() || base.num_faces() != truth.num_faces() ||
      base.faces != truth.faces) {
    throw InputError("oracle calibration: the truth mesh (" + std::to_string(truth.num_vertices()) +
                     " vertices) does not share O's (" + std::to_string(base.num_vertices()) +
                     ") topology");
  }
  NonrigidData data;
  std::vector<Eigen::Vector3d> model_points, truth_points;
  for (const LandmarkBinding& b : landmarks.bindings) {
    const bool bound = (b.vertex >= 0 && b.vertex < base.num_vertices()) ||
                       (b.vertex < 0 && b.face >= 0 && b.face < base.num_faces());
    if (!bound) continue;
    LandmarkTarget t;
    t.landmark = b.ibug_index;
    t.point = BoundPointOf(b, base.faces);
    t.target = t.point.On(truth.vertices);
    model_points.push_back(t.point.On(base.vertices));
    truth_points.push_back(t.target);
    data.landmarks.push_back(t);
  }
  Similarity truth_from_model;
  Eigen::Matrix3Xd src(3, model_points.size()), dst(3, truth_points.size());
  for (size_t k = 0; k < model_points.size(); ++k) {
    src.col(k) = model_points[k];
    dst.col(k) = truth_points[k];
  }
  if (!EstimateSimilarity(src, dst, Eigen::VectorXd(), 0.0, &truth_from_model)) {
    throw InputError("oracle calibration: " + std::to_string(model_points.size()) +
                     " landmarks bind on the model; at least 3 not on a line are needed");
  }
  // The truth's whole surface, as dense as its polygons.
  data.points.resize(3, truth.num_vertices() + truth.num_faces());
  data.points.leftCols(truth.num_vertices()) = truth.vertices.transpose();
  for (int f = 0; f < truth.num_faces(); ++f) {
    data.points.col(truth.num_vertices() + f) =
        (truth.vertices.row(truth.faces(f, 0)) + truth.vertices.row(truth.faces(f, 1)) +
         truth.vertices.row(truth.faces(f, 2)))
            .transpose() /
        3.0;
  }
  const Mesh placed{truth_from_model.Apply(base.vertices), base.faces};
  return Mesh{DeformNonrigid(placed, data, options).vertices, base.faces};
}

}  // namespace headfit
