// Face masks for COLMAP (ImageReader.mask_path): features are kept only where
// the mask is non-zero, so that SfM matches the head and not the background.
#ifndef HEADFIT_CALIBRATION_FACE_MASK_H_
#define HEADFIT_CALIBRATION_FACE_MASK_H_

#include <opencv2/core.hpp>

#include "calibration/landmarks.h"

namespace headfit {

// An 8-bit mask (255 inside) of the convex hull of the found landmarks,
// dilated by `dilation` times the hull's size (the square root of its area)
// so that forehead, ears and hair near the face are kept. Returns an all-zero
// mask when fewer than 3 points are found.
cv::Mat FaceMask(const ImageLandmarks& landmarks, int width, int height, double dilation);

}  // namespace headfit

#endif  // HEADFIT_CALIBRATION_FACE_MASK_H_
