#include "calibration/oracle.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "calibration/calibrate_test_scene.h"
#include "calibration/rigid_alignment.h"
#include "core/error.h"

namespace headfit {
namespace {

double RmseRelFront(const test_scene::Scene& s, const Vertices& vertices) {
  double sum = 0;
  int count = 0;
  for (int i = 0; i < s.base.num_vertices(); ++i) {
    if (!s.front[i]) continue;
    sum += (vertices.row(i) - s.truth_model.vertices.row(i)).squaredNorm();
    ++count;
  }
  return std::sqrt(sum / count) / 210.0;
}

TEST(OracleCalibrationTest, DeformsOOntoTheTruthItself) {
  const test_scene::Scene s = test_scene::MakeScene(/*deform=*/true, 10, 1);
  const Mesh oracle =
      OracleCalibration(s.base, s.input.landmark_map, s.truth_model, NonrigidOptions());
  ASSERT_EQ(oracle.num_vertices(), s.base.num_vertices());
  EXPECT_TRUE(oracle.faces == s.base.faces);
  // The smooth deformation is about 1.3 % of the height per vertex. With the
  // truth's whole surface and exact landmarks, the oracle lies on the truth's
  // surface; what is left is the slide along it between the landmarks.
  const double before = RmseRelFront(s, s.base.vertices);
  const double after = RmseRelFront(s, oracle.vertices);
  EXPECT_GT(before, 0.01);
  EXPECT_LT(after, 0.35 * before) << before << " -> " << after;
  const SurfaceQuery truth_surface(s.truth_model.vertices, s.truth_model.faces);
  double across_sum = 0;
  int count = 0;
  for (int i = 0; i < oracle.num_vertices(); ++i) {
    if (!s.front[i]) continue;
    const double d = truth_surface.Closest(oracle.vertices.row(i).transpose()).distance;
    across_sum += d * d;
    ++count;
  }
  const double across = std::sqrt(across_sum / count) / 210.0;
  EXPECT_LT(across, 0.1 * after) << across << " of " << after;
}

TEST(OracleCalibrationTest, AnotherTopologyIsAnInputError) {
  const test_scene::Scene s = test_scene::MakeScene(/*deform=*/true, 10, 1);
  Mesh other = s.truth_model;
  other.faces = other.faces.topRows(other.num_faces() - 1).eval();
  try {
    OracleCalibration(s.base, s.input.landmark_map, other, NonrigidOptions());
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("topology"), std::string::npos) << e.what();
  }
  LandmarkMap none;
  EXPECT_THROW(OracleCalibration(s.base, none, s.truth_model, NonrigidOptions()), InputError);
}

}  // namespace
}  // namespace headfit
