#include "render/camera.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <limits>
#include <string>

#include "core/error.h"

namespace headfit {
namespace {

Eigen::Matrix4d MakeSimilarity(double scale) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() =
      scale * Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, -2, 0.5).normalized()).toRotationMatrix();
  m.topRightCorner<3, 1>() = Eigen::Vector3d(10, -3, 250);
  return m;
}

// The InputError message `read` throws, or "" when it accepts.
template <class Read>
std::string InputErrorOf(Read read) {
  try {
    read();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

std::string SimilarityError(const nlohmann::json& json) {
  return InputErrorOf([&] {
    SimilarityFromJson(json, "work/calibrate/alignment.json", "world_from_model.matrix");
  });
}

TEST(SimilarityFromJsonTest, AcceptsAScaledRotationAndTranslation) {
  for (double scale : {1.0, 2.5, 1e-3, 400.0}) {
    const Eigen::Matrix4d m = MakeSimilarity(scale);
    const Eigen::Matrix4d read = SimilarityFromJson(MatrixToJson(m), "alignment.json", "matrix");
    EXPECT_EQ(read, m) << "scale " << scale;
  }
}

TEST(SimilarityFromJsonTest, RejectsShearNegativeScaleAndAProjectiveRow) {
  Eigen::Matrix4d shear = MakeSimilarity(2.0);
  shear(0, 1) += 0.05;
  Eigen::Matrix4d negative = MakeSimilarity(2.0);
  negative.topLeftCorner<3, 3>() *= -1.0;
  Eigen::Matrix4d mirrored = MakeSimilarity(2.0);
  mirrored.row(0) *= -1.0;
  Eigen::Matrix4d anisotropic = MakeSimilarity(1.0);
  anisotropic.col(2) *= 1.1;
  Eigen::Matrix4d zero = MakeSimilarity(1.0);
  zero.topLeftCorner<3, 3>().setZero();
  for (const Eigen::Matrix4d& m : {shear, negative, mirrored, anisotropic, zero}) {
    const std::string error = SimilarityError(MatrixToJson(m));
    EXPECT_NE(error.find("work/calibrate/alignment.json: world_from_model.matrix "
                         "is not a similarity transform"),
              std::string::npos)
        << error << "\n"
        << m;
  }
  Eigen::Matrix4d projective = MakeSimilarity(2.0);
  projective(3, 0) = 0.01;
  EXPECT_NE(SimilarityError(MatrixToJson(projective)).find("last row 0 0 0 1"), std::string::npos);
}

// What Similarity::ToJson writes, without the matrix.
nlohmann::json SimilarityParts(double scale, const Eigen::Matrix4d& m) {
  const Eigen::Matrix3d rotation = m.topLeftCorner<3, 3>() / scale;
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < 3; ++r) rows.push_back({rotation(r, 0), rotation(r, 1), rotation(r, 2)});
  return {{"scale", scale}, {"rotation", rows}, {"translation", {m(0, 3), m(1, 3), m(2, 3)}}};
}

std::string ObjectError(const nlohmann::json& json) {
  return InputErrorOf([&] { SimilarityFromObject(json, "work/fit/pose.json", "pose"); });
}

TEST(SimilarityFromObjectTest, ReadsScaleRotationTranslationOrTheMatrix) {
  const Eigen::Matrix4d m = MakeSimilarity(2.5);
  const nlohmann::json parts = SimilarityParts(2.5, m);
  EXPECT_LT((SimilarityFromObject(parts, "pose.json", "pose") - m).norm(), 1e-12);
  // With a matrix beside the parts (alignment.json), the matrix is read.
  nlohmann::json both = SimilarityParts(1.0, MakeSimilarity(1.0));
  both["matrix"] = MatrixToJson(m);
  EXPECT_EQ(SimilarityFromObject(both, "alignment.json", "world_from_model"), m);
}

TEST(SimilarityFromObjectTest, RejectsMissingPartsAndNonSimilaritiesNamingFileAndKey) {
  const Eigen::Matrix4d m = MakeSimilarity(2.0);
  nlohmann::json no_scale = SimilarityParts(2.0, m);
  no_scale.erase("scale");
  EXPECT_EQ(ObjectError(no_scale), "work/fit/pose.json: pose.scale must be a number");
  nlohmann::json short_rotation = SimilarityParts(2.0, m);
  short_rotation["rotation"].erase(2);
  EXPECT_EQ(ObjectError(short_rotation), "work/fit/pose.json: pose.rotation must be 3 rows");
  nlohmann::json text = SimilarityParts(2.0, m);
  text["rotation"][1][2] = "0";
  EXPECT_EQ(ObjectError(text), "work/fit/pose.json: pose.rotation must be 3 x 3 numbers");
  nlohmann::json no_translation = SimilarityParts(2.0, m);
  no_translation["translation"] = {1.0, 2.0};
  EXPECT_EQ(ObjectError(no_translation),
            "work/fit/pose.json: pose.translation must have 3 numbers");
  EXPECT_EQ(ObjectError(nlohmann::json::array()), "work/fit/pose.json: pose must be an object");
  // A negative scale mirrors; a sheared "rotation" is no rotation.
  nlohmann::json negative = SimilarityParts(2.0, m);
  negative["scale"] = -2.0;
  EXPECT_NE(ObjectError(negative).find("pose is not a similarity transform"), std::string::npos);
  nlohmann::json sheared = SimilarityParts(2.0, m);
  sheared["rotation"][0][1] = sheared["rotation"][0][1].get<double>() + 0.05;
  EXPECT_NE(ObjectError(sheared).find("pose is not a similarity transform"), std::string::npos);
}

TEST(SimilarityFromJsonTest, RejectsABadShapeNamingFileAndKey) {
  const std::string prefix = "work/calibrate/alignment.json: world_from_model.matrix";
  nlohmann::json rows = MatrixToJson(MakeSimilarity(2.0));
  EXPECT_EQ(SimilarityError(rows), "");

  nlohmann::json three_rows = rows;
  three_rows.erase(3);
  EXPECT_EQ(SimilarityError(three_rows), prefix + " must be a list of 4 rows");
  EXPECT_EQ(SimilarityError(nlohmann::json::object()), prefix + " must be a list of 4 rows");

  nlohmann::json short_row = rows;
  short_row[2].erase(3);
  EXPECT_EQ(SimilarityError(short_row), prefix + " row 2 must have 4 numbers");

  nlohmann::json text = rows;
  text[1][1] = "1";
  EXPECT_EQ(SimilarityError(text), prefix + " has a non-number");

  nlohmann::json infinite = rows;
  infinite[0][3] = std::numeric_limits<double>::infinity();
  EXPECT_EQ(SimilarityError(infinite), prefix + " is not finite");
}

TEST(MatrixFromJsonTest, StillInsistsOnARigidCameraFromWorld) {
  EXPECT_EQ(MatrixFromJson(MatrixToJson(MakeSimilarity(1.0)), "cam.json"), MakeSimilarity(1.0));
  try {
    MatrixFromJson(MatrixToJson(MakeSimilarity(2.0)), "cam.json");
    ADD_FAILURE() << "a scaled rotation was accepted as camera_from_world";
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "cam.json: camera_from_world is not a rigid transform");
  }
  try {
    MatrixFromJson(nlohmann::json::array(), "cam.json");
    ADD_FAILURE() << "an empty list was accepted";
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "cam.json: camera_from_world must be a list of 4 rows");
  }
}

}  // namespace
}  // namespace headfit
