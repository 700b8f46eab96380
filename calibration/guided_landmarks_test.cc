#include "calibration/guided_landmarks.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/error.h"

namespace headfit {
namespace {

constexpr double kPi = 3.14159265358979323846;

// A face in world millimetres: x to the subject's left, y up, z forward
// (towards a frontal camera); the jaw on an arc from the right ear to the left.
std::vector<std::optional<Eigen::Vector3d>> FaceLandmarks() {
  std::vector<std::optional<Eigen::Vector3d>> face(kNumLandmarks);
  for (int k = 0; k < 17; ++k) {
    const double angle = (k - 8) / 8.0 * 0.5 * kPi;
    face[k] = Eigen::Vector3d(70 * std::sin(angle), -60 - 50 * std::cos(angle),
                              70 * std::cos(angle) - 40);
  }
  face[36] = Eigen::Vector3d(-45, 0, 20);  // iBUG 37, right outer eye corner
  face[45] = Eigen::Vector3d(45, 0, 20);   // iBUG 46
  face[30] = Eigen::Vector3d(0, -50, 55);  // iBUG 31, nose tip
  face[8] = Eigen::Vector3d(0, -110, 30);  // iBUG 9, chin (on the arc too)
  return face;
}

TEST(HiddenJawPointsTest, AFrontalCameraSeesTheWholeOutline) {
  const auto hidden = HiddenJawPoints(FaceLandmarks(), Eigen::Vector3d(0, -50, 600), 100.0);
  for (int k = 0; k < 17; ++k) EXPECT_FALSE(hidden[k]) << "iBUG " << k + 1;
}

TEST(HiddenJawPointsTest, ATurnedHeadHidesTheFarSide) {
  // The camera 60 degrees to the subject's left: the right ear's side of
  // the jaw (iBUG 1-4) is behind the face, the left side (14-17) in view.
  const double yaw = 60.0 * kPi / 180.0;
  const Eigen::Vector3d camera(600 * std::sin(yaw), -50, 600 * std::cos(yaw));
  const auto hidden = HiddenJawPoints(FaceLandmarks(), camera, 100.0);
  for (int k = 0; k < 4; ++k) EXPECT_TRUE(hidden[k]) << "iBUG " << k + 1;
  for (int k = 8; k < 17; ++k) EXPECT_FALSE(hidden[k]) << "iBUG " << k + 1;
}

TEST(HiddenJawPointsTest, NoFaceFrameNothingHidden) {
  auto face = FaceLandmarks();
  face[30].reset();  // without the nose the face's front is unknown
  const auto hidden = HiddenJawPoints(face, Eigen::Vector3d(600, -50, 0), 100.0);
  for (int k = 0; k < 17; ++k) EXPECT_FALSE(hidden[k]);
}

ImageLandmarks SquareOfPoints(double x0, double y0, double side) {
  ImageLandmarks found;
  for (int k = 0; k < kNumLandmarks; ++k) {
    const double t = k / (kNumLandmarks - 1.0);
    // Corners included, so the box of the points is exactly the square.
    found.points[k] = Landmark2d{{x0 + side * (k % 2), y0 + side * t}, 1.0};
  }
  return found;
}

TEST(PredictFaceBoxTest, TakesTheDetectorsBoxRelationFromItsFrontalFinds) {
  std::map<std::string, ImageLandmarks> detected;
  ImageLandmarks frontal = SquareOfPoints(100, 100, 200);  // centre (200, 200)
  frontal.detector = "frontal";
  frontal.face_box = std::array<double, 4>{90, 60, 220, 220};  // centre (200, 170)
  detected["a.png"] = frontal;
  const ImageLandmarks square = SquareOfPoints(500, 500, 100);
  std::vector<std::optional<Eigen::Vector2d>> projected(kNumLandmarks);
  for (int k = 0; k < kNumLandmarks; ++k) projected[k] = square.points[k]->xy;
  const auto box = PredictFaceBox(projected, detected);
  // Same relation at half the size: centre 15 px above, side 110.
  EXPECT_NEAR(box[2], 110.0, 1e-9);
  EXPECT_NEAR(box[3], 110.0, 1e-9);
  EXPECT_NEAR(box[0] + 0.5 * box[2], 550.0, 1e-9);
  EXPECT_NEAR(box[1] + 0.5 * box[3], 535.0, 1e-9);
}

// A camera looking down +z from the origin: pixel = f * (x, y) / z + c.
GuidedView FrontalView(const std::string& name) {
  GuidedView view;
  view.camera_name = name;
  view.intrinsics.width = 800;
  view.intrinsics.height = 800;
  view.intrinsics.fx = view.intrinsics.fy = 1000;
  view.intrinsics.cx = view.intrinsics.cy = 400;
  return view;
}

std::vector<std::optional<Eigen::Vector3d>> PointsInFront(int count) {
  std::vector<std::optional<Eigen::Vector3d>> points(kNumLandmarks);
  for (int k = 0; k < count; ++k) {
    points[k] = Eigen::Vector3d(-100 + 3.0 * k, -50 + 1.5 * (k % 7) * 10, 1000);
  }
  return points;
}

Eigen::Vector2d Project(const GuidedView& view, const Eigen::Vector3d& p) {
  return view.intrinsics.Project(p);
}

// One photo's landmarks as the landmarks stage leaves them: a square of
// points from `backend`, found by `detector`.
std::map<std::string, ImageLandmarks> OneView(const std::string& backend,
                                              const std::string& detector) {
  ImageLandmarks found = SquareOfPoints(300, 300, 200);
  found.backend = backend;
  found.detector = detector;
  return {{"v.png", found}};
}

TEST(GuideLandmarksTest, AnAgreeingFindIsUsedAsFound) {
  const GuidedView view = FrontalView("v.png");
  const auto points3d = PointsInFront(kNumLandmarks);
  ImageLandmarks found;
  found.backend = "dlib";
  found.detector = "frontal";
  for (int k = 0; k < kNumLandmarks; ++k) {
    found.points[k] = Landmark2d{Project(view, *points3d[k]) + Eigen::Vector2d(0.5, -0.5), 1.0};
  }
  found.points[50]->xy += Eigen::Vector2d(60, 0);  // a detector slip
  std::map<std::string, ImageLandmarks> landmarks{{"v.png", found}};
  GuidedLandmarksOptions options;
  options.max_jaw_view_angle_deg = 180;  // the synthetic face has no outline
  const auto reports =
      GuideLandmarks(ImageSet{}, {view}, points3d, LandmarksOptions{}, options, &landmarks);
  ASSERT_EQ(reports.size(), 1u);
  EXPECT_EQ(reports[0].action, "kept");
  // Its scatter, slip included, is the detector's noise the later stages
  // measure (the triangulation rejects the slip as an outlier).
  EXPECT_EQ(reports[0].unsupported_dropped, 0);
  EXPECT_EQ(landmarks["v.png"].NumFound(), kNumLandmarks);
  EXPECT_LT(reports[0].disagreement, 0.01);
}

TEST(GuideLandmarksTest, AGuessWithoutGeometryIsNotUsed) {
  const GuidedView view = FrontalView("v.png");
  std::map<std::string, ImageLandmarks> landmarks = OneView("dlib", "neighbours");
  // Too few triangulated landmarks to check it against.
  const auto reports = GuideLandmarks(ImageSet{}, {view}, PointsInFront(5), LandmarksOptions{},
                                      GuidedLandmarksOptions{}, &landmarks);
  ASSERT_EQ(reports.size(), 1u);
  EXPECT_EQ(reports[0].action, "skipped");
  EXPECT_TRUE(landmarks["v.png"].Empty());
}

TEST(GuideLandmarksTest, ADegenerateProjectionDropsAGuessWithoutRunningThePredictor) {
  const GuidedView view = FrontalView("v.png");
  std::map<std::string, ImageLandmarks> landmarks = OneView("dlib", "neighbours");
  // Every landmark triangulated onto one spot: the predicted box is a point.
  std::vector<std::optional<Eigen::Vector3d>> spot(kNumLandmarks, Eigen::Vector3d(0, 0, 1000));
  LandmarksOptions detector;
  detector.dlib_model = "/nonexistent/shape_predictor.dat";  // loading it would throw
  const auto reports =
      GuideLandmarks(ImageSet{}, {view}, spot, detector, GuidedLandmarksOptions{}, &landmarks);
  ASSERT_EQ(reports.size(), 1u);
  EXPECT_EQ(reports[0].action, "dropped");
  EXPECT_TRUE(landmarks["v.png"].Empty());
}

TEST(GuideLandmarksTest, AnnotationsAreUsedAsGiven) {
  const GuidedView view = FrontalView("v.png");
  std::map<std::string, ImageLandmarks> landmarks = OneView("file", "annotation");
  const auto reports = GuideLandmarks(ImageSet{}, {view}, PointsInFront(kNumLandmarks),
                                      LandmarksOptions{}, GuidedLandmarksOptions{}, &landmarks);
  EXPECT_TRUE(reports.empty());
  EXPECT_EQ(landmarks["v.png"].NumFound(), kNumLandmarks);
}

TEST(GuidedLandmarksOptionsTest, CheckNamesTheOption) {
  GuidedLandmarksOptions options;
  options.max_point_disagreement = 0;
  try {
    options.Check();
    FAIL() << "expected InputError";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("guided_max_point_disagreement"), std::string::npos);
  }
}

}  // namespace
}  // namespace headfit
