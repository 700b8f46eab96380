#include "calibration/face_mask.h"

#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>

namespace headfit {

cv::Mat FaceMask(const ImageLandmarks& landmarks, int width, int height, double dilation) {
  cv::Mat mask = cv::Mat::zeros(height, width, CV_8UC1);
  std::vector<cv::Point2f> points;
  for (const auto& point : landmarks.points) {
    if (point) points.emplace_back(point->xy.x(), point->xy.y());
  }
  if (points.size() < 3) return mask;
  std::vector<cv::Point2f> hull;
  cv::convexHull(points, hull);
  const double area = cv::contourArea(hull);
  std::vector<cv::Point> polygon;
  for (const auto& p : hull) polygon.emplace_back(std::lround(p.x), std::lround(p.y));
  cv::fillConvexPoly(mask, polygon, cv::Scalar(255), cv::LINE_8);
  const int radius = static_cast<int>(std::lround(dilation * std::sqrt(std::max(area, 0.0))));
  if (radius > 0) {
    const cv::Mat kernel =
        cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * radius + 1, 2 * radius + 1));
    cv::dilate(mask, mask, kernel);
  }
  return mask;
}

}  // namespace headfit
