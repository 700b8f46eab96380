#include "models/morph_model.h"

#include <gtest/gtest.h>

#include <fstream>

#include "core/error.h"
#include "core/file_util.h"
#include "core/testing.h"
#include "models/landmarks_io.h"

namespace headfit {
namespace {

constexpr double kTol = 1e-12;

void Write(const std::filesystem::path& path, const std::string& text) {
  std::filesystem::create_directories(path.parent_path());
  std::ofstream(path) << text;
}

// A tetrahedron with one two-sided target and one negative/positive pair.
std::filesystem::path MakeTinyModel(const std::string& name) {
  const auto dir = testing::MakeTempDir(name);
  Write(dir / "base.obj",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n");
  Write(dir / "targets/width.target", "# width\n1 2 0 0\n\n3 0 0 1 # trailing comment\n");
  Write(dir / "targets/scale-decr.target", "0 0 -1 0\n");
  Write(dir / "targets/scale-incr.target", "0 0 3 0\n2 0 1 0\n");
  Write(dir / "importance.txt", "1\n0.5\n0.5\n0.1\n");
  Write(dir / "landmarks.json",
        R"({"landmarks": [{"ibug": 31, "vertex": 3},
            {"ibug": 9, "face": 0, "barycentric": [0.5, 0.25, 0.25]}]})");
  Write(dir / "model.json", R"({"format": "headfit-model/1", "units": "mm", "base_mesh": "base.obj",
    "up": "+y", "forward": "+z", "landmarks": "landmarks.json", "importance": "importance.txt",
    "params": [
      {"name": "width", "min": 0, "max": 2, "neutral": 0,
       "targets": [{"file": "targets/width.target"}]},
      {"name": "scale", "min": -1, "max": 3, "neutral": 0,
       "targets": [{"file": "targets/scale-decr.target", "side": "negative"},
                   {"file": "targets/scale-incr.target", "side": "positive"}]}]})");
  return dir;
}

TEST(MorphModelTest, EvaluatesHandComputedVertices) {
  const auto dir = MakeTinyModel("morph_eval");
  const auto model = LoadModel(dir);
  ASSERT_EQ(model->Kind(), "morph");
  ASSERT_EQ(model->NumParams(), 2);
  EXPECT_EQ(model->NumVertices(), 4);
  EXPECT_EQ(model->GetFaces().rows(), 4);
  EXPECT_NEAR(model->Frame().meters_per_unit, 0.001, kTol);
  // Neutral: width 0 (alpha 0), scale 0 (alpha 0.25) -> the base mesh.
  const Eigen::VectorXd neutral = model->NeutralAlpha();
  EXPECT_NEAR(neutral[1], 0.25, kTol);
  const Vertices base = model->Evaluate(neutral);
  EXPECT_NEAR(base(1, 0), 1.0, kTol);
  EXPECT_NEAR(base(0, 1), 0.0, kTol);

  // width alpha 0.5 -> v = 1: vertex 1 x += 2, vertex 3 z += 1.
  // scale alpha 0 -> v = -1: the negative target at |v| = 1.
  Eigen::VectorXd alpha(2);
  alpha << 0.5, 0.0;
  Vertices v = model->Evaluate(alpha);
  EXPECT_NEAR(v(1, 0), 3.0, kTol);
  EXPECT_NEAR(v(3, 2), 2.0, kTol);
  EXPECT_NEAR(v(0, 1), -1.0, kTol);
  EXPECT_NEAR(v(2, 1), 1.0, kTol);  // the positive target is off
  // scale alpha 1 -> v = 3: the positive target only, 3 times.
  alpha << 0.0, 1.0;
  v = model->Evaluate(alpha);
  EXPECT_NEAR(v(0, 1), 9.0, kTol);
  EXPECT_NEAR(v(2, 1), 1.0 + 3.0, kTol);

  EXPECT_EQ(model->Importance().size(), 4);
  EXPECT_NEAR(model->Importance()[3], 0.1, kTol);
  ASSERT_EQ(model->Landmarks().bindings.size(), 2u);
  const auto& b = model->Landmarks().bindings[1];
  const Eigen::Vector3d p = model->Landmarks().Position(b, base, model->GetFaces());
  // face 0 = (0, 2, 1): 0.5*v0 + 0.25*v2 + 0.25*v1
  EXPECT_NEAR(p.x(), 0.25, kTol);
  EXPECT_NEAR(p.y(), 0.25, kTol);
}

