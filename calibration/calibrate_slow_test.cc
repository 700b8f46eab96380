// The non-rigid accuracy test on the synthetic head (about 5-20 s: a few
// thousand vertices, eight stiffness levels), hence LABELS slow.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <random>
#include <vector>

#include "calibration/calibrate.h"
#include "calibration/calibrate_test_scene.h"
#include "calibration/triangulation.h"

namespace headfit {
namespace {

using namespace test_scene;  // NOLINT: test-only helpers

constexpr double kCalibratedRmseRel = 0.005;  // the 0.5% of head height

TEST(CalibrateTest, NonrigidStepMatchesTheDeformedTruth) {
  const Scene s = MakeScene(/*deform=*/true, 4000, 22);
  const CalibrationResult r = Calibrate(s.input, CalibrateOptions());
  ASSERT_EQ(r.calibrated.num_vertices(), s.base.num_vertices());
  ASSERT_EQ(r.calibrated.faces, s.base.faces);
  CalibrateOptions rigid;
  rigid.rigid_only = true;
  const double rigid_rmse = RmseRel(s, Calibrate(s.input, rigid));
  const double rmse = RmseRel(s, r);
  std::cout << "calibrated rmse/height: rigid " << rigid_rmse << ", non-rigid " << rmse << "\n";
  EXPECT_LT(rmse, kCalibratedRmseRel);
  EXPECT_LT(rmse, 0.5 * rigid_rmse);
  for (const auto& v : r.reprojection) EXPECT_LT(v.rms_px, v.rigid_rms_px) << v.name;
  EXPECT_EQ(r.distance_to_data.size(), s.base.num_vertices());
}

// The points cover the face only; the views' outlines (a +-40 degree arc)
// also see the cheeks, the jaw line, the crown and the sides.
TEST(CalibrateTest, SilhouettesImproveTheRegionsWithoutPoints) {
  Scene s = MakeScene(/*deform=*/true, 4000, 23);
  const Vertices truth_world = s.world_from_model.Apply(s.truth_model.vertices);
  for (auto& view : s.input.views) {
    view.silhouette = RasterizeMask(truth_world, s.truth_model.faces, view);
  }
  CalibrateOptions without;
  without.nonrigid.silhouette_weight = 0;
  const CalibrationResult a = Calibrate(s.input, without);
  const CalibrationResult b = Calibrate(s.input, CalibrateOptions());
  const double rest_without = RmseRel(s, a, /*front=*/false), rest_with = RmseRel(s, b, false);
  const double front_without = RmseRel(s, a), front_with = RmseRel(s, b);
  std::cout << "rmse/height without points: " << rest_without << " -> " << rest_with
            << " with silhouettes; face " << front_without << " -> " << front_with << "\n";
  // Measured: the rest 1.63 % -> 0.71 %; the face 0.29 % -> 0.34 % (the
  // outline pulls the global affine step and the membrane a little away
  // from the face's points; on rendered photo sets the face is unchanged
  // or better).
  EXPECT_LT(rest_with, 0.6 * rest_without);
  EXPECT_LT(front_with, kCalibratedRmseRel);
  const auto& sil = b.diagnostics["nonrigid"]["silhouette"];
  ASSERT_TRUE(sil.is_object()) << b.diagnostics.dump(2);
  EXPECT_EQ(sil["views"].get<int>(), 5);
  EXPECT_LT(sil["calibrated"]["rms_px"].get<double>(), sil["rigid"]["rms_px"].get<double>());
}

// C's error at the landmarks' vertices, where the rays act, relative to the
// head height.
double LandmarkRmseRel(const Scene& s, const CalibrationResult& r) {
  const Vertices c = r.world_from_model.Apply(r.calibrated.vertices);
  const Vertices t = s.world_from_model.Apply(s.truth_model.vertices);
  double sum = 0;
  for (const auto& binding : s.input.landmark_map.bindings) {
    sum += (c.row(binding.vertex) - t.row(binding.vertex)).squaredNorm();
  }
  return std::sqrt(sum / s.input.landmark_map.bindings.size()) / (210.0 * s.world_from_model.scale);
}

// The 2D landmarks with Gaussian noise of `sigma_px` per axis, and the 3D
// landmarks triangulated from them (as the reconstruct stage would).
void SetLandmarkNoise(Scene* s, double sigma_px, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> gauss(0, sigma_px);
  const Vertices truth_world = s->world_from_model.Apply(s->truth_model.vertices);
  std::vector<TriangulationView> cameras;
  for (const auto& view : s->input.views) {
    TriangulationView camera;
    camera.intrinsics.width = view.width;
    camera.intrinsics.height = view.height;
    camera.intrinsics.fx = view.fx;
    camera.intrinsics.fy = view.fy;
    camera.intrinsics.cx = view.cx;
    camera.intrinsics.cy = view.cy;
    camera.camera_from_world = view.camera_from_world;
    cameras.push_back(camera);
  }
  for (const auto& b : s->input.landmark_map.bindings) {
    const Eigen::Vector3d p = truth_world.row(b.vertex);
    std::vector<PointObservation> observations;
    for (size_t k = 0; k < s->input.views.size(); ++k) {
      const Eigen::Vector2d px =
          s->input.views[k].Project(p) + Eigen::Vector2d(gauss(rng), gauss(rng));
      s->input.views[k].landmarks[b.ibug_index - 1] = Eigen::Vector3d(px.x(), px.y(), 1.0);
      PointObservation o;
      o.view = static_cast<int>(k);
      o.pixel = px;
      observations.push_back(o);
    }
    s->input.landmarks3d[b.ibug_index - 1] = TriangulateDlt(cameras, observations);
  }
}

// Precise landmarks may pull hard; a detector's noise, pulled as hard, is
// built into C. Measured (landmark vertices / face, rmse/height):
//  - 0.3 px: ray weight 1: 0.052 % / 0.264 %; weighed (18.3): 0.056 % / 0.262 %;
//  - 4 px: ray weight 1: 0.71 % / 0.40 %; weighed (3e-6): 0.67 % / 0.38 %;
//    20 regardless: 0.76 % / 0.46 %.
TEST(CalibrateTest, RayWeightFollowsTheLandmarksPrecision) {
  CalibrateOptions plain;  // ray weight 1 whatever the landmarks
  CalibrateOptions weighed;
  weighed.nonrigid.ray_weight = 20.0;
  weighed.ray_noise_px = 1.0;
  CalibrateOptions trusted = weighed;  // ray weight 20 whatever the landmarks
  trusted.ray_noise_px = 0.0;
  for (double sigma : {0.3, 4.0}) {
    SCOPED_TRACE("2D landmark noise " + std::to_string(sigma) + " px");
    Scene s = MakeScene(/*deform=*/true, 800, 34);
    SetLandmarkNoise(&s, sigma, 35);
    const CalibrationResult a = Calibrate(s.input, plain);
    const CalibrationResult b = Calibrate(s.input, weighed);
    const CalibrationResult c = Calibrate(s.input, trusted);
    const double weight = b.diagnostics["nonrigid"]["ray_weight"].get<double>();
    std::cout << "2D landmark noise " << sigma << " px (median reprojection "
              << b.diagnostics["nonrigid"]["landmark_reprojection_median_px"] << " px, ray weight "
              << weight << "): landmark vertices' rmse/height: weight 1 " << LandmarkRmseRel(s, a)
              << ", weighed " << LandmarkRmseRel(s, b) << ", 20 " << LandmarkRmseRel(s, c)
              << "; face " << RmseRel(s, a) << " / " << RmseRel(s, b) << " / " << RmseRel(s, c)
              << "\n";
    EXPECT_LT(RmseRel(s, b), kCalibratedRmseRel);
    if (sigma < 1.0) {
      EXPECT_GT(weight, 15.0);
      EXPECT_LT(RmseRel(s, b), 1.05 * RmseRel(s, a));
    } else {
      EXPECT_LT(weight, 1e-3);
      EXPECT_LT(RmseRel(s, b), 0.9 * RmseRel(s, c));
      EXPECT_LT(LandmarkRmseRel(s, b), LandmarkRmseRel(s, c));
    }
  }
}

}  // namespace
}  // namespace headfit
