// The non-rigid accuracy test on the synthetic head (about 5-20 s: a few
// thousand vertices, eight stiffness levels), hence LABELS slow.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <random>
#include <string>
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
  // Measured with the landmark terms at their plain weights (ray weight 1,
  // no trust scaling, eight levels): with `headfit run`'s (CalibrateOptions{})
  // the landmark rays already carry this scene's rest to 0.67 % without the
  // outline, and the outline then adds nothing there (0.69 %).
  CalibrateOptions with;
  with.nonrigid.ray_weight = 1.0;
  with.landmark_noise_px = 0.0;
  with.nonrigid.displacement_stiffness_schedule.pop_back();
  CalibrateOptions without = with;
  without.nonrigid.silhouette_weight = 0;
  const CalibrationResult a = Calibrate(s.input, without);
  const CalibrationResult b = Calibrate(s.input, with);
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

// The 2D landmarks of every view and the 3D landmarks triangulated from them
// (as the reconstruct stage would). Each landmark is observed at its vertex
// moved along the surface by a fixed offset of `bias_rel` x the head height
// in a random direction, the same in every view (a detector that consistently marks
// another point of the face), plus Gaussian noise of `sigma_px` per axis
// and view.
void SetLandmarkErrors(Scene* s, double bias_rel, double sigma_px, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> gauss(0, 1);
  const Vertices truth_world = s->world_from_model.Apply(s->truth_model.vertices);
  const double bias = bias_rel * 210.0 * s->world_from_model.scale;
  const Eigen::Vector3d centroid = truth_world.colwise().mean().transpose();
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
    // Along the surface (the head is round about its centroid): a detector
    // marks another point of the face, not one off it.
    const Eigen::Vector3d at = truth_world.row(b.vertex).transpose();
    const Eigen::Vector3d normal = (at - centroid).normalized();
    Eigen::Vector3d offset(gauss(rng), gauss(rng), gauss(rng));
    offset -= offset.dot(normal) * normal;
    const Eigen::Vector3d p = at + bias * offset.normalized();
    std::vector<PointObservation> observations;
    for (size_t k = 0; k < s->input.views.size(); ++k) {
      const Eigen::Vector2d px =
          s->input.views[k].Project(p) + sigma_px * Eigen::Vector2d(gauss(rng), gauss(rng));
      s->input.views[k].landmarks[b.ibug_index - 1] = Eigen::Vector3d(px.x(), px.y(), 1.0);
      PointObservation o;
      o.view = static_cast<int>(k);
      o.pixel = px;
      observations.push_back(o);
    }
    s->input.landmarks3d[b.ibug_index - 1] = TriangulateDlt(cameras, observations);
  }
}

// Precise landmarks may pull hard; a detector's, pulled as hard, is built
// into C. Both landmark terms (rays and triangulated 3D landmarks) follow
// the landmarks' multi-view reprojection error. Measured (landmark vertices /
// face, rmse/height; weight 1 / weighed / trusted = rays 20 and 3D
// landmarks 1 whatever the landmarks):
//  - exact, 0.3 px noise: 0.057 / 0.060 / 0.060 %, face 0.269 / 0.265 /
//    0.265 % (trust 0.83);
//  - unbiased 4 px: 0.74 / 0.33 / 0.80 %, face 0.51 / 0.51 / 0.51 %;
//  - detector-like (2 % of the head height along the surface, the same in
//    every view, + 2 px): 1.83 / 1.46 / 2.02 %, face 1.02 / 1.43 / 0.96 %.
// The face per vertex is what this scene cannot show: its deformation
// slides the face 1 % along the surface, which only the landmarks reveal,
// and noisy landmarks still carry some of it. On rendered photo sets with
// dlib's landmarks dropping them wins (tests/e2e_test.cc,
// SampleModelDetectedLandmarks: C on the face 0.80 -> 0.45 %, param_mae
// 0.195 -> 0.10).
TEST(CalibrateTest, LandmarkTermsFollowTheLandmarksPrecision) {
  CalibrateOptions plain;  // rays and 3D landmarks at weight 1 whatever the landmarks
  CalibrateOptions weighed;
  weighed.nonrigid.ray_weight = 20.0;
  weighed.landmark_noise_px = 0.7;
  CalibrateOptions trusted = weighed;  // rays at 20, 3D landmarks at 1
  trusted.landmark_noise_px = 0.0;
  struct Errors {
    std::string name;
    double bias_rel, sigma_px;
    int num_points;
  };
  for (const Errors& errors :
       {Errors{"exact", 0.0, 0.3, 800}, Errors{"unbiased 4 px", 0.0, 4.0, 800},
        Errors{"detector-like", 0.02, 2.0, 4000}}) {
    const bool exact = errors.name == "exact";
    SCOPED_TRACE(errors.name + " landmarks");
    Scene s = MakeScene(/*deform=*/true, errors.num_points, 34);
    SetLandmarkErrors(&s, errors.bias_rel, errors.sigma_px, 35);
    if (errors.bias_rel > 0) {
      // As in the photo sets, where the points and the outlines fix C's
      // surface.
      const Vertices truth_world = s.world_from_model.Apply(s.truth_model.vertices);
      for (auto& view : s.input.views) {
        view.silhouette = RasterizeMask(truth_world, s.truth_model.faces, view);
      }
    }
    const CalibrationResult a = Calibrate(s.input, plain);
    const CalibrationResult b = Calibrate(s.input, weighed);
    const CalibrationResult c = Calibrate(s.input, trusted);
    const auto& diagnostics = b.diagnostics["nonrigid"];
    const double trust = diagnostics["landmark_trust"].get<double>();
    std::cout << errors.name << " landmarks (median reprojection "
              << diagnostics["landmark_reprojection_median_px"] << " px, trust " << trust
              << "): landmark vertices' rmse/height: weight 1 " << LandmarkRmseRel(s, a)
              << ", weighed " << LandmarkRmseRel(s, b) << ", trusted " << LandmarkRmseRel(s, c)
              << "; face " << RmseRel(s, a) << " / " << RmseRel(s, b) << " / " << RmseRel(s, c)
              << "\n";
    EXPECT_NEAR(diagnostics["ray_weight"].get<double>(), 20.0 * trust, 1e-9);
    EXPECT_NEAR(diagnostics["landmark_weight"].get<double>(), trust, 1e-12);
    if (exact) {
      EXPECT_GT(trust, 0.75);
      EXPECT_LT(RmseRel(s, b), kCalibratedRmseRel);
      EXPECT_LT(RmseRel(s, b), 1.05 * RmseRel(s, a));
    } else {
      EXPECT_LT(trust, 1e-3);
      // The landmarks' own vertices are not pulled onto the noisy points.
      EXPECT_LT(LandmarkRmseRel(s, b), 0.8 * LandmarkRmseRel(s, c));
    }
  }
}

}  // namespace
}  // namespace headfit
