// The residual metric of the fit: the calibrated model C is trusted across
// its surface everywhere but along it only near the model's landmarks.
//
// Why: calibration places C's vertices across the surface from data (SfM
// points and silhouettes measure distances to the surface), but along the
// surface only the landmarks pin them; in between, the tangential placement
// is whatever the deformation prior chose. On the shipped sample set, truth
// plus only the normal part of C's error gives param_mae 0.018, truth plus
// only the tangential part 0.070 (C itself: 0.083): the tangential error,
// which the data cannot correct, dominates the parameter error.
//
// The metric measures vertex i's residual r as |P_i r| with
//   P_i = n_i n_i^T + sqrt(w_i) (I - n_i n_i^T),
//   w_i = max(w_min, exp(-(d_i / (radius x head height))^2)),
// n_i the unit normal of the base mesh T(start alpha) at vertex i (shared by
// a vertex's seam copies), d_i its distance to the nearest landmark of the
// model, w_min = fit.tangential_weight, radius = fit.tangential_radius. With
// w_min = 1 every P_i is the identity (the plain Euclidean loss).
#ifndef HEADFIT_FITTING_TANGENTIAL_METRIC_H_
#define HEADFIT_FITTING_TANGENTIAL_METRIC_H_

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <vector>

#include "core/mesh.h"
#include "fitting/weights.h"
#include "models/model.h"

namespace headfit {

struct TangentialMetric {
  // P_i per vertex; empty = the identity everywhere.
  std::vector<Eigen::Matrix3d> roots;
  Eigen::VectorXd tangential_weight;  // w_i (empty with roots)

  bool IsIdentity() const { return roots.empty(); }
  // P_i x_i for every vertex.
  Vertices Apply(const Vertices& vertices) const;
  // P J for a (3V x K) Jacobian (the block-diagonal P of all vertices).
  Eigen::SparseMatrix<double> Apply(const Eigen::SparseMatrix<double>& jacobian) const;
  Eigen::MatrixXd Apply(const Eigen::MatrixXd& jacobian) const;
};

// The metric of the header comment on the base mesh `base_vertices` =
// T(start alpha). Identity when tangential_weight >= 1 or the model binds no
// landmark (then nothing tells where the tangential placement is trusted).
TangentialMetric MakeTangentialMetric(const HeadModel& model, const Vertices& base_vertices,
                                      double tangential_weight, double radius);

// Xi seen through a metric: Evaluate and Jacobian return P_i T_i(alpha) and
// P dT/dalpha, everything else is the wrapped model's. Fitting this model to
// P_i C'_i minimises sum_i omega_i |P_i (C'_i - T_i(alpha))|.
class MetricModel : public ForwardingModel {
 public:
  // Both must outlive this object.
  MetricModel(const HeadModel& model, const TangentialMetric& metric)
      : ForwardingModel(model), metric_(metric) {}

  Eigen::SparseMatrix<double> Jacobian(const Eigen::VectorXd& alpha) const override {
    return metric_.Apply(inner().Jacobian(alpha));
  }

 protected:
  Vertices DoEvaluate(const Eigen::VectorXd& alpha) const override {
    return metric_.Apply(inner().Evaluate(alpha));
  }

 private:
  const TangentialMetric& metric_;
};

}  // namespace headfit

#endif  // HEADFIT_FITTING_TANGENTIAL_METRIC_H_
