// The `reconstruct` stage: COLMAP cameras and points, 3D landmarks, metric
// scale (calibration/).
#include "calibration/image_set.h"
#include "calibration/landmarks.h"
#include "calibration/reconstruction.h"
#include "pipeline/stage.h"

namespace headfit {

void RunReconstructStage(StageContext& context) {
  const ReconstructOptions options = ReconstructOptions::FromConfig(*context.config);
  const ImageSet images = ReadImageSet(context.UpstreamOutput("ingest", "images.json"));
  const auto landmarks = ReadLandmarksFile(context.UpstreamOutput("landmarks", "landmarks.json"));
  CheckPhotosUnchanged(images);
  context.summary = Reconstruct(images, landmarks, options, context.stage_dir);
  CheckPhotosUnchanged(images);  // COLMAP read them meanwhile
}

}  // namespace headfit
