#include "fitting/region_weights.h"

#include <gtest/gtest.h>

#include <limits>
#include <random>
#include <string>

#include "core/config.h"
#include "core/error.h"
#include "core/testing.h"
#include "fitting/fit.h"
#include "fitting/solvers.h"
#include "fitting/test_models.h"
#include "fitting/weights.h"

namespace headfit {
namespace {

std::unique_ptr<HeadModel> SampleModel() {
  return LoadModel(testing::SourceDir() / "sample_data/model");
}

FitOptions OptionsFromOverrides(const std::vector<std::string>& overrides) {
  return FitOptions::FromConfig(Config::Load(DefaultConfigPath(), std::nullopt, overrides));
}

VertexWeights WeightsFor(const HeadModel& model, const FitOptions& options) {
  std::vector<int> free;
  for (int k = 0; k < model.NumParams(); ++k) {
    if (model.Params()[k].fitted) free.push_back(k);
  }
  const Eigen::VectorXd neutral = model.NeutralAlpha();
  const RowJacobian j = FreeColumns(model.Jacobian(neutral), free);
  const auto movement = VertexMovement({&j}, model.NumVertices());
  const Vertices base = model.Evaluate(neutral);
  return ComputeVertexWeights(model, movement, BoundingBoxSize(base).norm(), options, &base);
}

// Distance of every base vertex to the nearest landmark with iBUG index in
// [first, last].
Eigen::VectorXd DistanceToLandmarks(const HeadModel& model, const Vertices& base, int first,
                                    int last) {
  Eigen::VectorXd d =
      Eigen::VectorXd::Constant(base.rows(), std::numeric_limits<double>::infinity());
  for (const LandmarkBinding& b : model.Landmarks().bindings) {
    if (b.ibug_index < first || b.ibug_index > last) continue;
    const Eigen::Vector3d p = model.Landmarks().Position(b, base, model.GetFaces());
    for (Eigen::Index i = 0; i < base.rows(); ++i) {
      d[i] = std::min(d[i], (base.row(i).transpose() - p).norm());
    }
  }
  return d;
}

TEST(RegionWeightsTest, DefaultConfigDeclaresEveryRegionAtWeightOne) {
  const FitOptions options = OptionsFromOverrides({});
  EXPECT_EQ(options.region_weights.size(), RegionNames().size());
  for (const std::string& name : RegionNames()) {
    ASSERT_EQ(options.region_weights.count(name), 1u) << name;
    EXPECT_EQ(options.region_weights.at(name), 1.0) << name;
  }
  EXPECT_FALSE(RegionWeightsActive(options.region_weights));
  // Inactive weights need no landmarks: the test model has none.
  const auto model = testing::MakeTestModel(testing::TestModelSpec{});
  const VertexWeights w = WeightsFor(*model, options);
  EXPECT_EQ(w.region.minCoeff(), 1.0);
  EXPECT_EQ(w.region.maxCoeff(), 1.0);
}

TEST(RegionWeightsTest, WeightsFollowTheConfigAndMultiplyImportance) {
  const auto model = SampleModel();
  ASSERT_GT(model->Importance().size(), 0);
  const FitOptions plain = OptionsFromOverrides({});
  const FitOptions weighted =
      OptionsFromOverrides({"fit.region_weights.nose=3.0", "fit.region_weights.back=0.5"});
  const VertexWeights a = WeightsFor(*model, plain);
  const VertexWeights b = WeightsFor(*model, weighted);
  const Vertices base = model->Evaluate(model->NeutralAlpha());
  const double height = HeadHeight(*model, base);
  const Eigen::VectorXd to_nose = DistanceToLandmarks(*model, base, 28, 36);
  const double core = weighted.region_radius * height;
  const double outer = (weighted.region_radius + weighted.region_falloff) * height;

  // Precedence: nu = importance x region factor (after the same seam split).
  for (int i = 0; i < model->NumVertices(); ++i) {
    EXPECT_NEAR(b.nu[i], a.nu[i] * b.region[i], 1e-12 * (1.0 + a.nu[i])) << i;
    EXPECT_EQ(b.phi[i], a.phi[i]);
    EXPECT_DOUBLE_EQ(b.omega[i], b.nu[i] * b.phi[i] + b.landmark[i]);
  }
  int in_nose = 0, faded = 0, untouched = 0;
  for (int i = 0; i < model->NumVertices(); ++i) {
    if (to_nose[i] <= core) {
      ++in_nose;
      EXPECT_DOUBLE_EQ(b.region[i], 3.0) << i;  // the nose lies in front of the back plane
    } else if (to_nose[i] < outer) {
      if (b.region[i] > 1.0 && b.region[i] < 3.0) ++faded;
    }
  }
  // The nose tip (landmark 31) gets exactly the nose weight.
  const int tip = model->Landmarks().bindings[30].vertex;
  ASSERT_GE(tip, 0);
  EXPECT_DOUBLE_EQ(b.region[tip], 3.0);
  EXPECT_GT(a.nu[tip], 0.0);
  EXPECT_DOUBLE_EQ(b.nu[tip], 3.0 * a.nu[tip]);
  // Back: behind the plane through landmarks 1 and 17 by more than the fade
  // depth the factor is 0.5; in front of it (and away from the nose) it is 1.
  const Eigen::Vector3d anchor = 0.5 * (base.row(model->Landmarks().bindings[0].vertex) +
                                        base.row(model->Landmarks().bindings[16].vertex))
                                           .transpose();
  const Eigen::Vector3d forward = model->Frame().forward.normalized();
  int behind = 0;
  for (int i = 0; i < model->NumVertices(); ++i) {
    const double depth = (anchor - base.row(i).transpose()).dot(forward);
    if (depth >= weighted.region_falloff * height) {
      ++behind;
      EXPECT_DOUBLE_EQ(b.region[i], 0.5) << i;
    } else if (depth <= 0.0 && to_nose[i] >= outer) {
      ++untouched;
      EXPECT_EQ(b.region[i], 1.0) << i;
    }
  }
  EXPECT_GT(in_nose, 10);
  EXPECT_GT(faded, 10);  // the smooth falloff exists
  EXPECT_GT(behind, model->NumVertices() / 10);
  EXPECT_GT(untouched, model->NumVertices() / 10);
}

TEST(RegionWeightsTest, ZeroWeightRemovesTheRegionFromTheLoss) {
  const auto model = SampleModel();
  // Without the landmark term, whose share scales with the vertices' total
  // weight, so that vertices outside the region keep their weight exactly.
  FitOptions plain_options;
  plain_options.landmark_share = 0.0;
  FitOptions options = plain_options;
  options.region_weights["eyes"] = 0.0;
  const VertexWeights w = WeightsFor(*model, options);
  const VertexWeights plain = WeightsFor(*model, plain_options);
  const Vertices base = model->Evaluate(model->NeutralAlpha());
  const double height = HeadHeight(*model, base);
  const Eigen::VectorXd to_eyes = DistanceToLandmarks(*model, base, 37, 48);
  std::vector<int> eye_vertices;
  for (int i = 0; i < model->NumVertices(); ++i) {
    if (to_eyes[i] <= options.region_radius * height) {
      eye_vertices.push_back(i);
      EXPECT_EQ(w.omega[i], 0.0) << i;
      EXPECT_EQ(w.nu[i] * w.phi[i], 0.0) << i;
    } else if (to_eyes[i] >= (options.region_radius + options.region_falloff) * height) {
      EXPECT_EQ(w.omega[i], plain.omega[i]) << i;
    }
  }
  ASSERT_GT(eye_vertices.size(), 10u);
  size_t supported = 0;
  for (int i : eye_vertices) supported += plain.omega[i] > 0.0 ? 1 : 0;
  EXPECT_GT(supported, eye_vertices.size() / 2);  // they did count before

  // So C may be anything there: wildly displaced eye vertices do not
  // disturb the exact recovery of the parameters the rest determines.
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  Eigen::VectorXd truth = model->NeutralAlpha();
  for (int k = 0; k < model->NumParams(); ++k) {
    if (model->Params()[k].fitted) truth[k] = uni(rng);
  }
  Vertices c = model->Evaluate(truth);
  for (int i : eye_vertices) c.row(i) += Eigen::RowVector3d(7.0, -5.0, 11.0);
  const FitResult r = FitModel(*model, c, options);
  EXPECT_LT(r.loss, 1e-6 * r.weights.omega.sum());
  for (int k = 0; k < model->NumParams(); ++k) {
    if (!r.identifiability[k].identifiable) continue;
    EXPECT_NEAR(r.alpha[k], truth[k], 1e-4) << model->Params()[k].name;
  }
}

TEST(RegionWeightsTest, UnknownRegionNameThrowsNamingTheKey) {
  FitOptions options;
  options.region_weights["ears"] = 2.0;
  try {
    options.Check();
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("fit.region_weights.ears"), std::string::npos) << e.what();
  }
  // From a user file and from --set: the config layer rejects the name.
  Config config = Config::Load(DefaultConfigPath(), std::nullopt, {});
  try {
    config.MergeYamlText("fit:\n  region_weights:\n    nose: 2.0\n    ears: 2.0\n", "user.yaml");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("fit.region_weights.ears"), std::string::npos) << e.what();
  }
  EXPECT_THROW(OptionsFromOverrides({"fit.region_weights.ears=2.0"}), InputError);
  options.region_weights.clear();
  options.region_weights["nose"] = -1.0;
  EXPECT_THROW(options.Check(), InputError);
}

TEST(RegionWeightsTest, WeightedRegionWithoutLandmarksIsAnError) {
  const auto model = testing::MakeTestModel(testing::TestModelSpec{});
  ASSERT_TRUE(model->Landmarks().bindings.empty());
  FitOptions options;
  options.region_weights["mouth"] = 2.0;
  try {
    WeightsFor(*model, options);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("fit.region_weights.mouth"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace headfit