TEST(MorphModelTest, JacobianUsesTheRightHandPieceAtThePairKink) {
  const auto dir = MakeTinyModel("morph_jacobian");
  const auto model = LoadModel(dir);
  ASSERT_TRUE(model->HasJacobian());
  Eigen::VectorXd alpha(2);
  alpha << 0.3, 0.25;  // scale exactly at its kink (v = 0)
  const Eigen::MatrixXd j = Eigen::MatrixXd(model->Jacobian(alpha));
  ASSERT_EQ(j.rows(), 12);
  ASSERT_EQ(j.cols(), 2);
  EXPECT_NEAR(j(3 * 1 + 0, 0), 2.0 * 2.0, kTol);  // span 2 x dx 2
  EXPECT_NEAR(j(3 * 0 + 1, 1), 4.0 * 3.0, kTol);  // right piece: positive target
  alpha[1] = 0.1;
  const Eigen::MatrixXd left = Eigen::MatrixXd(model->Jacobian(alpha));
  EXPECT_NEAR(left(3 * 0 + 1, 1), 4.0 * 1.0, kTol);  // d|v|/dalpha = -4, delta -1
  EXPECT_NEAR(left(3 * 2 + 1, 1), 0.0, kTol);
}

// Loading must fail with an InputError whose message contains `expected`.
void ExpectLoadError(const std::filesystem::path& dir, const std::string& expected) {
  try {
    LoadModel(dir);
    FAIL() << "loading " << dir << " should fail with '" << expected << "'";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
  }
}

TEST(MorphModelTest, RejectsBadFilesNamingFileAndLine) {
  {
    const auto dir = MakeTinyModel("morph_missing_target");
    std::filesystem::remove(dir / "targets/width.target");
    ExpectLoadError(dir, "width.target does not exist");
  }
  {
    const auto dir = MakeTinyModel("morph_index_range");
    Write(dir / "targets/width.target", "1 2 0 0\n4 0 0 1\n");
    ExpectLoadError(dir, "width.target:2: vertex index 4 is out of range");
  }
  {
    const auto dir = MakeTinyModel("morph_nan");
    Write(dir / "targets/scale-incr.target", "# c\n0 0 nan 0\n");
    ExpectLoadError(dir, "scale-incr.target:2: 'nan' is not a finite number");
  }
  {
    const auto dir = MakeTinyModel("morph_fields");
    Write(dir / "targets/scale-incr.target", "0 0 3\n");
    ExpectLoadError(dir, "scale-incr.target:1: expected `vertex_index dx dy dz`");
  }
  {
    const auto dir = MakeTinyModel("morph_duplicate");
    std::string json = ReadFileToString(dir / "model.json");
    json.replace(json.find("\"scale\""), 7, "\"width\"");
    Write(dir / "model.json", json);
    ExpectLoadError(dir, "duplicate parameter name");
  }
  {
    const auto dir = MakeTinyModel("morph_importance_count");
    Write(dir / "importance.txt", "1\n1\n1\n");
    ExpectLoadError(dir, "importance.txt: has 3 values but the base mesh has 4 vertices");
  }
  {
    const auto dir = MakeTinyModel("morph_importance_nan");
    Write(dir / "importance.txt", "1\n1\nNaN\n1\n");
    ExpectLoadError(dir, "importance.txt:3:");
  }
  {
    const auto dir = MakeTinyModel("morph_vertex_count");
    std::string json = ReadFileToString(dir / "model.json");
    json.replace(json.find("\"units\""), 7, "\"vertices\": 5, \"units\"");
    Write(dir / "model.json", json);
    ExpectLoadError(dir, "\"vertices\" says 5");
  }
  {
    const auto dir = MakeTinyModel("morph_landmark_range");
    Write(dir / "landmarks.json", R"({"landmarks": [{"ibug": 31, "vertex": 9}]})");
    ExpectLoadError(dir, "landmarks[0]: vertex 9 is out of range");
  }
  {
    const auto dir = MakeTinyModel("morph_obj_line");
    Write(dir / "base.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 9\n");
    ExpectLoadError(dir, "base.obj");
  }
}

TEST(MorphModelTest, TargetFormatRoundTrips) {
  SparseDelta d{"x", {3, 0}, {Eigen::Vector3d(1.25, -0.0, 2e-7), Eigen::Vector3d(-3, 0, 1)}};
  const auto dir = testing::MakeTempDir("target_round_trip");
  Write(dir / "a.target", FormatTarget(d, "a comment\nsecond line"));
  const SparseDelta back = ReadTargetFile(dir / "a.target", 4);
  ASSERT_EQ(back.indices, d.indices);
  EXPECT_NEAR(back.offsets[0].x(), 1.25, kTol);
  EXPECT_NEAR(back.offsets[1].x(), -3.0, kTol);
  EXPECT_EQ(ReadFileToString(dir / "a.target").find("-0 "), std::string::npos);
}

TEST(LandmarksIoTest, MirrorTableIsAnInvolution) {
  for (int i = 1; i <= 68; ++i) EXPECT_EQ(IbugMirror(IbugMirror(i)), i) << i;
  EXPECT_EQ(IbugMirror(1), 17);
  EXPECT_EQ(IbugMirror(37), 46);
  EXPECT_EQ(IbugMirror(40), 43);
  EXPECT_EQ(IbugMirror(49), 55);
  EXPECT_EQ(IbugMirror(61), 65);
  EXPECT_EQ(IbugMirror(9), 9);
}

}  // namespace
}  // namespace headfit
