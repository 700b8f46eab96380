// The piecewise-linear morph sum shared by the morph-target model and LAD:
//   T(alpha) = B + sum_terms f_t(alpha_{p(t)}) * Delta_{d(t)}
// where each weight function f_t is piecewise linear in one parameter's alpha.
// Keeping both models on this one evaluator means the Jacobian code (the
// slope of each f_t times its sparse delta) is written and tested once.
#ifndef HEADFIT_MODELS_LINEAR_MORPHS_H_
#define HEADFIT_MODELS_LINEAR_MORPHS_H_

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <functional>
#include <string>
#include <vector>

#include "core/mesh.h"

namespace headfit {

// A sparse per-vertex displacement field (a morph target).
struct SparseDelta {
  std::string name;
  std::vector<int> indices;              // vertex indices, any order
  std::vector<Eigen::Vector3d> offsets;  // same length as indices
};

// A weight as a function of alpha in [0,1] that is affine between the sorted
// `kinks` (which need not include 0 and 1). `value` is the exact rule (it may
// be a step at a kink); slopes are measured inside each piece.
struct WeightFunction {
  std::function<double(double)> value;
  std::vector<double> kinks;

  // Slope of the piece that contains alpha on its right (the left at 1).
  double Slope(double alpha) const;
};

// Gates a term on another parameter, for LAD's sex rule: the term uses its
// weight only when (alpha[param] > threshold) == above, else `fallback`.
struct TermGate {
  int param = -1;  // -1: no gate
  double threshold = 0.5;
  bool above = true;
  double fallback = 0.0;
};

struct MorphTerm {
  int param = 0;  // index into alpha
  int delta = 0;  // index into the deltas
  WeightFunction weight;
  TermGate gate;
};

class LinearMorphs {
 public:
  LinearMorphs() = default;
  LinearMorphs(Vertices base, std::vector<SparseDelta> deltas, std::vector<MorphTerm> terms,
               int num_params);

  const Vertices& base() const { return base_; }
  const std::vector<SparseDelta>& deltas() const { return deltas_; }
  const std::vector<MorphTerm>& terms() const { return terms_; }
  int num_params() const { return num_params_; }

  // Effective weight of each term at alpha (gates applied).
  std::vector<double> TermWeights(const Eigen::VectorXd& alpha) const;
  Vertices Evaluate(const Eigen::VectorXd& alpha) const;
  // (3V x K), row 3*i+c; the right-hand piece at kinks.
  Eigen::SparseMatrix<double> Jacobian(const Eigen::VectorXd& alpha) const;

 private:
  bool GateOpen(const MorphTerm& term, const Eigen::VectorXd& alpha) const;

  Vertices base_;
  std::vector<SparseDelta> deltas_;
  std::vector<MorphTerm> terms_;
  int num_params_ = 0;
};

}  // namespace headfit

#endif  // HEADFIT_MODELS_LINEAR_MORPHS_H_
