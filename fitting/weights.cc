#include "fitting/weights.h"

#include <algorithm>
#include <unordered_map>

#include "core/error.h"

namespace headfit {

Eigen::SparseMatrix<double> VertexMovement(const std::vector<const RowJacobian*>& jacobians,
                                           int num_vertices) {
  // Accumulate squared displacements per (vertex, param) for each Jacobian,
  // then take the maximum norm over the Jacobians (pieces of a kinked model).
  Eigen::SparseMatrix<double> result;
  for (const RowJacobian* jacobian : jacobians) {
    if (jacobian->rows() != 3 * num_vertices) {
      throw InputError("Jacobian has " + std::to_string(jacobian->rows()) +
                       " rows, expected " + std::to_string(3 * num_vertices));
    }
    std::vector<Eigen::Triplet<double>> triplets;
    triplets.reserve(static_cast<size_t>(jacobian->nonZeros()));
    for (int row = 0; row < jacobian->outerSize(); ++row) {
      for (RowJacobian::InnerIterator it(*jacobian, row); it; ++it) {
        triplets.emplace_back(row / 3, static_cast<int>(it.col()), it.value() * it.value());
      }
    }
    Eigen::SparseMatrix<double> squared(num_vertices, jacobian->cols());
    squared.setFromTriplets(triplets.begin(), triplets.end());  // sums coords
    squared = squared.cwiseSqrt();
    result = result.size() == 0 ? squared : Eigen::SparseMatrix<double>(result.cwiseMax(squared));
  }
  return result;
}

VertexWeights ComputeVertexWeights(const HeadModel& model,
                                   const Eigen::SparseMatrix<double>& movement,
                                   double diagonal, const FitOptions& options) {
  const int n = model.NumVertices();
  VertexWeights w;
  const Eigen::VectorXd& importance = model.Importance();
  if (options.use_importance && importance.size() > 0) {
    if (importance.size() != n) {
      throw InputError("model " + model.Name() + ": importance has " +
                       std::to_string(importance.size()) + " entries for " +
                       std::to_string(n) + " vertices");
    }
    if ((importance.array() < 0.0).any() || !importance.allFinite()) {
      throw InputError("model " + model.Name() + ": importance must be finite and >= 0");
    }
    w.nu = importance;
  } else {
    w.nu = Eigen::VectorXd::Ones(n);
  }
  // Seam copies: every member of a weld group gets the group's mean
  // importance divided by the group size, so the group counts once.
  const std::vector<int> weld = model.WeldMap();
  if (static_cast<int>(weld.size()) == n) {
    std::unordered_map<int, std::pair<double, int>> groups;
    for (int i = 0; i < n; ++i) {
      auto& g = groups[weld[static_cast<size_t>(i)]];
      g.first += w.nu[i];
      g.second += 1;
    }
    for (int i = 0; i < n; ++i) {
      const auto& g = groups[weld[static_cast<size_t>(i)]];
      if (g.second > 1) w.nu[i] = g.first / g.second / g.second;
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
  return w;
}

}  // namespace headfit
