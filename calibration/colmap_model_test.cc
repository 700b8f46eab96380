#include "calibration/colmap_model.h"

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/file_util.h"
#include "core/testing.h"

namespace headfit {
namespace {

constexpr double kTight = 1e-9;

void WriteModel(const std::filesystem::path& dir, const std::string& cameras,
                const std::string& images, const std::string& points) {
  std::filesystem::create_directories(dir);
  WriteFileAtomic(dir / "cameras.txt", cameras);
  WriteFileAtomic(dir / "images.txt", images);
  WriteFileAtomic(dir / "points3D.txt", points);
}

// A 90 degree rotation about z as COLMAP writes it: qw = qz = sqrt(1/2).
const char kCameras[] =
    "# Camera list\n1 SIMPLE_RADIAL 640 480 500 320.5 240.5 0.01\n2 PINHOLE 100 80 90 91 50 40\n";
const char kImages[] =
    "# Image list\n"
    "1 0.70710678118654757 0 0 0.70710678118654757 1 2 3 1 view_000.png\n"
    "10 20 5 30.5 40.5 -1\n"
    "2 1 0 0 0 0 0 5 2 sub dir/view 1.png\n"
    "\n";
const char kPoints[] = "# Points\n5 0.5 1.5 2.5 255 128 0 0.75 1 0 2 3\n";

TEST(ColmapModelTest, ParsesTextModel) {
  const auto dir = testing::MakeTempDir("colmap-model");
  WriteModel(dir, kCameras, kImages, kPoints);
  const ColmapModel model = ReadColmapTextModel(dir);
  ASSERT_EQ(model.cameras.size(), 2u);
  ASSERT_EQ(model.images.size(), 2u);
  ASSERT_EQ(model.points.size(), 1u);
  EXPECT_EQ(model.cameras.at(1).model, "SIMPLE_RADIAL");
  const CameraIntrinsics k = IntrinsicsFromColmap(model.cameras.at(1));
  EXPECT_DOUBLE_EQ(k.fx, 500);
  EXPECT_DOUBLE_EQ(k.cx, 320);  // COLMAP's 0.5 pixel offset removed
  EXPECT_DOUBLE_EQ(k.k1, 0.01);
  const ColmapImage& image = model.images.at(1);
  EXPECT_EQ(image.name, "view_000.png");
  ASSERT_EQ(image.observations.size(), 2u);
  EXPECT_EQ(image.observations[0].point3d_id, 5);
  EXPECT_EQ(image.observations[1].point3d_id, -1);
  // cam_from_world: x_cam = R x_world + t with R = Rz(90): (1,0,0) -> (0,1,0).
  const Eigen::Matrix4d m = image.CameraFromWorld();
  EXPECT_NEAR((m * Eigen::Vector4d(1, 0, 0, 1) - Eigen::Vector4d(1, 3, 3, 1)).norm(), 0, kTight);
  EXPECT_NEAR((RigidInverse(m) * m - Eigen::Matrix4d::Identity()).norm(), 0, kTight);
  // The camera centre maps to the camera origin.
  const Eigen::Vector3d c = image.Centre();
  EXPECT_NEAR((m * c.homogeneous()).head<3>().norm(), 0, kTight);
  EXPECT_EQ(model.images.at(2).name, "sub dir/view 1.png");
  EXPECT_TRUE(model.images.at(2).observations.empty());
  EXPECT_EQ(model.FindImage("view_000.png"), &model.images.at(1));
  EXPECT_EQ(model.FindImage("nope.png"), nullptr);
  const ColmapPoint3D& point = model.points.at(5);
  EXPECT_EQ(point.track.size(), 2u);
  EXPECT_EQ(point.rgb.x(), 255);
  EXPECT_DOUBLE_EQ(model.MeanReprojectionError(), 0.75);
}

TEST(ColmapModelTest, WriteReadRoundTrip) {
  const auto dir = testing::MakeTempDir("colmap-roundtrip");
  WriteModel(dir, kCameras, kImages, kPoints);
  const ColmapModel model = ReadColmapTextModel(dir);
  WriteColmapTextModel(dir / "copy", model);
  const ColmapModel copy = ReadColmapTextModel(dir / "copy");
  ASSERT_EQ(copy.images.size(), model.images.size());
  for (const auto& [id, image] : model.images) {
    EXPECT_NEAR((copy.images.at(id).CameraFromWorld() - image.CameraFromWorld()).norm(), 0, kTight);
    EXPECT_EQ(copy.images.at(id).observations.size(), image.observations.size());
  }
  EXPECT_EQ(copy.cameras.at(2).params, model.cameras.at(2).params);
  EXPECT_EQ(copy.points.at(5).track, model.points.at(5).track);
}

TEST(ColmapModelTest, SetCameraFromWorldRoundTrip) {
  ColmapImage image;
  const Eigen::Matrix3d r =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const Eigen::Matrix4d m = MakeTransform(r, Eigen::Vector3d(4, -5, 6));
  image.SetCameraFromWorld(m);
  EXPECT_NEAR((image.CameraFromWorld() - m).norm(), 0, kTight);
}

TEST(ColmapModelTest, ErrorsNameFileAndLine) {
  const auto dir = testing::MakeTempDir("colmap-bad");
  WriteModel(dir, "1 PINHOLE 10 10 1 1 5 5\n", "1 1 0 0 0 0 0 0 7 a.png\n\n", "");
  try {
    ReadColmapTextModel(dir);
    FAIL();
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("images.txt:1"), std::string::npos) << error.what();
  }
  WriteModel(dir, "1 PINHOLE ten 10 1 1 5 5\n", "", "");
  EXPECT_THROW(ReadColmapTextModel(dir), InputError);
  WriteModel(dir, "1 PINHOLE 10 10 1 1 5 5\n", "1 2 0 0 0 0 0 0 1 a.png\n\n", "");
  EXPECT_THROW(ReadColmapTextModel(dir), InputError);  // non-unit quaternion
  WriteModel(dir, "1 PINHOLE 10 10 1 1 5 5\n", "", "3 1 2 x\n");
  EXPECT_THROW(ReadColmapTextModel(dir), InputError);
  EXPECT_THROW(ReadColmapTextModel(dir / "missing"), InputError);
  ColmapCamera fisheye{1, "OPENCV_FISHEYE", 10, 10, {1, 1, 5, 5, 0, 0, 0, 0}};
  EXPECT_THROW(fisheye.RawIntrinsics(), InputError);
  ColmapCamera short_params{1, "PINHOLE", 10, 10, {1, 1, 5}};
  EXPECT_THROW(short_params.RawIntrinsics(), InputError);
}

TEST(CameraIntrinsicsTest, UnprojectInvertsDistortedProjection) {
  CameraIntrinsics k;
  k.fx = 800;
  k.fy = 820;
  k.cx = 320;
  k.cy = 240;
  k.k1 = -0.1;
  k.k2 = 0.02;
  k.p1 = 0.001;
  k.p2 = -0.002;
  for (const Eigen::Vector3d& point :
       {Eigen::Vector3d(0.1, -0.2, 1.0), Eigen::Vector3d(-0.3, 0.2, 2.0)}) {
    const Eigen::Vector2d pixel = k.Project(point);
    EXPECT_NEAR((k.Unproject(pixel) - point.head<2>() / point.z()).norm(), 0, 1e-10);
  }
  const ColmapCamera camera = PinholeToColmap(3, k);
  EXPECT_EQ(camera.model, "OPENCV");
  const CameraIntrinsics back = IntrinsicsFromColmap(camera);
  EXPECT_DOUBLE_EQ(back.cx, k.cx);
  EXPECT_DOUBLE_EQ(back.k2, k.k2);
}

}  // namespace
}  // namespace headfit
