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

}  // namespace
}  // namespace headfit
