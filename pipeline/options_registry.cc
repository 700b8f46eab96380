// Every option of every stage, in the order configs/default.yaml lists them.
#include "calibration/calibrate.h"
#include "calibration/head_segmentation.h"
#include "calibration/landmarks.h"
#include "calibration/reconstruction.h"
#include "fitting/fit_options.h"
#include "models/model.h"
#include "pipeline/refinement.h"
#include "pipeline/stage.h"
#include "pipeline/uncertainty.h"
#include "render/appearance.h"

namespace headfit {

std::vector<const OptionList*> AllOptionSchemas() {
  return {&ModelOptions::Schema(),       &IngestOptionSchema(),
          &LandmarksOptions::Schema(),   &HeadSegmentationOptions::Schema(),
          &ReconstructOptions::Schema(), &CalibrateOptions::Schema(),
          &FitOptions::Schema(),         &RefineOptions::Schema(),
          &UncertaintyOptions::Schema(), &ReportOptionSchema(),
          &AppearanceOptions::Schema()};
}

std::string DefaultOptionsYaml() {
  const std::map<std::string, std::string> sections = {
      {"model", "The parametric head model (models/)."},
      {"ingest", "Reading and checking the photos (pipeline/stage_ingest.cc)."},
      {"landmarks", "68 iBUG landmarks and a head mask per photo (calibration/landmarks.h)."},
      {"reconstruct",
       "COLMAP cameras and points, the landmarks guided by the geometry and triangulated, and "
       "the metric scale (calibration/reconstruction.h)."},
      {"calibrate",
       "O deformed onto the photos' points, landmarks and silhouettes: the calibrated model C "
       "(calibration/calibrate.h)."},
      {"fit",
       "The parameters alpha minimising sum_i nu_i phi_i |C_i - T_i(alpha)|, and the "
       "refinement that repeats calibrate from T(alpha) (fitting/fit_options.h)."},
      {"report", "The HTML report (pipeline/stage_report.cc)."},
      {"synth", "`headfit synth`'s skin; its other settings are flags (render/appearance.h)."},
  };
  return WriteOptionsYaml(
      AllOptionSchemas(), sections,
      "headfit's default configuration: every option of every stage with its default and its "
      "valid values. A file given with --config overrides these, --set stage.key=value "
      "overrides both; unknown keys and wrong types are errors. Written by `headfit options "
      "--yaml` from the options' declarations (XxxOptions::Schema()); edit those, not this "
      "file.");
}

}  // namespace headfit
