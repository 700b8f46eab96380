#include "fitting/identifiability.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <optional>

#include "fitting/solvers.h"

namespace headfit {

bool ParamIdentifiability::HasFlag(const std::string& flag) const {
  return std::find(flags.begin(), flags.end(), flag) != flags.end();
}

nlohmann::json ParamIdentifiability::ToJson() const {
  nlohmann::json j;
  j["identifiable"] = identifiable;
  j["sensitivity"] = sensitivity;
  j["std_per_unit_noise"] =
      std_per_unit_noise < 0.0 ? nlohmann::json(nullptr) : nlohmann::json(std_per_unit_noise);
  j["uncertainty"] = uncertainty < 0.0 ? nlohmann::json(nullptr) : nlohmann::json(uncertainty);
  if (uncertainty_resampled >= 0.0) {
    j["uncertainty_noise"] =
        uncertainty_noise < 0.0 ? nlohmann::json(nullptr) : nlohmann::json(uncertainty_noise);
    j["uncertainty_resampled"] = uncertainty_resampled;
    j["response"] = std::isfinite(response) ? nlohmann::json(response) : nlohmann::json(nullptr);
  }
  j["max_cosine"] = max_cosine;
  j["flags"] = flags;
  if (!duplicates.empty()) j["duplicates"] = duplicates;
  return j;
}

std::vector<ParamIdentifiability> AnalyseIdentifiability(
    const HeadModel& model, const std::vector<int>& free_params, const Eigen::VectorXd& alpha,
    const RowJacobian& jacobian, const Eigen::VectorXd& omega, const Vertices& residual,
    const Vertices& target, bool estimate_pose, bool estimate_scale, const FitOptions& options,
    const NormalEquationBuilder* normal) {
  const auto& params = model.Params();
  const int k_all = model.NumParams();
  const int kf = static_cast<int>(free_params.size());
  const int pd = estimate_pose ? (estimate_scale ? 7 : 6) : 0;
  const int n = kf + pd;
  std::vector<ParamIdentifiability> out(static_cast<size_t>(k_all));
  for (int p = 0; p < k_all; ++p) {
    if (!params[p].fitted) {
      out[p].flags.push_back("not_fitted");
      out[p].identifiable = false;
    }
    if (alpha[p] <= options.bound_tolerance || alpha[p] >= 1.0 - options.bound_tolerance) {
      out[p].flags.push_back("at_bound");
    }
  }
  if (kf == 0) return out;

  // Sensitivity sum_i omega_i |J_ik|.
  Eigen::VectorXd sensitivity = Eigen::VectorXd::Zero(kf);
  {
    const Eigen::Index nv = residual.rows();
    std::vector<double> per_vertex(static_cast<size_t>(kf), 0.0);
    std::vector<int> touched;
    for (Eigen::Index i = 0; i < nv; ++i) {
      touched.clear();
      for (int c = 0; c < 3; ++c) {
        for (RowJacobian::InnerIterator it(jacobian, static_cast<int>(3 * i + c)); it; ++it) {
          const int k = static_cast<int>(it.col());
          if (per_vertex[k] == 0.0) touched.push_back(k);
          per_vertex[k] += it.value() * it.value();
        }
      }
      for (int k : touched) {
        sensitivity[k] += omega[i] * std::sqrt(per_vertex[k]);
        per_vertex[k] = 0.0;
      }
    }
  }

  Vertices lever;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  if (pd > 0) {
    centroid = (omega.transpose() * target).transpose() / std::max(omega.sum(), 1e-300);
    lever = target.rowwise() - centroid.transpose();
  }
  const Vertices zero = Vertices::Zero(residual.rows(), 3);
  Eigen::MatrixXd g1, g2;
  Eigen::VectorXd unused;
  // The solver's builder for this Jacobian, if it passed one on.
  std::optional<NormalEquationBuilder> own;
  if (normal == nullptr || normal->NumColumns() != jacobian.cols() ||
      normal->NumVertices() != residual.rows()) {
    normal = &own.emplace(jacobian);
  }
  normal->Build(zero, omega, lever, pd, &g1, &unused);
  normal->Build(zero, omega.cwiseProduct(omega), lever, pd, &g2, &unused);

  // Residual RMS per coordinate over the supported vertices.
  int supported = 0;
  double sq = 0.0;
  for (Eigen::Index i = 0; i < residual.rows(); ++i) {
    if (omega[i] > 0.0) {
      ++supported;
      sq += residual.row(i).squaredNorm();
    }
  }
  const double dof = std::max(1, 3 * supported - n);
  const double sigma = std::sqrt(sq / dof);

  // Pseudo-inverse of G; parameters with weight in its null space are
  // undetermined (their variance is infinite).
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(g1);
  const Eigen::VectorXd ev = eig.eigenvalues();
  const double ev_max = std::max(ev.maxCoeff(), 0.0);
  const double ev_tol = 1e-12 * ev_max;
  Eigen::VectorXd inv_ev = Eigen::VectorXd::Zero(n);
  Eigen::VectorXd null_weight = Eigen::VectorXd::Zero(n);
  for (int j = 0; j < n; ++j) {
    if (ev[j] > ev_tol && ev_max > 0.0) {
      inv_ev[j] = 1.0 / ev[j];
    } else {
      null_weight += eig.eigenvectors().col(j).cwiseAbs2();
    }
  }
  const Eigen::MatrixXd pinv =
      eig.eigenvectors() * inv_ev.asDiagonal() * eig.eigenvectors().transpose();
  // Only the diagonal of the sandwich pinv g2 pinv is reported: one matrix
  // product fewer (K = 200: ~30 M instructions).
  const Eigen::MatrixXd pinv_g2 = pinv * g2;
  const Eigen::VectorXd variance = pinv_g2.cwiseProduct(pinv).rowwise().sum();

  const double max_sens = sensitivity.maxCoeff();
  for (int k = 0; k < kf; ++k) {
    ParamIdentifiability& id = out[free_params[k]];
    id.sensitivity = sensitivity[k];
    const bool no_support = !(sensitivity[k] > 1e-12 * max_sens) || g1(k, k) <= 0.0;
    if (no_support) id.flags.push_back("no_weighted_support");
    for (int l = 0; l < kf && !no_support; ++l) {
      if (l == k || g1(l, l) <= 0.0) continue;
      const double cosine = std::abs(g1(k, l)) / std::sqrt(g1(k, k) * g1(l, l));
      id.max_cosine = std::max(id.max_cosine, cosine);
      if (cosine > options.duplicate_cosine) id.duplicates.push_back(params[free_params[l]].name);
    }
    if (!id.duplicates.empty()) id.flags.push_back("near_duplicate");
    if (pd > 0 && !no_support) {
      double worst_rigid = 0.0;
      for (int p = 0; p < 6; ++p) {
        const double gp = g1(kf + p, kf + p);
        if (gp > 0.0) {
          worst_rigid = std::max(worst_rigid, std::abs(g1(k, kf + p)) / std::sqrt(g1(k, k) * gp));
        }
      }
      if (worst_rigid > options.duplicate_cosine) id.flags.push_back("pose_ambiguous");
      if (pd == 7 && g1(kf + 6, kf + 6) > 0.0) {
        const double cs = std::abs(g1(k, kf + 6)) / std::sqrt(g1(k, k) * g1(kf + 6, kf + 6));
        if (cs > options.duplicate_cosine) id.flags.push_back("scale_ambiguous");
      }
    }
    if (null_weight[k] > 1e-6) {
      id.flags.push_back("undetermined");
      id.std_per_unit_noise = -1.0;
      id.uncertainty = -1.0;
    } else {
      id.std_per_unit_noise = std::sqrt(std::max(0.0, variance[k]));
      id.uncertainty = sigma * id.std_per_unit_noise;
      if (!no_support && id.uncertainty > options.weak_uncertainty) id.flags.push_back("weak");
    }
    id.identifiable =
        !(no_support || id.HasFlag("near_duplicate") || id.HasFlag("pose_ambiguous") ||
          id.HasFlag("scale_ambiguous") || id.HasFlag("undetermined") || id.HasFlag("weak"));
  }
  return out;
}

void CombineUncertainty(const Eigen::VectorXd& resampled, const FitOptions& options,
                        std::vector<ParamIdentifiability>* identifiability,
                        const Eigen::VectorXd* response) {
  for (size_t p = 0; p < identifiability->size(); ++p) {
    ParamIdentifiability& id = (*identifiability)[p];
    if (id.HasFlag("not_fitted") || static_cast<Eigen::Index>(p) >= resampled.size()) continue;
    id.uncertainty_noise = id.uncertainty;
    id.uncertainty_resampled = resampled[static_cast<Eigen::Index>(p)];
    if (response && static_cast<Eigen::Index>(p) < response->size()) {
      id.response = (*response)[static_cast<Eigen::Index>(p)];
    }
    if (id.uncertainty < 0.0) continue;  // undetermined stays infinite
    id.uncertainty = std::hypot(id.uncertainty_noise, id.uncertainty_resampled);
    auto add = [&id](const char* flag) {
      if (!id.HasFlag(flag)) id.flags.push_back(flag);
    };
    if (id.uncertainty > options.weak_uncertainty && !id.HasFlag("no_weighted_support")) {
      add("weak");
    }
    if (id.HasFlag("at_bound") && id.uncertainty > 0.5 * options.weak_uncertainty) {
      add("at_bound_untrusted");
    }
    id.identifiable = id.identifiable && !id.HasFlag("weak") && !id.HasFlag("at_bound_untrusted");
  }
}

}  // namespace headfit
