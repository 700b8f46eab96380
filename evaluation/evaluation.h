// `headfit eval`: how far a workspace's results are from the synthetic
// ground truth written by `headfit synth`.
//
// eval.json: param_mae, param_max_err (normalised parameters, fitted ones
// only), param_errors {name: |a_hat - a*|}, param_mae_identifiable (over
// the parameters fit/params.json calls identifiable; the others are listed
// in params_not_identifiable), fitted_rmse / calibrated_rmse
// (model units, T(a_hat) = fit/fitted.obj and C = calibrate/calibrated.obj
// against truth.obj in the model frame), *_rmse_rel (divided by the head
// height = extent of truth.obj along Frame().up), per-region errors
// (face / side / back: rmse, rmse_rel, points; fitted_rmse_rel_face and
// calibrated_rmse_rel_face repeat the face's rmse_rel), calibrated_posed_*
// (the same for C placed in the model frame by the fit's fit/pose.json, when
// there is one: it separates C's shape error from the frame calibrate's
// Procrustes fit to O gives it), *_aligned_rmse_rel_face (the face after
// the similarity that best maps it onto the truth's: the shape alone; split
// into *_aligned_across_* along the truth's normals and *_aligned_along_*
// over its surface), and "missing": messages for absent stage outputs, whose
// figures are null rather than guessed.
#ifndef HEADFIT_EVALUATION_EVALUATION_H_
#define HEADFIT_EVALUATION_EVALUATION_H_

#include <filesystem>
#include <vector>

#include "core/file_util.h"
#include "core/mesh.h"
#include "models/model.h"

namespace headfit {

// Per-point distances from `query` to the truth: by vertex index when the
// topologies match (the model's own meshes), else to the nearest point of
// the truth surface. `method` receives "per-vertex" or "point-to-surface".
std::vector<double> DistancesToTruth(const Mesh& query, const Mesh& truth,
                                     std::string* method = nullptr);

// Evaluates WORK_DIR against truth.json using `model` (the model named in
// the truth file). Does not write anything.
Json EvaluateAgainstTruth(const std::filesystem::path& work_dir,
                          const std::filesystem::path& truth_json, const HeadModel& model);

// The truth mesh of truth.json (its "mesh", truth.obj by default, beside the
// file); `truth` is that file's contents.
Mesh ReadTruthMesh(const std::filesystem::path& truth_json, const Json& truth);

// The figures EvaluateAgainstTruth gives C, for another mesh (e.g. an
// oracle calibration), added to `result` under `prefix` (prefix + "_rmse",
// "_rmse_rel_face", "_aligned_rmse_rel_face", ..., result["regions"][prefix]).
void EvaluateMeshAgainstTruth(const Mesh& mesh, const std::string& prefix, const Mesh& truth,
                              const HeadModel& model, Json* result);

// The model named in truth.json: its "model" path as given, else
// "model_from_truth_dir" or "model" relative to the truth file's folder. Throws
// InputError if neither exists.
std::filesystem::path ResolveTruthModel(const std::filesystem::path& truth_json);

}  // namespace headfit

#endif  // HEADFIT_EVALUATION_EVALUATION_H_
