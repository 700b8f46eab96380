#include "models/linear_morphs.h"

#include <gtest/gtest.h>

#include <algorithm>

namespace headfit {
namespace {

constexpr double kTol = 1e-12;

// A weight with a kink at alpha = 0.25: max(0, 4a - 1).
WeightFunction Hinge() {
  WeightFunction f;
  f.value = [](double a) { return std::max(0.0, 4.0 * a - 1.0); };
  f.kinks = {0.25};
  return f;
}

TEST(WeightFunctionTest, SlopeUsesTheRightHandPieceAtKinks) {
  const WeightFunction f = Hinge();
  EXPECT_NEAR(f.Slope(0.1), 0.0, kTol);
  EXPECT_NEAR(f.Slope(0.25), 4.0, kTol);  // right piece at the kink
  EXPECT_NEAR(f.Slope(0.9), 4.0, kTol);
  EXPECT_NEAR(f.Slope(1.0), 4.0, kTol);  // left piece at alpha = 1
  EXPECT_NEAR(f.Slope(0.0), 0.0, kTol);
}

LinearMorphs TwoVertexModel() {
  Vertices base(2, 3);
  base << 0, 0, 0, 1, 0, 0;
  SparseDelta d0{"a", {0}, {Eigen::Vector3d(1, 2, 3)}};
  SparseDelta d1{"b", {0, 1}, {Eigen::Vector3d(0, 1, 0), Eigen::Vector3d(0, 0, -2)}};
  MorphTerm t0;
  t0.param = 0;
  t0.delta = 0;
  t0.weight.value = [](double a) { return 2.0 * a - 1.0; };
  MorphTerm t1;
  t1.param = 1;
  t1.delta = 1;
  t1.weight = Hinge();
  MorphTerm t2 = t1;  // gated on parameter 0 being above 0.5
  t2.delta = 0;
  t2.gate.param = 0;
  t2.gate.threshold = 0.5;
  t2.gate.above = true;
  t2.gate.fallback = 0.5;
  return LinearMorphs(base, {d0, d1}, {t0, t1, t2}, 2);
}

TEST(LinearMorphsTest, EvaluatesHandComputedVertices) {
  const LinearMorphs m = TwoVertexModel();
  Eigen::VectorXd alpha(2);
  alpha << 0.75, 0.5;  // weights: 0.5, 1.0, gate open -> 1.0
  const Vertices v = m.Evaluate(alpha);
  // vertex 0: 0.5*(1,2,3) + 1*(0,1,0) + 1*(1,2,3) = (1.5, 4, 4.5)
  EXPECT_NEAR(v(0, 0), 1.5, kTol);
  EXPECT_NEAR(v(0, 1), 4.0, kTol);
  EXPECT_NEAR(v(0, 2), 4.5, kTol);
  EXPECT_NEAR(v(1, 2), -2.0, kTol);
  alpha << 0.25, 0.5;  // gate closed: term 2 uses its fallback 0.5
  const Vertices w = m.Evaluate(alpha);
  // vertex 0: -0.5*(1,2,3) + (0,1,0) + 0.5*(1,2,3) = (0, 1, 0)
  EXPECT_NEAR(w(0, 0), 0.0, kTol);
  EXPECT_NEAR(w(0, 1), 1.0, kTol);
}

TEST(LinearMorphsTest, JacobianMatchesFiniteDifferencesOnEachPiece) {
  const LinearMorphs m = TwoVertexModel();
  constexpr double kStep = 1e-6;
  constexpr double kFdTol = 1e-6;
  for (const auto& point : {std::pair{0.7, 0.1}, std::pair{0.8, 0.6}, std::pair{0.2, 0.25}}) {
    Eigen::VectorXd alpha(2);
    alpha << point.first, point.second;
    const Eigen::MatrixXd j = Eigen::MatrixXd(m.Jacobian(alpha));
    ASSERT_EQ(j.rows(), 6);
    for (int k = 0; k < 2; ++k) {
      Eigen::VectorXd plus = alpha;
      plus[k] += kStep;  // forward difference: the right-hand piece
      const Vertices d = (m.Evaluate(plus) - m.Evaluate(alpha)) / kStep;
      for (int i = 0; i < 2; ++i) {
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(j(3 * i + c, k), d(i, c), kFdTol);
      }
    }
  }
}

}  // namespace
}  // namespace headfit
