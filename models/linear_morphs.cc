#include "models/linear_morphs.h"

#include <algorithm>
#include <utility>

namespace headfit {

double WeightFunction::Slope(double alpha) const {
  // The piece [a, b) that holds alpha; at alpha = 1 the last piece, which
  // lies on the left.
  double a = 0.0;
  double b = 1.0;
  for (double k : kinks) {
    if (k <= 0.0 || k >= 1.0) continue;
    if (alpha >= 1.0 || k <= alpha) {
      a = std::max(a, k);
    } else {
      b = std::min(b, k);
    }
  }
  const double h = b - a;
  if (h <= 0.0) return 0.0;
  // Sampling inside the piece avoids the step values a rule may take exactly
  // at a kink; on an affine piece the difference quotient is exact.
  const double x1 = a + h / 3.0;
  const double x2 = a + 2.0 * h / 3.0;
  return (value(x2) - value(x1)) / (x2 - x1);
}

LinearMorphs::LinearMorphs(Vertices base, std::vector<SparseDelta> deltas,
                           std::vector<MorphTerm> terms, int num_params)
    : base_(std::move(base)),
      deltas_(std::move(deltas)),
      terms_(std::move(terms)),
      num_params_(num_params) {}

bool LinearMorphs::GateOpen(const MorphTerm& term, const Eigen::VectorXd& alpha) const {
  if (term.gate.param < 0) return true;
  return (alpha[term.gate.param] > term.gate.threshold) == term.gate.above;
}

std::vector<double> LinearMorphs::TermWeights(const Eigen::VectorXd& alpha) const {
  std::vector<double> weights(terms_.size());
  for (size_t t = 0; t < terms_.size(); ++t) {
    const MorphTerm& term = terms_[t];
    weights[t] = GateOpen(term, alpha) ? term.weight.value(alpha[term.param]) : term.gate.fallback;
  }
  return weights;
}

Vertices LinearMorphs::Evaluate(const Eigen::VectorXd& alpha) const {
  Vertices result = base_;
  const std::vector<double> weights = TermWeights(alpha);
  for (size_t t = 0; t < terms_.size(); ++t) {
    const double w = weights[t];
    if (w == 0.0) continue;
    const SparseDelta& delta = deltas_[static_cast<size_t>(terms_[t].delta)];
    for (size_t j = 0; j < delta.indices.size(); ++j) {
      result.row(delta.indices[j]) += w * delta.offsets[j].transpose();
    }
  }
  return result;
}

Eigen::SparseMatrix<double> LinearMorphs::Jacobian(const Eigen::VectorXd& alpha) const {
  std::vector<Eigen::Triplet<double>> triplets;
  for (const MorphTerm& term : terms_) {
    if (!GateOpen(term, alpha)) continue;  // fallback is a constant
    const double slope = term.weight.Slope(alpha[term.param]);
    if (slope == 0.0) continue;
    const SparseDelta& delta = deltas_[static_cast<size_t>(term.delta)];
    for (size_t j = 0; j < delta.indices.size(); ++j) {
      for (int c = 0; c < 3; ++c) {
        triplets.emplace_back(3 * delta.indices[j] + c, term.param, slope * delta.offsets[j][c]);
      }
    }
  }
  Eigen::SparseMatrix<double> jacobian(3 * base_.rows(), num_params_);
  // Duplicates (two terms on one vertex and parameter) are summed.
  jacobian.setFromTriplets(triplets.begin(), triplets.end());
  return jacobian;
}

}  // namespace headfit
