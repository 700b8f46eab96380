#include "fitting/correspondence.h"

#include "core/error.h"

namespace headfit {

Correspondence ParseCorrespondence(const std::string& name, const std::string& flag) {
  if (name == "dense") return Correspondence::kDense;
  if (name == "model-free") return Correspondence::kModelFree;
  throw InputError(flag + " '" + name + "': unknown correspondence (dense, model-free)");
}

std::string CorrespondenceName(Correspondence mode) {
  return mode == Correspondence::kDense ? "dense" : "model-free";
}

std::string CorrespondenceDefaultsYaml(Correspondence mode) {
  if (mode == Correspondence::kModelFree) return "";
  // The pose stays estimated: a dense C from another tool or a scanner is in
  // its own frame, and a fit without the pose fails outright there, while
  // with it a C already in the model's frame loses little.
  return "fit:\n"
         "  landmark_share: 0.0\n"
         "  tangential_weight: 1.0\n";
}

void CheckOptionsForCorrespondence(const FitOptions& options, Correspondence mode) {
  if (mode != Correspondence::kDense) return;
  CheckOption(options.landmark_share == 0.0, "fit.landmark_share",
              "must be 0 with --correspondence dense: the landmark term would weigh C's own "
              "landmark vertices, which in a dense C are as noisy as the others (use "
              "--correspondence model-free for a C from photos)");
}

}  // namespace headfit
