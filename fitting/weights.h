// Per-vertex weights of the fit loss: omega_i = nu_i * phi_i.
//
// nu_i says how much vertex i matters (the model's importance data, uniform
// when it has none); seam copies listed in the model's WeldMap share one
// vertex's weight so a seam point is not counted several times. phi_i says
// how much vertex i can tell about alpha: by default 1/m_i, where m_i is the
// number of fitted parameters whose targets move vertex i by more than a
// threshold, so vertices moved by many parameters do not dominate; m_i = 0
// gives phi_i = 0 (the vertex says nothing about alpha).
//
// The landmark term adds to omega: the model's landmark points together
// weigh fit.landmark_share x sum_i nu_i phi_i, each landmark the same,
// spread over its bound vertex (or its face's vertices by the barycentric
// weights). Landmark points are where calibration pins C along the surface
// too, so they carry the along-surface information the rest of C lacks.
// Vertices with nu = 0 get none (the model marked them unimportant).
// `landmark_confidence` (iBUG index -> factor in [0, 1]) scales each
// landmark's share; landmarks it does not list get 0. nullptr: 1 for all.
#ifndef HEADFIT_FITTING_WEIGHTS_H_
#define HEADFIT_FITTING_WEIGHTS_H_

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <map>
#include <vector>

#include "core/mesh.h"
#include "fitting/fit_options.h"
#include "models/model.h"

namespace headfit {

// dT/dalpha restricted to the fitted parameters, row 3*i+c = vertex i coord c.
using RowJacobian = Eigen::SparseMatrix<double, Eigen::RowMajor>;

// iBUG landmark index (1-based) -> how far C's landmark point is trusted, in
// [0, 1] (fit.landmark_share).
using LandmarkConfidence = std::map<int, double>;

// The confidence of a landmark triangulated with this multi-view
// reprojection error: exp(-(error / sigma)^2), sigma =
// fit.landmark_reprojection_px. Detected landmarks (a few pixels) get
// almost none: their bias would be fitted, not C's surface.
double LandmarkConfidenceFromReprojection(double reprojection_error_px, double sigma_px);

struct VertexWeights {
  Eigen::VectorXd region;         // region-weight factor (fit.region_weights; 1 = none)
  Eigen::VectorXd nu;             // importance x region factor, after the seam split
  Eigen::VectorXd phi;            // information weight
  Eigen::VectorXd landmark;       // the landmark term's weight (fit.landmark_share)
  Eigen::VectorXd omega;          // nu .* phi + landmark, the loss weight
  Eigen::VectorXi moving_params;  // m_i
};

// `movement(i, k)` = displacement of vertex i over the full range of fitted
// parameter k (#V x K_fit). `diagonal` = the base mesh's bounding-box
// diagonal (the threshold is relative to it). `base_vertices` = T(start
// alpha), where the region weights' landmarks are placed; only read when
// some region weight differs from 1 (nullptr: the model is evaluated at its
// neutral alpha then).
VertexWeights ComputeVertexWeights(const HeadModel& model,
                                   const Eigen::SparseMatrix<double>& movement, double diagonal,
                                   const FitOptions& options,
                                   const Vertices* base_vertices = nullptr,
                                   const LandmarkConfidence* landmark_confidence = nullptr);

// Per-vertex, per-parameter displacement norms |J_{i,k}| of a Jacobian
// (#V x K, sparse); the entry-wise maximum over several Jacobians is taken.
Eigen::SparseMatrix<double> VertexMovement(const std::vector<const RowJacobian*>& jacobians,
                                           int num_vertices);

}  // namespace headfit

#endif  // HEADFIT_FITTING_WEIGHTS_H_
