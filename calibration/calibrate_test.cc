#include "calibration/calibrate.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <map>
#include <random>

#include "calibration/calibrate_test_scene.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/testing.h"

namespace headfit {
namespace {

using namespace test_scene;  // NOLINT: test-only helpers

constexpr double kRigidRotationTolDeg = 0.3;
constexpr double kRigidScaleTol = 3e-3;

TEST(CalibrateTest, RigidStepRecoversTheSimilarity) {
  const Scene s = MakeScene(/*deform=*/false, 3000, 21);
  CalibrateOptions options;
  options.rigid_only = true;
  const CalibrationResult r = Calibrate(s.input, options);
  EXPECT_NEAR(r.world_from_model.scale / s.world_from_model.scale, 1.0, kRigidScaleTol);
  EXPECT_LT(RotationErrorDeg(r.world_from_model.rotation, s.world_from_model.rotation),
            kRigidRotationTolDeg);
  EXPECT_LT(RmseRel(s, r), 0.002);
  EXPECT_EQ(r.diagnostics["landmark_alignment"]["inliers"].get<int>(), 66);
  ASSERT_EQ(r.reprojection.size(), 5u);
  for (const auto& v : r.reprojection) EXPECT_LT(v.rms_px, 3.0) << v.name;
}

TEST(CalibrateTest, LandmarksSeenInOneViewOnlyIsAClearError) {
  Scene s = MakeScene(true, 2000, 23);
  // The reconstruct stage cannot triangulate single-view landmarks.
  s.input.landmarks3d.assign(kNumIbugLandmarks, std::nullopt);
  for (size_t k = 1; k < s.input.views.size(); ++k) {
    s.input.views[k].landmarks.assign(kNumIbugLandmarks, std::nullopt);
  }
  try {
    Calibrate(s.input, CalibrateOptions());
    FAIL() << "expected a StageError";
  } catch (const StageError& e) {
    EXPECT_NE(std::string(e.what()).find("one view only"), std::string::npos) << e.what();
  }
}

TEST(CalibrateTest, VeryFewPointsWarnsAndStaysCloseToTheRigidModel) {
  const Scene s = MakeScene(true, 30, 24);
  const CalibrationResult r = Calibrate(s.input, CalibrateOptions());
  ASSERT_FALSE(r.warnings.empty());
  EXPECT_NE(r.warnings[0].find("SfM points"), std::string::npos) << r.warnings[0];
  // Not distorted: no folded faces, small and smooth displacement.
  EXPECT_EQ(FlippedFaceFraction(s.base.vertices, r.calibrated.vertices, s.base.faces), 0.0);
  EXPECT_LT(r.diagnostics["nonrigid"]["displacement_max_rel_height"].get<double>(), 0.05);
  EXPECT_LT(RmseRel(s, r), 0.02);
}

// Every landmark exactly triangulated; its observation in view k is
// offset by `offset_px(k)` (x only).
template <class Offset>
void SetObservations(Scene* s, Offset offset_px) {
  const Vertices truth_world = s->world_from_model.Apply(s->truth_model.vertices);
  for (const auto& b : s->input.landmark_map.bindings) {
    const Eigen::Vector3d p = truth_world.row(b.vertex);
    s->input.landmarks3d[b.ibug_index - 1] = p;
    for (size_t k = 0; k < s->input.views.size(); ++k) {
      CalibrationView& view = s->input.views[k];
      const Eigen::Vector2d px = view.Project(p) + Eigen::Vector2d(offset_px(k), 0);
      view.landmarks[b.ibug_index - 1] = Eigen::Vector3d(px.x(), px.y(), 1.0);
    }
  }
}

TEST(LandmarkNoiseTest, IsTheMedianOverObservationsThatAreNotDetectorFailures) {
  Scene s = MakeScene(/*deform=*/false, 100, 31);
  // Views 0-2 see every landmark 100 px off (failed detections), views 3-4
  // 5 px off: only the 5 px are the landmarks' noise.
  SetObservations(&s, [](size_t k) { return k < 3 ? 100.0 : 5.0; });
  const auto noise = MedianLandmarkObservationErrorPx(s.input.landmarks3d, s.input.views, 40.0);
  ASSERT_TRUE(noise.has_value());
  EXPECT_NEAR(*noise, 5.0, 1e-6);
  // With a gate beyond the failures they count (and dominate the median).
  EXPECT_NEAR(*MedianLandmarkObservationErrorPx(s.input.landmarks3d, s.input.views, 200.0), 100.0,
              1e-6);
  // Views that are not registered do not count.
  for (size_t k = 3; k < s.input.views.size(); ++k) s.input.views[k].registered = false;
  EXPECT_NEAR(*MedianLandmarkObservationErrorPx(s.input.landmarks3d, s.input.views, 200.0), 100.0,
              1e-6);
}

TEST(LandmarkNoiseTest, LandmarksSeenInOneViewOnlyDoNotMeasureIt) {
  Scene s = MakeScene(/*deform=*/false, 100, 32);
  SetObservations(&s, [](size_t) { return 3.0; });
  for (size_t k = 1; k < s.input.views.size(); ++k) {
    s.input.views[k].landmarks.assign(kNumIbugLandmarks, std::nullopt);
  }
  EXPECT_FALSE(MedianLandmarkObservationErrorPx(s.input.landmarks3d, s.input.views, 40.0));
  s.input.landmarks3d.assign(kNumIbugLandmarks, std::nullopt);
  EXPECT_FALSE(MedianLandmarkObservationErrorPx(s.input.landmarks3d, s.input.views, 40.0));
}

TEST(CalibrateTest, LandmarkTermsAreScaledByTheLandmarksNoise) {
  Scene s = MakeScene(/*deform=*/false, 3000, 33);
  SetObservations(&s, [](size_t k) { return k % 2 == 0 ? 2.0 : -2.0; });
  CalibrateOptions options;
  options.nonrigid.ray_weight = 20.0;
  options.nonrigid.landmark_weight = 3.0;
  options.landmark_noise_px = 1.0;
  options.nonrigid.displacement_stiffness_schedule = {0.3};
  const CalibrationResult r = Calibrate(s.input, options);
  const auto& nonrigid = r.diagnostics["nonrigid"];
  EXPECT_NEAR(nonrigid["landmark_reprojection_median_px"].get<double>(), 2.0, 1e-6);
  // The rays and the triangulated landmarks come from the same detections.
  EXPECT_NEAR(nonrigid["landmark_trust"].get<double>(), std::exp(-4.0), 1e-9);
  EXPECT_NEAR(nonrigid["ray_weight"].get<double>(), 20.0 * std::exp(-4.0), 1e-9);
  EXPECT_NEAR(nonrigid["landmark_weight"].get<double>(), 3.0 * std::exp(-4.0), 1e-9);
  options.landmark_noise_px = 0.0;
  const CalibrationResult as_given = Calibrate(s.input, options);
  EXPECT_NEAR(as_given.diagnostics["nonrigid"]["ray_weight"].get<double>(), 20.0, 1e-12);
  EXPECT_NEAR(as_given.diagnostics["nonrigid"]["landmark_weight"].get<double>(), 3.0, 1e-12);
  EXPECT_THROW(
      {
        options.landmark_noise_px = -1.0;
        options.Check();
      },
      InputError);
}

TEST(ReadPlyPointsTest, ReadsAsciiAndBinary) {
  const auto dir = testing::MakeTempDir("calibrate_ply");
  WriteFileAtomic(dir / "a.ply",
                  "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
                  "property float z\nproperty uchar red\nelement face 0\n"
                  "property list uchar int vertex_indices\nend_header\n1 2 3 255\n-4 5.5 6 0\n");
  Eigen::Matrix3Xd a = ReadPlyPoints(dir / "a.ply");
  ASSERT_EQ(a.cols(), 2);
  EXPECT_EQ(a.col(1), Eigen::Vector3d(-4, 5.5, 6));
  std::string bin =
      "ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty uchar flag\n"
      "property double x\nproperty double y\nproperty double z\nend_header\n";
  const double xyz[6] = {1.5, -2, 3, 7, 8, 9.25};
  for (int i = 0; i < 2; ++i) {
    bin.push_back(static_cast<char>(i));
    bin.append(reinterpret_cast<const char*>(&xyz[3 * i]), 3 * sizeof(double));
  }
  WriteFileAtomic(dir / "b.ply", bin);
  Eigen::Matrix3Xd b = ReadPlyPoints(dir / "b.ply");
  ASSERT_EQ(b.cols(), 2);
  EXPECT_EQ(b.col(0), Eigen::Vector3d(1.5, -2, 3));
  EXPECT_EQ(b.col(1), Eigen::Vector3d(7, 8, 9.25));
  WriteFileAtomic(dir / "c.ply", bin.substr(0, bin.size() - 4));
  EXPECT_THROW(ReadPlyPoints(dir / "c.ply"), InputError);
}

TEST(ReadViewsTest, ReadsCamerasLandmarksAndScale) {
  const auto dir = testing::MakeTempDir("calibrate_views");
  WriteJsonFile(
      dir / "cameras.json",
      Json{{"format", "headfit-cameras/1"},
           {"images",
            {{"a.jpg",
              {{"registered", true},
               {"width", 640},
               {"height", 480},
               {"fx", 1000.0},
               {"fy", 1000.0},
               {"cx", 320.0},
               {"cy", 240.0},
               {"camera_from_world", {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 5}, {0, 0, 0, 1}}}}},
             {"b.jpg", {{"registered", false}}}}},
           {"scale", {{"method", "ipd"}, {"metric", true}}}});
  Json lm = Json::array();
  for (int i = 0; i < 68; ++i) lm.push_back(i == 3 ? Json() : Json{i * 1.0, 2.0, 0.5});
  WriteJsonFile(dir / "landmarks.json", Json{{"format", "headfit-image-landmarks/1"},
                                             {"images", {{"a.jpg", {{"landmarks", lm}}}}}});
  bool metric = false;
  const auto views = ReadViews(dir / "cameras.json", dir / "landmarks.json", &metric);
  EXPECT_TRUE(metric);
  ASSERT_EQ(views.size(), 2u);
  EXPECT_TRUE(views[0].registered);
  EXPECT_FALSE(views[1].registered);
  EXPECT_FALSE(views[0].landmarks[3].has_value());
  EXPECT_EQ(*views[0].landmarks[5], Eigen::Vector3d(5, 2, 0.5));
  EXPECT_LT((views[0].Center() - Eigen::Vector3d(0, 0, -5)).norm(), 1e-12);
  const Eigen::Vector2d px = views[0].Project(Eigen::Vector3d(0.1, 0.2, 0));
  EXPECT_LT((px - Eigen::Vector2d(340, 280)).norm(), 1e-9);
  EXPECT_LT((views[0].RayDirection(px) - Eigen::Vector3d(0.1, 0.2, 5).normalized()).norm(), 1e-12);

  WriteJsonFile(
      dir / "landmarks3d.json",
      Json{{"format", "headfit-landmarks3d/1"},
           {"landmarks", {{{"ibug", 1}, {"xyz", {1, 2, 3}}}, {{"ibug", 2}, {"xyz", nullptr}}}}});
  const auto l3 = ReadLandmarks3d(dir / "landmarks3d.json");
  ASSERT_EQ(l3.size(), 68u);
  EXPECT_EQ(*l3[0], Eigen::Vector3d(1, 2, 3));
  EXPECT_FALSE(l3[1].has_value());
  WriteFileAtomic(dir / "bad.json", "{\"images\": 3}");
  EXPECT_THROW(ReadViews(dir / "bad.json", {}, nullptr), InputError);
}

}  // namespace
}  // namespace headfit
