// The work of the `landmarks` stage, independent of the pipeline runner:
// 68 landmarks for every photo of an image set by the configured backend,
// written as landmarks.json with one overlay JPEG per photo.
#ifndef HEADFIT_CALIBRATION_LANDMARK_FINDER_H_
#define HEADFIT_CALIBRATION_LANDMARK_FINDER_H_

#include <filesystem>
#include <nlohmann/json.hpp>
#include <vector>

#include "calibration/head_segmentation.h"
#include "calibration/image_set.h"
#include "calibration/landmarks.h"

namespace headfit {

// Writes out_dir/landmarks.json and out_dir/overlays/<stem>.jpg, and with
// silhouette.enabled a head mask out_dir/silhouettes/<stem>.png per photo
// with enough landmarks (its outline drawn on the overlay, its path in the
// image's "silhouette" entry). Files read (annotations, truth.json, the
// photos) are appended to `inputs`. Returns a summary for the manifest.
// Throws InputError when fewer than options.min_images_with_face photos have
// a face, naming those without.
nlohmann::json FindLandmarks(const ImageSet& images, const LandmarksOptions& options,
                             const std::filesystem::path& out_dir,
                             std::vector<std::filesystem::path>* inputs,
                             const HeadSegmentationOptions& silhouette = {});

}  // namespace headfit

#endif  // HEADFIT_CALIBRATION_LANDMARK_FINDER_H_
