#include "fitting/weights.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "core/error.h"
#include "fitting/region_weights.h"

namespace headfit {

Eigen::SparseMatrix<double> VertexMovement(const std::vector<const RowJacobian*>& jacobians,
                                           int num_vertices) {
  // Per (vertex, param): the norm of the 3-vector J_{3i..3i+2, k}; the
  // maximum over the Jacobians (pieces of a kinked model) is kept.
  std::vector<Eigen::Triplet<double>> triplets;
  int cols = 0;
  for (const RowJacobian* jacobian : jacobians) {
    if (jacobian->rows() != 3 * num_vertices) {
      throw InputError("Jacobian has " + std::to_string(jacobian->rows()) + " rows, expected " +
                       std::to_string(3 * num_vertices));
    }
    cols = static_cast<int>(jacobian->cols());
    std::vector<double> sq(static_cast<size_t>(cols), 0.0);
    std::vector<int> touched;
    for (int i = 0; i < num_vertices; ++i) {
      touched.clear();
      for (int c = 0; c < 3; ++c) {
        for (RowJacobian::InnerIterator it(*jacobian, 3 * i + c); it; ++it) {
          const int k = static_cast<int>(it.col());
          if (sq[k] == 0.0) touched.push_back(k);
          sq[k] += it.value() * it.value();
        }
      }
      for (int k : touched) {
        triplets.emplace_back(i, k, std::sqrt(sq[k]));
        sq[k] = 0.0;
      }
    }
  }
  Eigen::SparseMatrix<double> result(num_vertices, cols);
  result.setFromTriplets(triplets.begin(), triplets.end(),
                         [](double a, double b) { return std::max(a, b); });
  return result;
}

namespace {

// `total` spread evenly over the model's landmark bindings, each binding's
// share over its vertices (barycentric weights); vertices with nu = 0 and
// their share are left out.
Eigen::VectorXd LandmarkTermWeights(const HeadModel& model, const Eigen::VectorXd& nu, double total,
                                    const LandmarkConfidence* confidence) {
  const int n = model.NumVertices();
  Eigen::VectorXd weight = Eigen::VectorXd::Zero(n);
  const auto& bindings = model.Landmarks().bindings;
  if (!(total > 0.0) || bindings.empty()) return weight;
  const double per_landmark = total / static_cast<double>(bindings.size());
  const Faces& faces = model.GetFaces();
  auto add = [&](int v, double share) {
    if (v >= 0 && v < n && nu[v] > 0.0) weight[v] += share * per_landmark;
  };
  for (const LandmarkBinding& b : bindings) {
    double trust = 1.0;
    if (confidence != nullptr) {
      const auto it = confidence->find(b.ibug_index);
      trust = it == confidence->end() ? 0.0 : std::clamp(it->second, 0.0, 1.0);
    }
    if (!(trust > 0.0)) continue;
    if (b.vertex >= 0) {
      add(b.vertex, trust);
    } else if (b.face >= 0 && b.face < faces.rows()) {
      for (int c = 0; c < 3; ++c) add(faces(b.face, c), trust * b.barycentric[c]);
    }
  }
  return weight;
}

}  // namespace

double LandmarkConfidenceFromReprojection(double reprojection_error_px, double sigma_px) {
  if (!std::isfinite(reprojection_error_px) || !(sigma_px > 0.0)) return 0.0;
  const double r = reprojection_error_px / sigma_px;
  return std::exp(-r * r);
}

VertexWeights ComputeVertexWeights(const HeadModel& model,
                                   const Eigen::SparseMatrix<double>& movement, double diagonal,
                                   const FitOptions& options, const Vertices* base_vertices,
                                   const LandmarkConfidence* landmark_confidence) {
  const int n = model.NumVertices();
  VertexWeights w;
  const Eigen::VectorXd& importance = model.Importance();
  if (options.use_importance && importance.size() > 0) {
    if (importance.size() != n) {
      throw InputError("model " + model.Name() + ": importance has " +
                       std::to_string(importance.size()) + " entries for " + std::to_string(n) +
                       " vertices");
    }
    if ((importance.array() < 0.0).any() || !importance.allFinite()) {
      throw InputError("model " + model.Name() + ": importance must be finite and >= 0");
    }
    w.nu = importance;
  } else {
    w.nu = Eigen::VectorXd::Ones(n);
  }
  // Region weights multiply the importance (see region_weights.h for why).
  if (RegionWeightsActive(options.region_weights)) {
    const Vertices neutral =
        base_vertices == nullptr ? model.Evaluate(model.NeutralAlpha()) : Vertices();
    const Vertices& base = base_vertices == nullptr ? neutral : *base_vertices;
    if (base.rows() != n) {
      throw InputError("model " + model.Name() + ": base mesh has " + std::to_string(base.rows()) +
                       " vertices for " + std::to_string(n));
    }
    w.region = RegionWeightFactors(model, base, options.region_weights, options.region_radius,
                                   options.region_falloff);
    w.nu = w.nu.cwiseProduct(w.region);
  } else {
    w.region = Eigen::VectorXd::Ones(n);
  }
  // Seam copies: every member of a weld group gets the group's mean
  // importance divided by the group size, so the group counts once.
  const std::vector<int> weld = model.WeldMap();
  if (static_cast<int>(weld.size()) == n) {
    // Representatives are vertex indices: per-representative sums in arrays.
    std::vector<double> sum(static_cast<size_t>(n), 0.0);
    std::vector<int> count(static_cast<size_t>(n), 0);
    const bool valid =
        std::all_of(weld.begin(), weld.end(), [n](int r) { return r >= 0 && r < n; });
    if (!valid) {
      throw InputError("model " + model.Name() + ": weld map names a vertex out of range");
    }
    for (int i = 0; i < n; ++i) {
      sum[weld[i]] += w.nu[i];
      count[weld[i]] += 1;
    }
    for (int i = 0; i < n; ++i) {
      const int c = count[weld[i]];
      if (c > 1) w.nu[i] = sum[weld[i]] / c / c;
    }
  }

  const double threshold = options.phi_threshold * diagonal;
  Eigen::SparseMatrix<double> by_vertex = movement;  // #V x K, column major
  Eigen::SparseMatrix<double, Eigen::RowMajor> rows = by_vertex;
  w.moving_params = Eigen::VectorXi::Zero(n);
  Eigen::VectorXd row_norm = Eigen::VectorXd::Zero(n);
  for (int i = 0; i < n; ++i) {
    double sq = 0.0;
    for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(rows, i); it; ++it) {
      if (it.value() > threshold) ++w.moving_params[i];
      sq += it.value() * it.value();
    }
    row_norm[i] = std::sqrt(sq);
  }
  w.phi = Eigen::VectorXd::Zero(n);
  if (options.phi == "count") {
    for (int i = 0; i < n; ++i) {
      if (w.moving_params[i] > 0) w.phi[i] = 1.0 / w.moving_params[i];
    }
  } else if (options.phi == "none") {
    w.phi.setOnes();
  } else {  // "jacobian": 1/|J_i|, normalised so the median supported value is 1
    std::vector<double> supported;
    for (int i = 0; i < n; ++i) {
      if (w.moving_params[i] > 0) supported.push_back(row_norm[i]);
    }
    if (!supported.empty()) {
      std::nth_element(supported.begin(), supported.begin() + supported.size() / 2,
                       supported.end());
      const double median = supported[supported.size() / 2];
      for (int i = 0; i < n; ++i) {
        if (w.moving_params[i] > 0) w.phi[i] = median / row_norm[i];
      }
    }
  }
  w.omega = w.nu.cwiseProduct(w.phi);
  w.landmark =
      LandmarkTermWeights(model, w.nu, options.landmark_share * w.omega.sum(), landmark_confidence);
  w.omega += w.landmark;
  return w;
}

}  // namespace headfit
