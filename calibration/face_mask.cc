#include "calibration/face_mask.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <vector>

namespace headfit {
namespace {

// Outline samples of a disc of `radius` pixels: enough that the polygon
// departs from the circle by at most a quarter pixel.
std::vector<cv::Point2d> DiscOutline(double radius) {
  const double max_step = 2.0 * std::sqrt(2.0 * 0.25 / radius);
  const int n = std::max(16, static_cast<int>(std::ceil(2.0 * M_PI / max_step)));
  std::vector<cv::Point2d> outline;
  outline.reserve(n);
  for (int k = 0; k < n; ++k) {
    const double angle = 2.0 * M_PI * k / n;
    outline.emplace_back(radius * std::cos(angle), radius * std::sin(angle));
  }
  return outline;
}

}  // namespace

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
  const double radius = dilation * std::sqrt(std::max(area, 0.0));
  // The hull grown by a disc (its Minkowski sum) is convex: the hull of every
  // hull vertex plus every disc outline point. One polygon fill instead of a
  // morphological dilation whose cost grows with the kernel's area (a 360 px
  // disc took 0.4 s per 1024x768 photo).
  std::vector<cv::Point2f> grown;
  if (radius >= 0.5) {
    const std::vector<cv::Point2d> disc = DiscOutline(radius);
    grown.reserve(hull.size() * disc.size());
    for (const auto& h : hull) {
      for (const auto& d : disc) grown.emplace_back(h.x + d.x, h.y + d.y);
    }
    cv::convexHull(std::vector<cv::Point2f>(grown), grown);
  } else {
    grown = hull;
  }
  // fillConvexPoly with fractional bits: vertices keep sub-pixel positions.
  constexpr int kShift = 4;
  std::vector<cv::Point> polygon;
  polygon.reserve(grown.size());
  for (const auto& p : grown) {
    polygon.emplace_back(static_cast<int>(std::lround(p.x * (1 << kShift))),
                         static_cast<int>(std::lround(p.y * (1 << kShift))));
  }
  cv::fillConvexPoly(mask, polygon, cv::Scalar(255), cv::LINE_8, kShift);
  return mask;
}

}  // namespace headfit
