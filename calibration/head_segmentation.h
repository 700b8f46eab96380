// Per-photo head segmentation for the silhouette term of the calibrate stage:
// a binary mask of the head (255) against the background (0), seeded by the
// photo's 68 landmarks and cut by OpenCV's GrabCut.
//
// Why GrabCut seeded by landmarks: the landmarks say where the face is and
// how large, so the seeds need no user input; the colour models (one GMM for
// the head, one for the background) adapt to skin, hair and backdrop of each
// photo; and the graph cut follows colour edges, which is what an outline is.
//
// Cost: GrabCut is run on a downscaled crop around the head, then once more
// at full resolution only to place the outline inside a narrow band around
// the upsampled low-resolution outline, with the low-resolution colour models
// frozen (GC_EVAL_FREEZE_MODEL), which keeps the outline accurate to about a
// pixel at a fraction of a full-resolution GrabCut's time.
#ifndef HEADFIT_CALIBRATION_HEAD_SEGMENTATION_H_
#define HEADFIT_CALIBRATION_HEAD_SEGMENTATION_H_

#include <opencv2/core.hpp>

#include "calibration/landmarks.h"
#include "core/options.h"

namespace headfit {

class Config;

inline constexpr int kMinSegmentationLandmarks = 10;

// Config keys landmarks.silhouette* (the `landmarks` stage writes the masks).
struct HeadSegmentationOptions {
  // landmarks.silhouette: write a head mask per photo.
  bool enabled = true;
  // landmarks.silhouette_working_side_px: the crop around the head is scaled
  // down until its shorter side has this many pixels for the first GrabCut.
  int working_side_px = 120;
  // landmarks.silhouette_iterations: GrabCut iterations at that size.
  int iterations = 2;
  // landmarks.silhouette_band_px: half width of the full-resolution band
  // (pixels) in which the outline is placed, beyond one working pixel.
  int band_px = 3;

  static const OptionSchema<HeadSegmentationOptions>& Schema();  // section "landmarks"
  void Check() const;  // InputError naming the config key
  static HeadSegmentationOptions FromConfig(const Config& config);
};

// CV_8U mask of `bgr`'s size (255 = head, 0 = background): the one connected
// region around the face, without holes. An empty Mat (no mask rather than a
// bad one) when fewer than kMinSegmentationLandmarks landmarks were found, or
// when the cut runs along the seed regions instead of an outline (backdrop
// like the head, landmarks off the head, head cut off by the photo's border
// above the chin). Below the chin the mask may include neck and shoulders
// up to the seed region's edge: only the outline above the chin is the head's. `bgr` is CV_8UC3
// (grey and BGRA photos are converted).
cv::Mat SegmentHead(const cv::Mat& bgr, const ImageLandmarks& landmarks,
                    const HeadSegmentationOptions& options);

// Draws the outline of `mask` (from SegmentHead) onto `image` as a thin line.
void DrawMaskOutline(cv::Mat& image, const cv::Mat& mask, const cv::Scalar& colour,
                     int thickness = 1);

}  // namespace headfit

#endif  // HEADFIT_CALIBRATION_HEAD_SEGMENTATION_H_
