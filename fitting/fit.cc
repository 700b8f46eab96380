#include "fitting/fit.h"

#include <algorithm>
#include <chrono>

#include "core/error.h"
#include "core/log.h"
#include "fitting/solvers.h"
#include "fitting/tangential_metric.h"

namespace headfit {
FitResult FitModel(const HeadModel& model, const Vertices& calibrated, const FitOptions& options,
                   const LandmarkConfidence* landmark_confidence,
                   const Eigen::VectorXd* start_alpha) {
  options.Check();
  if (calibrated.rows() != model.NumVertices()) {
    throw InputError("calibrated model has " + std::to_string(calibrated.rows()) +
                     " vertices but model " + model.Name() + " has " +
                     std::to_string(model.NumVertices()) +
                     " (C must be in the model's vertex order)");
  }
  if (!calibrated.allFinite()) throw InputError("calibrated model has non-finite vertices");
  if (start_alpha && (start_alpha->size() != model.NumParams() || !start_alpha->allFinite())) {
    throw InputError("fit: start alpha has " + std::to_string(start_alpha->size()) +
                     " values for the " + std::to_string(model.NumParams()) + " parameters of " +
                     model.Name() + " or is not finite");
  }
  const auto start = std::chrono::steady_clock::now();
  const int64_t calls_before = model.EvaluationCount();

  FitProblem problem;
  problem.model = &model;
  problem.target = calibrated;
  problem.estimate_pose = options.estimate_pose;
  problem.estimate_scale = options.estimate_scale;
  const auto& params = model.Params();
  for (int k = 0; k < model.NumParams(); ++k) {
    if (params[k].fitted) problem.free_params.push_back(k);
  }
  problem.start_alpha = model.NeutralAlpha().cwiseMax(0.0).cwiseMin(1.0);
  problem.start_vertices = model.Evaluate(problem.start_alpha);
  problem.diagonal = BoundingBoxSize(problem.start_vertices).norm();
  if (!(problem.diagonal > 0.0)) problem.diagonal = 1.0;

  // Linearisation at the start and how far each parameter moves each vertex.
  Eigen::SparseMatrix<double> movement;
  const int nv = model.NumVertices();
  if (model.HasJacobian()) {
    // Piecewise-linear models: also look at the pieces at the ends of the range.
    Eigen::VectorXd lo = problem.start_alpha, hi = problem.start_alpha;
    for (int k : problem.free_params) {
      lo[k] = 0.0;
      hi[k] = 1.0;
    }
    const Eigen::SparseMatrix<double> j0 = model.Jacobian(problem.start_alpha);
    // (swap / emplace: Eigen 3.4 sparse matrices copy on "move".)
    RowJacobian free_j0 = FreeColumns(j0, problem.free_params);
    problem.start_jacobian.swap(free_j0);
    std::vector<RowJacobian> others;
    others.reserve(2);
    for (const Eigen::VectorXd* a : {&lo, &hi}) {
      const Eigen::SparseMatrix<double> j = model.Jacobian(*a);
      if (SameSparse(j, j0)) continue;
      RowJacobian free_j = FreeColumns(j, problem.free_params);
      others.emplace_back();
      others.back().swap(free_j);
    }
    problem.jacobian_constant = others.empty();
    std::vector<const RowJacobian*> all{&problem.start_jacobian};
    for (const auto& j : others) all.push_back(&j);
    movement = VertexMovement(all, nv);
  } else {
    LogVerbose("fit: linearising black-box model from " +
               std::to_string(problem.free_params.size() + 1) + " probes");
    problem.start_dense_jacobian =
        ForwardDifferenceJacobian(model, problem.start_alpha, problem.start_vertices,
                                  problem.free_params, options.blackbox_probe_step);
    const RowJacobian j = problem.start_dense_jacobian.sparseView(1.0, 0.0);
    movement = VertexMovement({&j}, nv);
  }
  FitResult result;
  result.weights = ComputeVertexWeights(model, movement, problem.diagonal, options,
                                        &problem.start_vertices, landmark_confidence);
  problem.omega = result.weights.omega;
  if (!(problem.omega.sum() > 0.0)) {
    throw InputError("model " + model.Name() +
                     ": every vertex has zero fit weight (no importance or no parameter "
                     "moves any vertex); nothing to fit");
  }
  // The tangential metric of the second pass below, like phi above, is built
  // at the neutral alpha; a start_alpha moves only the solver's starting point.
  const TangentialMetric metric = MakeTangentialMetric(
      model, problem.start_vertices, options.tangential_weight, options.tangential_radius);
  if (start_alpha) {
    for (int k : problem.free_params) {
      problem.start_alpha[k] = std::clamp((*start_alpha)[k], 0.0, 1.0);
    }
    problem.start_vertices = model.Evaluate(problem.start_alpha);
    if (model.HasJacobian()) {
      RowJacobian j = FreeColumns(model.Jacobian(problem.start_alpha), problem.free_params);
      problem.start_jacobian.swap(j);
    } else {
      problem.start_dense_jacobian =
          ForwardDifferenceJacobian(model, problem.start_alpha, problem.start_vertices,
                                    problem.free_params, options.blackbox_probe_step);
    }
  }
  if (options.estimate_pose) {
    problem.start_pose =
        WeightedUmeyama(calibrated, problem.start_vertices, problem.omega, options.estimate_scale);
  }

  auto solve = [&](const FitProblem& p) {
    if (options.solver == "gd") return SolveGradientDescent(p, options);
    if (p.model->HasJacobian()) return SolveIrls(p, options, options.solver == "ceres");
    return SolveBlackBox(p, options, options.solver == "ceres");
  };
  // Initialised from the solver's prvalue (no copy of its Jacobian).
  SolverResult solved = solve(problem);

  // Second pass in the tangential metric, from the Euclidean optimum with
  // its pose held: the pose needs the tangential components (they fix
  // rotation and scale), alpha is better off without the untrusted ones.
  if (!metric.IsIdentity()) {
    const MetricModel seen(model, metric);
    FitProblem second;
    second.model = &seen;
    second.target = metric.Apply(solved.pose.Apply(calibrated));
    second.omega = problem.omega;
    second.free_params = problem.free_params;
    second.start_alpha = solved.alpha;
    second.start_vertices = metric.Apply(solved.vertices);
    second.diagonal = problem.diagonal;
    second.jacobian_constant = problem.jacobian_constant;
    const Eigen::SparseMatrix<double> euclidean_jacobian = solved.jacobian;
    if (model.HasJacobian()) {
      second.start_jacobian = metric.Apply(euclidean_jacobian);
    } else {
      second.start_dense_jacobian = metric.Apply(Eigen::MatrixXd(euclidean_jacobian));
      second.start_dense_jacobian_probed = false;
    }
    SolverResult refined = solve(second);
    LogVerbose("fit: tangential metric pass: " + std::to_string(refined.iterations) +
               " iterations, loss " + std::to_string(refined.loss));
    refined.pose = solved.pose;
    refined.vertices = model.Evaluate(refined.alpha);
    refined.iterations += solved.iterations;
    refined.jacobian_evaluations += solved.jacobian_evaluations;
    refined.loss_history.insert(refined.loss_history.begin(), solved.loss_history.begin(),
                                solved.loss_history.end());
    // The identifiability analysis works in the Euclidean metric (its pose
    // columns need it): the model's own Jacobian at the final alpha.
    if (model.HasJacobian()) {
      RowJacobian j = FreeColumns(model.Jacobian(refined.alpha), problem.free_params);
      refined.jacobian.swap(j);
      ++refined.jacobian_evaluations;
    } else {
      refined.jacobian.swap(solved.jacobian);
    }
    refined.normal.reset();
    solved = std::move(refined);
  }
  const auto solved_at = std::chrono::steady_clock::now();

  result.alpha = solved.alpha;
  result.pose = solved.pose;
  result.pose_estimated = options.estimate_pose;
  result.fitted = solved.vertices;
  result.target = solved.pose.Apply(calibrated);
  // residuals.ply stays Euclidean; the loss is the one the last pass minimised.
  const double euclidean_loss =
      WeightedLoss(result.fitted, result.target, problem.omega, &result.residuals);
  result.loss = metric.IsIdentity() ? euclidean_loss : solved.loss;
  result.solver = options.solver;
  result.termination = solved.termination;
  result.iterations = solved.iterations;
  result.model_evaluations = model.EvaluationCount() - calls_before;
  result.jacobian_evaluations = solved.jacobian_evaluations;
  result.loss_history = std::move(solved.loss_history);
  result.time_ms = std::chrono::duration<double, std::milli>(solved_at - start).count();

  // The solvers return the Jacobian at their final alpha (for kinked models
  // possibly the one-sided piece chosen there, which is the informative one).
  const RowJacobian& jacobian = solved.jacobian;
  // Analysed with the vertex weights alone: the analysis' noise model (the
  // same noise at every vertex) fits C's vertices, and with the landmark
  // term's weight in it the uncertainties came out 2-5x too large (median
  // |error / uncertainty| 0.16-0.44 on five synthetic sets, 43 of 57 LAD
  // parameters flagged); read as the landmarks' precision instead, 3-11x too
  // small. Without it: median 0.6-2.3.
  const Eigen::VectorXd vertex_omega = problem.omega - result.weights.landmark;
  result.identifiability =
      AnalyseIdentifiability(model, problem.free_params, result.alpha, jacobian, vertex_omega,
                             result.fitted - result.target, result.target, options.estimate_pose,
                             options.estimate_scale, options, solved.normal.get());
  result.identifiability_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - solved_at)
          .count();
  return result;
}

}  // namespace headfit
