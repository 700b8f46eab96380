// The non-rigid accuracy test on the synthetic head (about 5-20 s: a few
// thousand vertices, eight stiffness levels), hence LABELS slow.
#include <gtest/gtest.h>

#include <iostream>

#include "calibration/calibrate.h"
#include "calibration/calibrate_test_scene.h"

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

}  // namespace
}  // namespace headfit
