#include "calibration/metric_scale.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/aruco.hpp>
#include <opencv2/imgproc.hpp>

#include "calibration/colmap_model.h"
#include "core/error.h"

namespace headfit {
namespace {

std::vector<std::optional<Eigen::Vector3d>> EyesAt(double half_distance) {
  std::vector<std::optional<Eigen::Vector3d>> points(68);
  for (int i = 0; i < 6; ++i) {
    const double dx = (i % 3) - 1.0, dy = i < 3 ? -0.2 : 0.2;
    points[36 + i] = Eigen::Vector3d(-half_distance + dx, dy, 0);
    points[42 + i] = Eigen::Vector3d(half_distance + dx, dy, 0);
  }
  return points;
}

TEST(MetricScaleTest, IpdScalesToTheKnownDistance) {
  ScaleOptions options;
  options.method = "ipd";
  options.ipd_mm = 63;
  const ScaleResult result = EstimateScale(options, false, EyesAt(1.5));
  EXPECT_NEAR(result.scale, 21.0, 1e-12);
  EXPECT_TRUE(result.metric);
  EXPECT_EQ(result.ToJson()["units"], "mm");
}

TEST(MetricScaleTest, IpdNeedsBothEyes) {
  ScaleOptions options;
  options.method = "ipd";
  auto points = EyesAt(1);
  for (int i = 42; i < 46; ++i) points[i].reset();
  EXPECT_THROW(EstimateScale(options, false, points), InputError);
}

TEST(MetricScaleTest, AutoRigFreeAndMarker) {
  ScaleOptions options;
  EXPECT_EQ(EstimateScale(options, true, {}).method, "rig");
  EXPECT_TRUE(EstimateScale(options, true, {}).metric);
  EXPECT_EQ(EstimateScale(options, false, {}).method, "free");
  EXPECT_FALSE(EstimateScale(options, false, {}).metric);
  options.method = "rig";
  EXPECT_THROW(EstimateScale(options, false, {}), InputError);
  options.method = "tape";
  EXPECT_THROW(options.Check(), InputError);
}

TEST(MetricScaleTest, ScalingKeepsProjectionsAndScalesCentres) {
  const Eigen::Matrix3d r = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const Eigen::Matrix4d m = MakeTransform(r, Eigen::Vector3d(1, 2, 10));
  const double s = 4.0;
  const Eigen::Matrix4d scaled = ScaleCameraFromWorld(m, s);
  const Eigen::Vector3d point(0.5, -0.3, 1.0);
  const Eigen::Vector3d a = (m * point.homogeneous()).head<3>();
  const Eigen::Vector3d b = (scaled * (s * point).homogeneous()).head<3>();
  EXPECT_NEAR((a.head<2>() / a.z() - b.head<2>() / b.z()).norm(), 0, 1e-12);
  EXPECT_NEAR(
      (RigidInverse(scaled).topRightCorner<3, 1>() - s * RigidInverse(m).topRightCorner<3, 1>())
          .norm(),
      0, 1e-12);
}

Eigen::Matrix4d LookAtOrigin(const Eigen::Vector3d& centre) {
  const Eigen::Vector3d z = (-centre).normalized();
  const Eigen::Vector3d x = Eigen::Vector3d(0, 1, 0).cross(z).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d r;
  r << x.transpose(), y.transpose(), z.transpose();
  return MakeTransform(r, -r * centre);
}

TEST(MetricScaleTest, MarkerScaleFromRenderedViews) {
  constexpr double kMarkerMm = 40;     // printed side
  constexpr double kMmPerPixel = 0.2;  // of the canvas below
  constexpr double kSfmUnitsPerMm = 0.01;
  // Canvas 300 px = 60 mm: a 200 px (40 mm) marker inside a white margin.
  cv::Mat canvas(300, 300, CV_8UC1, cv::Scalar(255));
  cv::Mat marker;
  cv::aruco::drawMarker(cv::aruco::getPredefinedDictionary(cv::aruco::DICT_4X4_50), 7, 200, marker);
  marker.copyTo(canvas(cv::Rect(50, 50, 200, 200)));
  // Canvas pixel (u, v) -> world (x, y, 0) in mm, centred on the origin.
  Eigen::Matrix3d world_from_canvas;
  world_from_canvas << kMmPerPixel, 0, -150 * kMmPerPixel, 0, kMmPerPixel, -150 * kMmPerPixel, 0, 0,
      1;
  CameraIntrinsics k;
  k.width = 640;
  k.height = 480;
  k.fx = k.fy = 900;
  k.cx = 319.5;
  k.cy = 239.5;
  Eigen::Matrix3d kk;
  kk << k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1;
  std::vector<TriangulationView> views;
  std::vector<MarkerObservation> observations;
  int view = 0;
  for (double degrees : {-30.0, -10.0, 10.0, 30.0}) {
    const double a = degrees * 3.14159265358979 / 180;
    const Eigen::Matrix4d camera_from_world =
        LookAtOrigin(Eigen::Vector3d(300 * std::sin(a), 30, -300 * std::cos(a)));
    Eigen::Matrix3d plane;  // the z = 0 plane: columns r1, r2, t
    plane << camera_from_world.block<3, 2>(0, 0), camera_from_world.block<3, 1>(0, 3);
    const Eigen::Matrix3d h = kk * plane * world_from_canvas;
    cv::Mat hv(3, 3, CV_64F);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) hv.at<double>(r, c) = h(r, c);
    cv::Mat image;
    cv::warpPerspective(canvas, image, hv, cv::Size(k.width, k.height), cv::INTER_LINEAR,
                        cv::BORDER_CONSTANT, cv::Scalar(128));
    const auto found = DetectArucoMarkers(image, view, "DICT_4X4_50");
    ASSERT_EQ(found.size(), 1u) << "view " << view;
    EXPECT_EQ(found[0].marker_id, 7);
    observations.insert(observations.end(), found.begin(), found.end());
    // The reconstruction is in SfM units: 0.01 per mm.
    views.push_back({k, ScaleCameraFromWorld(camera_from_world, kSfmUnitsPerMm)});
    ++view;
  }
  ScaleOptions options;
  options.method = "marker";
  options.marker_size_mm = kMarkerMm;
  const ScaleResult result = MarkerScale(options, views, observations, TriangulationOptions{});
  EXPECT_TRUE(result.metric);
  // Sub-pixel corners at ~300 mm: better than 0.5 %.
  EXPECT_NEAR(result.scale, 1 / kSfmUnitsPerMm, 0.005 / kSfmUnitsPerMm);
  // One view only: no marker can be triangulated.
  EXPECT_THROW(MarkerScale(options, views, {observations[0]}, TriangulationOptions{}), InputError);
  EXPECT_THROW(DetectArucoMarkers(canvas, 0, "DICT_9X9_1"), InputError);
}

}  // namespace
}  // namespace headfit
