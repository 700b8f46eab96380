#include "calibration/face_mask.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>

namespace headfit {
namespace {

// A square "face" of landmarks from (100,100) to (200,200).
ImageLandmarks SquareFace() {
  ImageLandmarks landmarks;
  for (int i = 0; i < kNumLandmarks; ++i) {
    const double t = i / static_cast<double>(kNumLandmarks);
    const int side = i % 4;
    Eigen::Vector2d p = side == 0   ? Eigen::Vector2d(100 + 100 * t, 100)
                        : side == 1 ? Eigen::Vector2d(200, 100 + 100 * t)
                        : side == 2 ? Eigen::Vector2d(200 - 100 * t, 200)
                                    : Eigen::Vector2d(100, 200 - 100 * t);
    landmarks.points[i] = Landmark2d{p, 1.0};
  }
  return landmarks;
}

TEST(FaceMaskTest, HullIsFilledAndDilatedProportionally) {
  const ImageLandmarks face = SquareFace();
  const cv::Mat hull = FaceMask(face, 400, 300, 0.0);
  ASSERT_EQ(hull.rows, 300);
  ASSERT_EQ(hull.cols, 400);
  EXPECT_EQ(hull.at<uchar>(150, 150), 255);
  EXPECT_EQ(hull.at<uchar>(150, 90), 0);
  // Area of the 100x100 hull, within the rasterisation of its border.
  EXPECT_NEAR(cv::countNonZero(hull), 101 * 101, 300);

  // Dilation 0.2 of a hull of size 100 grows it by 20 px on every side.
  const cv::Mat dilated = FaceMask(face, 400, 300, 0.2);
  EXPECT_EQ(dilated.at<uchar>(150, 82), 255);
  EXPECT_EQ(dilated.at<uchar>(150, 78), 0);
  EXPECT_EQ(dilated.at<uchar>(218, 150), 255);
  EXPECT_EQ(dilated.at<uchar>(222, 150), 0);
}

TEST(FaceMaskTest, MissingPointsAreIgnoredAndTooFewGiveEmptyMask) {
  ImageLandmarks face = SquareFace();
  face.points[0].reset();
  EXPECT_GT(cv::countNonZero(FaceMask(face, 400, 300, 0.1)), 0);
  ImageLandmarks two;
  two.points[0] = Landmark2d{{10, 10}, 1};
  two.points[1] = Landmark2d{{20, 20}, 1};
  EXPECT_EQ(cv::countNonZero(FaceMask(two, 50, 50, 0.5)), 0);
}

TEST(FaceMaskTest, ClipsAtTheImageBorder) {
  ImageLandmarks face = SquareFace();
  // Radius 100 reaches past the left and top borders; the elliptical kernel
  // rounds the corners (0,0 is 141 px from the hull corner).
  const cv::Mat mask = FaceMask(face, 220, 220, 1.0);
  EXPECT_EQ(mask.at<uchar>(150, 2), 255);
  EXPECT_EQ(mask.at<uchar>(2, 150), 255);
  EXPECT_EQ(mask.at<uchar>(219, 219), 255);
  EXPECT_EQ(mask.at<uchar>(0, 0), 0);
}

// The grown hull is the hull dilated by a disc: it matches OpenCV's
// morphological dilation with an elliptical kernel up to the rasterisation of
// the outline, for an irregular hull and a large radius.
TEST(FaceMaskTest, GrownHullMatchesMorphologicalDilation) {
  ImageLandmarks face;
  const double xs[] = {300, 420, 470, 440, 330, 260, 250};
  const double ys[] = {200, 190, 300, 420, 450, 380, 260};
  for (int i = 0; i < 7; ++i) face.points[i] = Landmark2d{{xs[i], ys[i]}, 1.0};
  const double dilation = 0.6;
  const cv::Mat mask = FaceMask(face, 1024, 768, dilation);

  std::vector<cv::Point> hull;
  std::vector<cv::Point> corners;
  for (int i = 0; i < 7; ++i)
    corners.emplace_back(static_cast<int>(xs[i]), static_cast<int>(ys[i]));
  cv::convexHull(corners, hull);
  cv::Mat reference = cv::Mat::zeros(768, 1024, CV_8UC1);
  cv::fillConvexPoly(reference, hull, cv::Scalar(255));
  const int radius = static_cast<int>(std::lround(dilation * std::sqrt(cv::contourArea(hull))));
  cv::dilate(
      reference, reference,
      cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * radius + 1, 2 * radius + 1)));

  cv::Mat differ;
  cv::compare(mask, reference, differ, cv::CMP_NE);
  const int inside = cv::countNonZero(reference);
  ASSERT_GT(inside, 150000);  // radius ~ 140 px
  std::vector<std::vector<cv::Point>> outline;
  cv::findContours(reference.clone(), outline, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  ASSERT_EQ(outline.size(), 1u);
  // At most about one pixel wide band along the outline.
  EXPECT_LE(cv::countNonZero(differ), static_cast<int>(outline[0].size()));
  EXPECT_LE(std::abs(cv::countNonZero(mask) - inside), static_cast<int>(outline[0].size()) / 2);
}

}  // namespace
}  // namespace headfit
