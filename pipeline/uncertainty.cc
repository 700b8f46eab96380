#include "pipeline/uncertainty.h"

#include <algorithm>
#include <chrono>
#include <limits>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>
#include <utility>

#include "core/error.h"
#include "core/interrupt.h"
#include "core/log.h"
#include "core/mesh_query.h"
#include "core/parallel.h"

namespace headfit {
namespace {

using Json = nlohmann::json;

// Which pixels of `view` the mesh covers (every triangle in front of the
// camera filled, through the view's distortion): a silhouette needs no depth.
std::vector<uint8_t> ProjectedCoverage(const CalibrationView& view, const Vertices& world,
                                       const Faces& faces) {
  cv::Mat mask = cv::Mat::zeros(view.height, view.width, CV_8U);
  constexpr int kShift = 4;  // sub-pixel vertices, 1/16 px
  std::vector<Eigen::Vector2d> pixel(static_cast<size_t>(world.rows()));
  std::vector<bool> in_front(static_cast<size_t>(world.rows()));
  for (Eigen::Index i = 0; i < world.rows(); ++i) {
    const Eigen::Vector3d x = world.row(i).transpose();
    in_front[i] = view.ToCamera(x).z() > 0.0;
    if (in_front[i]) pixel[i] = view.Project(x);
  }
  cv::Point corners[3];
  for (Eigen::Index f = 0; f < faces.rows(); ++f) {
    bool visible = true;
    for (int c = 0; c < 3; ++c) {
      const int v = faces(f, c);
      if (!in_front[v]) {
        visible = false;
        break;
      }
      corners[c] = cv::Point(static_cast<int>(std::lround(pixel[v].x() * (1 << kShift))),
                             static_cast<int>(std::lround(pixel[v].y() * (1 << kShift))));
    }
    if (visible) cv::fillConvexPoly(mask, corners, 3, cv::Scalar(255), cv::LINE_8, kShift);
  }
  return std::vector<uint8_t>(mask.begin<uint8_t>(), mask.end<uint8_t>());
}

// t_{dof, 0.975}, the two-sided 95 % quantile of Student's t.
double StudentT975(int dof) {
  static const double kTable[] = {12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306,
                                  2.262,  2.228, 2.201, 2.179, 2.160, 2.145, 2.131, 2.120,
                                  2.110,  2.101, 2.093, 2.086};
  if (dof < 1) return 0.0;
  if (dof <= 20) return kTable[dof - 1];
  return 1.96 + 2.4 / dof;  // within 0.01 of the quantile above 20
}

Eigen::Matrix3Xd Columns(const Vertices& rows) { return rows.transpose(); }

double MedianFittedError(const HeadModel& model, const ResampledFace& face) {
  std::vector<double> errors;
  for (int p = 0; p < model.NumParams(); ++p) {
    if (model.Params()[p].fitted) errors.push_back(std::abs(face.alpha_fitted[p] - face.alpha_true[p]));
  }
  if (errors.empty()) return 0.0;
  std::nth_element(errors.begin(), errors.begin() + errors.size() / 2, errors.end());
  return errors[errors.size() / 2];
}

}  // namespace

const OptionSchema<UncertaintyOptions>& UncertaintyOptions::Schema() {
  using O = UncertaintyOptions;
  static const OptionSchema<O> schema =
      OptionSchema<O>("fit")
          .Number("uncertainty_samples", &O::samples, Range::Closed(0, 100),
                  "Uncertainty by resampling: the photo data are moved as if the head were the "
                  "model at this many other alphas near the fitted one, and calibrate, the fit "
                  "and its refinement run again on each; what they get wrong is each "
                  "parameter's uncertainty (fit/uncertainty.json). 0 = the residual-based "
                  "figure alone, which misses C's errors inside the model's span.")
          .Number("uncertainty_spread", &O::spread, Range::LeftOpen(0, 1),
                  "The resampled alphas: the fitted alpha plus this times N(0, 1) per "
                  "parameter, clamped to [0, 1]: how far from the fit a face 'like this one' "
                  "may lie. A parameter the photos do not see comes out about this uncertain.")
          .Number("uncertainty_gross_failure", &O::gross_failure_median, Range::Above(0),
                  "A resampled face whose median parameter error is above this (and 5x the "
                  "faces' typical one) is a failure of its own, counted apart and left out of "
                  "the parameters' spread.")
          .Number("uncertainty_seed", &O::seed, Range::AtLeast(0),
                  "Seed of the resampled alphas' draws: the same photos give the same "
                  "uncertainties.");
  return schema;
}

void UncertaintyOptions::Check() const { Schema().CheckValues(*this); }

UncertaintyOptions UncertaintyOptions::FromConfig(const Config& config) {
  return ReadOptions<UncertaintyOptions>(config);
}

DataOnHead::DataOnHead(const CalibrationInput& observed, const Vertices& fitted,
                       const Faces& faces)
    : observed_(observed), fitted_(fitted), faces_(faces) {
  const Eigen::Vector3d extent = fitted.colwise().maxCoeff() - fitted.colwise().minCoeff();
  // Points far beyond calibrate's own gate around the head are background:
  // they stay.
  const double gate = 0.5 * extent.maxCoeff();
  const SurfaceQuery surface(fitted, faces);
  point_anchors_.resize(static_cast<size_t>(observed.points.cols()));
  for (Eigen::Index j = 0; j < observed.points.cols(); ++j) {
    const SurfacePoint closest = surface.Closest(observed.points.col(j));
    if (closest.face >= 0 && closest.distance <= gate) point_anchors_[j] = closest;
  }
  fitted_coverage_.resize(observed.views.size());
  for (size_t v = 0; v < observed.views.size(); ++v) {
    const CalibrationView& view = observed.views[v];
    if (view.registered && view.HasSilhouette()) {
      fitted_coverage_[v] = ProjectedCoverage(view, fitted, faces);
    }
  }
}

CalibrationInput DataOnHead::MovedTo(const Vertices& sample) const {
  if (fitted_.rows() != sample.rows()) {
    throw std::invalid_argument("ResynthesizedInput: the two heads differ in vertex count");
  }
  CalibrationInput moved = observed_;
  const Vertices displacement = sample - fitted_;
  for (Eigen::Index j = 0; j < moved.points.cols(); ++j) {
    const std::optional<SurfacePoint>& anchor = point_anchors_[j];
    if (!anchor) continue;
    Eigen::Vector3d shift = Eigen::Vector3d::Zero();
    for (int c = 0; c < 3; ++c) {
      shift += anchor->barycentric[c] * displacement.row(faces_(anchor->face, c)).transpose();
    }
    moved.points.col(j) += shift;
  }

  const LandmarkMap& map = observed_.landmark_map;
  for (const LandmarkBinding& binding : map.bindings) {
    const int l = binding.ibug_index - 1;
    if (l < 0) continue;
    const Eigen::Vector3d from = map.Position(binding, fitted_, faces_);
    const Eigen::Vector3d to = map.Position(binding, sample, faces_);
    if (static_cast<size_t>(l) < moved.landmarks3d.size() && moved.landmarks3d[l]) {
      *moved.landmarks3d[l] += to - from;
    }
    for (CalibrationView& view : moved.views) {
      if (!view.registered || static_cast<size_t>(l) >= view.landmarks.size() ||
          !view.landmarks[l] || view.ToCamera(from).z() <= 0 || view.ToCamera(to).z() <= 0) {
        continue;
      }
      view.landmarks[l]->head<2>() += view.Project(to) - view.Project(from);
    }
  }

  for (size_t v = 0; v < moved.views.size(); ++v) {
    CalibrationView& view = moved.views[v];
    if (!view.registered || !view.HasSilhouette()) continue;
    const std::vector<uint8_t>& was = fitted_coverage_[v];
    const std::vector<uint8_t> now = ProjectedCoverage(view, sample, faces_);
    for (size_t p = 0; p < view.silhouette.size(); ++p) {
      if ((was[p] != 0) != (now[p] != 0)) view.silhouette[p] = now[p];
    }
  }
  return moved;
}

CalibrationInput ResynthesizedInput(const CalibrationInput& observed, const Vertices& fitted,
                                    const Vertices& sample, const Faces& faces) {
  return DataOnHead(observed, fitted, faces).MovedTo(sample);
}

ResampledUncertainty ResampleUncertainty(const HeadModel& model, const CalibrationInput& input,
                                         const Vertices& calibrated_world,
                                         const CalibrateOptions& calibrate_options,
                                         const FitOptions& fit_options,
                                         const LandmarkConfidence* confidence,
                                         const RefineOptions* refine, const FitResult& result,
                                         const UncertaintyOptions& options) {
  options.Check();
  ResampledUncertainty out;
  const int k = model.NumParams();
  out.resampled = Eigen::VectorXd::Zero(k);
  if (options.samples == 0) {
    out.skipped = "fit.uncertainty_samples is 0";
    return out;
  }
  // T(alpha_hat) placed where C lies on the photo data; the samples' heads
  // are placed the same way, so only their shape differs.
  Similarity world_from_fit;
  if (!EstimateSimilarity(Columns(result.fitted), Columns(calibrated_world), Eigen::VectorXd(),
                          0.0, &world_from_fit)) {
    out.skipped = "T(alpha) could not be placed on C";
    return out;
  }
  const Faces& faces = model.GetFaces();
  // Where each datum sits on T(alpha_hat), once for all the faces.
  const DataOnHead data(input, world_from_fit.Apply(result.fitted), faces);
  std::mt19937_64 random(static_cast<uint64_t>(options.seed));
  std::normal_distribution<double> normal(0.0, 1.0);
  const std::optional<CalibrateOptions> refine_calibrate =
      refine ? std::optional<CalibrateOptions>(RefinementCalibrateOptions(calibrate_options, *refine))
             : std::nullopt;
  // Every face's draws first, in order, so that the faces do not depend on
  // how the threads run them.
  std::vector<ResampledFace> faces_to_run(static_cast<size_t>(options.samples));
  for (size_t b = 0; b < faces_to_run.size(); ++b) {
    ResampledFace& face = faces_to_run[b];
    face.alpha_true = result.alpha;
    for (int p = 0; p < k; ++p) {
      // Drawn for every parameter so that the draws do not depend on which
      // are fitted.
      const double step = options.spread * normal(random);
      if (model.Params()[p].fitted) {
        face.alpha_true[p] = std::clamp(result.alpha[p] + step, 0.0, 1.0);
      }
    }
  }
  // The faces are independent calibrate + fit runs: one per core.
  ParallelFor(options.samples, 0, [&](int b) {
    ResampledFace& face = faces_to_run[static_cast<size_t>(b)];
    const auto start = std::chrono::steady_clock::now();
    const ScopedWarningsAsVerbose about_a_copy;
    try {
      const Vertices sample_world = world_from_fit.Apply(model.Evaluate(face.alpha_true));
      const CalibrationInput moved = data.MovedTo(sample_world);
      const CalibrationResult calibrated = Calibrate(moved, calibrate_options);
      // From the neutral alpha, as the fit to the photos' C started: a start
      // at alpha_hat would stop near it whenever the solver's tolerance
      // ends it early, and show a response the method does not have.
      FitResult fit = FitModel(model, calibrated.calibrated.vertices, fit_options, confidence);
      if (refine_calibrate) {
        Refine(model, moved, *refine_calibrate, fit_options, confidence, *refine, &fit);
      }
      face.alpha_fitted = fit.alpha;
    } catch (const std::exception& error) {
      WaitIfInterrupted();  // a black box stopped by Ctrl-C is no failure
      // A moved data set calibrate cannot use says nothing about the error
      // of this one; it is recorded and left out.
      face.failure = error.what();
    }
    face.seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    LogInfo("fit: uncertainty face " + std::to_string(b + 1) + "/" +
            std::to_string(options.samples) + (face.failure ? " failed: " + *face.failure : "") +
            " (" + std::to_string(face.seconds) + " s)");
  });
  int finished = 0;
  for (ResampledFace& face : faces_to_run) {
    finished += !face.failure;
    out.faces.push_back(std::move(face));
  }
  if (finished == 0) {
    out.skipped = "no resampled face finished";
    return out;
  }
  // A face the method gets wrong in most parameters at once (calibrate
  // misplaced or folded) is a failure of its own, not the spread of each
  // parameter: it would make every parameter look as uncertain as the worst.
  std::vector<double> medians(out.faces.size(), 0.0);
  std::vector<double> sorted;
  for (size_t b = 0; b < out.faces.size(); ++b) {
    if (out.faces[b].failure) continue;
    medians[b] = MedianFittedError(model, out.faces[b]);
    sorted.push_back(medians[b]);
  }
  std::sort(sorted.begin(), sorted.end());
  const double typical = sorted[sorted.size() / 2];
  const double gross = std::max(options.gross_failure_median, 5.0 * typical);
  Eigen::VectorXd squared = Eigen::VectorXd::Zero(k);
  int used = 0;
  for (size_t b = 0; b < out.faces.size(); ++b) {
    ResampledFace& face = out.faces[b];
    if (face.failure) continue;
    const double median = medians[b];
    if (median > gross) {
      face.failure = "wrong in most parameters (median error " + std::to_string(median) + ")";
      ++out.gross_failures;
      LogWarning("fit: uncertainty: resampled face " + *face.failure +
                 "; left out of the spread: calibrate may fail on faces like this one");
      continue;
    }
    squared += (face.alpha_fitted - face.alpha_true).cwiseAbs2();
    ++used;
  }
  out.small_sample_factor = StudentT975(used) / 2.0;
  out.resampled = out.small_sample_factor * (squared / used).cwiseSqrt();
  // The response: the least-squares slope of the answer's move on the
  // face's move, per parameter.
  Eigen::VectorXd moved_together = Eigen::VectorXd::Zero(k), moved = Eigen::VectorXd::Zero(k);
  for (const ResampledFace& face : out.faces) {
    if (face.failure) continue;
    const Eigen::VectorXd truth_step = face.alpha_true - result.alpha;
    moved_together += truth_step.cwiseProduct(face.alpha_fitted - result.alpha);
    moved += truth_step.cwiseAbs2();
  }
  out.response = Eigen::VectorXd::Constant(k, std::numeric_limits<double>::quiet_NaN());
  for (int p = 0; p < k; ++p) {
    if (moved[p] > 0.0) out.response[p] = moved_together[p] / moved[p];
  }
  for (int p = 0; p < k; ++p) {
    if (!model.Params()[p].fitted) out.resampled[p] = 0.0;
  }
  return out;
}

Json UncertaintyJson(const ResampledUncertainty& uncertainty, const HeadModel& model,
                     const UncertaintyOptions& options) {
  auto vector = [](const Eigen::VectorXd& v) {
    return std::vector<double>(v.data(), v.data() + v.size());
  };
  std::vector<std::string> names;
  for (const ParamInfo& p : model.Params()) names.push_back(p.name);
  Json response = Json::array();
  for (Eigen::Index p = 0; p < uncertainty.response.size(); ++p) {
    response.push_back(std::isfinite(uncertainty.response[p]) ? Json(uncertainty.response[p])
                                                              : Json());
  }
  Json faces = Json::array();
  for (const ResampledFace& face : uncertainty.faces) {
    Json entry = {{"alpha_true", vector(face.alpha_true)}, {"seconds", face.seconds}};
    if (face.failure) {
      entry["failure"] = *face.failure;
    } else {
      entry["alpha_fitted"] = vector(face.alpha_fitted);
    }
    faces.push_back(std::move(entry));
  }
  return {{"format", "headfit-uncertainty/1"},
          {"description",
           "each face: the photo data moved as if the head were the model at alpha_true, and "
           "the method's answer on them; resampled: RMS of alpha_fitted - alpha_true over the "
           "faces that finished and are not gross failures, times small_sample_factor; response: "
           "slope of alpha_fitted - alpha_hat on alpha_true - alpha_hat (1: the photos see a "
           "change of the parameter whole, 0: not at all)"},
          {"parameter_names", names},
          {"samples", options.samples},
          {"spread", options.spread},
          {"seed", options.seed},
          {"skipped", uncertainty.skipped ? Json(*uncertainty.skipped) : Json()},
          {"small_sample_factor", uncertainty.small_sample_factor},
          {"gross_failures", uncertainty.gross_failures},
          {"resampled", vector(uncertainty.resampled)},
          {"response", response},
          {"faces", faces}};
}

}  // namespace headfit
