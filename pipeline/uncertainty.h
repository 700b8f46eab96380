// Each fitted parameter's uncertainty by resampling the whole method: the
// photo data are moved as they would be if the head were the model at
// another alpha_b near the fitted one (SfM points, 3D and 2D landmarks and
// silhouettes displaced by T(alpha_b) - T(alpha_hat), their noise and their
// gaps kept), and calibrate, the fit and its refinement run again on them.
// The spread of alpha_fitted_b - alpha_b is what the method gets wrong for a
// face like this one seen by these photos: the regions no datum reaches
// (ears seen edge-on), relief finer than calibrate's membrane (chin clefts,
// nostrils) and the refinement all show in it, which the residual-based
// figure of identifiability.h cannot see (what C gets wrong inside the
// model's span leaves no residual). Inputs are values; the fit stage writes
// fit/uncertainty.json (UncertaintyJson).
#ifndef HEADFIT_PIPELINE_UNCERTAINTY_H_
#define HEADFIT_PIPELINE_UNCERTAINTY_H_

#include <Eigen/Core>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "calibration/calibrate.h"
#include "core/mesh_query.h"
#include "core/options.h"
#include "fitting/fit.h"
#include "pipeline/refinement.h"

namespace headfit {

struct UncertaintyOptions {
  // Resampled faces per fit; 0 = the residual-based figure alone (a C
  // without photo data gets no more either way).
  int samples = 6;
  // Each alpha_b = alpha_hat + spread * N(0, 1) per fitted parameter,
  // clamped to [0, 1]: how far from the fit a face "like this one" may lie
  // (the synthetic faces' truths spread 0.17 about their mean). A parameter
  // the photos do not see then comes out about this uncertain; far steps
  // would make calibrate's task harder than the photos' own was.
  double spread = 0.15;
  // A resampled face whose median parameter error is above this (and 5x the
  // faces' typical median) is a gross failure, counted apart: it would make
  // every parameter look as uncertain as the worst.
  double gross_failure_median = 0.05;
  // The draws' seed: the same photos give the same uncertainties.
  int seed = 1;

  static const OptionSchema<UncertaintyOptions>& Schema();  // section "fit"
  void Check() const;
  static UncertaintyOptions FromConfig(const Config& config);
};

// Calibrate's input as the photos would give it if the head were `sample`
// instead of `fitted` (both world frame, O's topology `faces`): every point
// near the head moved by the displacement of its closest point on `fitted`,
// every 3D landmark by its bound point's, every 2D landmark by its bound
// point's projection, and each silhouette changed where the two heads'
// projections differ. Everything else of `observed` (cameras, the noise,
// which data exist) is kept.
CalibrationInput ResynthesizedInput(const CalibrationInput& observed, const Vertices& fitted,
                                    const Vertices& sample, const Faces& faces);

// The same for many `sample`s of one `fitted` head: where each datum sits
// on it (closest surface points, its projected outlines) is found once.
// `observed` and `faces` are held by reference and must outlive it.
class DataOnHead {
 public:
  DataOnHead(const CalibrationInput& observed, const Vertices& fitted, const Faces& faces);
  CalibrationInput MovedTo(const Vertices& sample) const;

 private:
  const CalibrationInput& observed_;
  const Vertices fitted_;
  const Faces& faces_;
  std::vector<std::optional<SurfacePoint>> point_anchors_;  // nullopt: background
  std::vector<std::vector<uint8_t>> fitted_coverage_;       // per view; empty: no mask
};

struct ResampledFace {
  Eigen::VectorXd alpha_true;    // alpha_b
  Eigen::VectorXd alpha_fitted;  // the method's answer on the moved data
  double seconds = 0;
  // Calibrate or the fit threw, or the answer was a gross failure.
  std::optional<std::string> failure;
};

struct ResampledUncertainty {
  std::optional<std::string> skipped;
  std::vector<ResampledFace> faces;
  // Per parameter (all K): RMS of alpha_fitted_b - alpha_b over the faces
  // that finished and are no gross failure, times the factor below; 0 for
  // unfitted parameters.
  Eigen::VectorXd resampled;
  // t_{B, 0.975} / 2 for B faces used: with it 2 x the figure is a 95 %
  // prediction interval for one more face's error, not only B's RMS.
  double small_sample_factor = 0;
  int gross_failures = 0;
  // Per parameter: how much of a change of it the method's answer follows,
  // the slope of alpha_fitted_b - alpha_hat on alpha_b - alpha_hat (1 = all;
  // LAD's ears and nostrils 0.4-0.7: calibrate's C follows only part of
  // their relief). NaN where no face moved it.
  Eigen::VectorXd response;
};

// `calibrated_world`: calibrate's C placed on the photo data (alignment.json's
// world_from_model), onto which T(alpha_hat) is placed by a similarity;
// `refine` nullptr when the fit ran no refinement rounds (the faces then run
// none either).
ResampledUncertainty ResampleUncertainty(const HeadModel& model, const CalibrationInput& input,
                                         const Vertices& calibrated_world,
                                         const CalibrateOptions& calibrate_options,
                                         const FitOptions& fit_options,
                                         const LandmarkConfidence* confidence,
                                         const RefineOptions* refine, const FitResult& result,
                                         const UncertaintyOptions& options);

// fit/uncertainty.json (format headfit-uncertainty/1).
nlohmann::json UncertaintyJson(const ResampledUncertainty& uncertainty, const HeadModel& model,
                               const UncertaintyOptions& options);

}  // namespace headfit

#endif  // HEADFIT_PIPELINE_UNCERTAINTY_H_
