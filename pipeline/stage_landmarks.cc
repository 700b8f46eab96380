// The `landmarks` stage: 68 iBUG landmarks and a head mask per photo
// (calibration/).
#include "calibration/head_segmentation.h"
#include "calibration/image_set.h"
#include "calibration/landmark_finder.h"
#include "calibration/landmarks.h"
#include "pipeline/stage.h"

namespace headfit {

void RunLandmarksStage(StageContext& context) {
  const LandmarksOptions options = LandmarksOptions::FromConfig(*context.config);
  const HeadSegmentationOptions silhouette = HeadSegmentationOptions::FromConfig(*context.config);
  const ImageSet images = ReadImageSet(context.UpstreamOutput("ingest", "images.json"));
  CheckPhotosUnchanged(images);
  std::vector<std::filesystem::path> inputs;
  context.summary = FindLandmarks(images, options, context.stage_dir, &inputs, silhouette);
  // The photos themselves are hashed by ingest; annotations are ours.
  for (const auto& path : inputs) context.AddInput(path);
}

}  // namespace headfit
