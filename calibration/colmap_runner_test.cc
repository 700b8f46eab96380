// COLMAP end to end on photos rendered here: a sphere with a solid noise
// texture seen from an arc of cameras, with 68 "landmarks" on its surface.
// Stands in for synth's head photos (see the synthetic-head test below).
#include "calibration/colmap_runner.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <chrono>
#include <cmath>
#include <random>

#include "calibration/reconstruction.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/mesh.h"
#include "core/testing.h"
#include "render/image_codec.h"

namespace headfit {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kSphereRadius = 100;  // "mm"
constexpr double kRigRadius = 420;
constexpr int kWidth = 640, kHeight = 480;
constexpr double kFocal = 700;
// Issue 6: camera centres within 1% of the rig radius, landmarks within 1%
// of the head height (here the sphere's diameter) after a similarity.
constexpr double kCentreTolerance = 0.01 * kRigRadius;
constexpr double kLandmarkTolerance = 0.01 * 2 * kSphereRadius;

// Smooth 3D value noise in [0, 1]: a lattice of random values, trilinear.
class SolidTexture {
 public:
  SolidTexture() {
    std::mt19937 rng(11);
    std::uniform_real_distribution<float> uniform(0, 1);
    for (auto& v : lattice_) v = uniform(rng);
  }
  double Sample(const Eigen::Vector3d& p) const {
    double value = 0, amplitude = 0.5, frequency = 0.12;
    for (int octave = 0; octave < 4; ++octave) {
      value += amplitude * Lattice(p * frequency);
      amplitude *= 0.5;
      frequency *= 2.1;
    }
    return value / 0.9375;
  }

 private:
  static constexpr int kSize = 64;
  double At(int x, int y, int z) const {
    auto wrap = [](int i) { return ((i % kSize) + kSize) % kSize; };
    return lattice_[(wrap(x) * kSize + wrap(y)) * kSize + wrap(z)];
  }
  double Lattice(const Eigen::Vector3d& p) const {
    const Eigen::Vector3d f = p.array().floor();
    const Eigen::Vector3d t = p - f;
    const int x = static_cast<int>(f.x()), y = static_cast<int>(f.y()), z = static_cast<int>(f.z());
    auto lerp = [](double a, double b, double s) { return a + (b - a) * s; };
    const double c00 = lerp(At(x, y, z), At(x + 1, y, z), t.x());
    const double c10 = lerp(At(x, y + 1, z), At(x + 1, y + 1, z), t.x());
    const double c01 = lerp(At(x, y, z + 1), At(x + 1, y, z + 1), t.x());
    const double c11 = lerp(At(x, y + 1, z + 1), At(x + 1, y + 1, z + 1), t.x());
    return lerp(lerp(c00, c10, t.y()), lerp(c01, c11, t.y()), t.z());
  }
  std::vector<float> lattice_ = std::vector<float>(kSize * kSize * kSize);
};

struct Scene {
  std::filesystem::path dir;
  ImageSet images;
  std::map<std::string, ImageLandmarks> landmarks;
  std::vector<Eigen::Vector3d> centres;
  std::vector<Eigen::Vector3d> landmarks3d;
};

Eigen::Matrix4d LookAtOrigin(const Eigen::Vector3d& centre) {
  const Eigen::Vector3d z = (-centre).normalized();
  const Eigen::Vector3d x = Eigen::Vector3d(0, 1, 0).cross(z).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d r;
  r << x.transpose(), y.transpose(), z.transpose();
  return MakeTransform(r, -r * centre);
}

Scene RenderScene(const std::string& name, int num_views, double arc_deg) {
  Scene scene;
  scene.dir = testing::MakeTempDir(name);
  scene.images.photos_dir = scene.dir;
  scene.images.image_dir = scene.dir;
  const SolidTexture texture;
  // Landmarks on the hemisphere facing the rig (z < 0), a 12 x 6 grid cut to 68.
  for (int i = 0; i < kNumLandmarks; ++i) {
    const double azimuth = (-50 + 100.0 * (i % 12) / 11) * kPi / 180;
    const double elevation = (-35 + 70.0 * (i / 12) / 5) * kPi / 180;
    scene.landmarks3d.push_back(kSphereRadius *
                                Eigen::Vector3d(std::sin(azimuth) * std::cos(elevation),
                                                std::sin(elevation),
                                                -std::cos(azimuth) * std::cos(elevation)));
  }
  CameraIntrinsics k;
  k.width = kWidth;
  k.height = kHeight;
  k.fx = k.fy = kFocal;
  k.cx = (kWidth - 1) / 2.0;
  k.cy = (kHeight - 1) / 2.0;
  for (int v = 0; v < num_views; ++v) {
    const double angle = (-arc_deg / 2 + arc_deg * v / (num_views - 1)) * kPi / 180;
    const Eigen::Vector3d centre(kRigRadius * std::sin(angle), -40 * std::cos(3 * angle),
                                 -kRigRadius * std::cos(angle));
    const Eigen::Matrix4d camera_from_world = LookAtOrigin(centre);
    const Eigen::Matrix3d world_from_camera = camera_from_world.topLeftCorner<3, 3>().transpose();
    cv::Mat image(kHeight, kWidth, CV_8UC3, cv::Scalar(0, 0, 0));
    for (int y = 0; y < kHeight; ++y) {
      for (int x = 0; x < kWidth; ++x) {
        const Eigen::Vector3d ray =
            (world_from_camera * Eigen::Vector3d((x - k.cx) / k.fx, (y - k.cy) / k.fy, 1))
                .normalized();
        // Ray-sphere: |c + t r|^2 = R^2.
        const double b = centre.dot(ray);
        const double disc = b * b - (centre.squaredNorm() - kSphereRadius * kSphereRadius);
        if (disc < 0) continue;
        const Eigen::Vector3d hit = centre + (-b - std::sqrt(disc)) * ray;
        const double value = texture.Sample(hit);
        const double g = std::clamp(255 * (value - 0.2) / 0.6, 0.0, 255.0);
        // Brightness carries the texture: SIFT sees grey levels only.
        image.at<cv::Vec3b>(y, x) = cv::Vec3b(0.7 * g + 30, g, 0.9 * g + 10);
      }
    }
    char file_name[32];
    std::snprintf(file_name, sizeof(file_name), "view_%03d.png", v);
    WriteImageAtomic(scene.dir / file_name, image);
    PhotoInfo photo;
    photo.name = file_name;
    photo.path = scene.dir / file_name;
    photo.width = kWidth;
    photo.height = kHeight;
    photo.focal_px = kFocal;
    scene.images.images.push_back(photo);
    scene.centres.push_back(centre);
    ImageLandmarks marks;
    marks.backend = "truth";
    for (int i = 0; i < kNumLandmarks; ++i) {
      const Eigen::Vector3d& p = scene.landmarks3d[i];
      if (p.dot(centre - p) <= 0) continue;  // back-facing
      const Eigen::Vector3d camera = (camera_from_world * p.homogeneous()).head<3>();
      marks.points[i] = Landmark2d{k.Project(camera), 1.0};
    }
    scene.landmarks[file_name] = marks;
    // Keep the truth for known-rig runs (not used in SfM mode).
    scene.images.images.back().intrinsics = k;
    scene.images.images.back().camera_from_world = camera_from_world;
  }
  return scene;
}

// The least-squares similarity mapping `from` onto `to` (Umeyama).
Eigen::Matrix4d BestSimilarity(const std::vector<Eigen::Vector3d>& from,
                               const std::vector<Eigen::Vector3d>& to) {
  Eigen::Matrix3Xd a(3, from.size()), b(3, to.size());
  for (size_t i = 0; i < from.size(); ++i) {
    a.col(i) = from[i];
    b.col(i) = to[i];
  }
  return Eigen::umeyama(a, b, true);
}

std::vector<Eigen::Vector3d> Centres(const Json& cameras, const Scene& scene) {
  std::vector<Eigen::Vector3d> centres;
  for (const auto& photo : scene.images.images) {
    const Json& c = cameras["images"][photo.name]["centre"];
    centres.emplace_back(c[0].get<double>(), c[1].get<double>(), c[2].get<double>());
  }
  return centres;
}

TEST(ColmapRunnerTest, MissingExecutableIsAClearError) {
  try {
    FindColmapExecutable("/nonexistent/colmap");
    FAIL();
  } catch (const StageError& error) {
    EXPECT_NE(std::string(error.what()).find("not found"), std::string::npos);
  }
  EXPECT_THROW(FindColmapExecutable("colmap-does-not-exist-xyz"), StageError);
}

TEST(ColmapRunnerTest, FailingCommandReportsStatus) {
  const auto colmap = FindColmapExecutable("colmap");
  try {
    RunColmap(colmap, "feature_extractor",
              {{"database_path", "/nonexistent/dir/db.db"}, {"image_path", "/nonexistent"}}, "x");
    FAIL();
  } catch (const StageError& error) {
    EXPECT_NE(std::string(error.what()).find("feature_extractor"), std::string::npos);
  }
}

TEST(ReconstructTest, SfmRegistersEveryViewOfARenderedScene) {
  Scene scene = RenderScene("sfm-scene", 8, 70);
  // SfM with known intrinsics (as synth's intrinsics.json gives them) but
  // unknown poses. With only an EXIF-like focal length COLMAP refines focal
  // and k1 together, which on this sphere drifts (f 700 -> 670, k1 0.08) and
  // bends the landmarks by up to 1.8% of its diameter.
  for (auto& photo : scene.images.images) photo.camera_from_world.reset();
  ReconstructOptions options;
  options.num_threads = 2;
  const auto start = std::chrono::steady_clock::now();
  const Json summary = Reconstruct(scene.images, scene.landmarks, options, scene.dir / "out");
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("sfm: %s\n total %.1f s\n", summary.dump().c_str(), seconds);
  const Json cameras = ReadJsonFile(scene.dir / "out" / "cameras.json");
  ASSERT_EQ(cameras["num_registered"], 8);
  EXPECT_EQ(cameras["mode"], "sfm");
  EXPECT_EQ(cameras["scale"]["method"], "free");
  EXPECT_LT(cameras["mean_reprojection_error"].get<double>(), 1.0);
  // The landmarks are exact here: the mapper ran again with them as tracks.
  EXPECT_EQ(summary["landmark_tracks"]["used"], true) << summary["landmark_tracks"].dump();

  const auto centres = Centres(cameras, scene);
  const Eigen::Matrix4d similarity = BestSimilarity(centres, scene.centres);
  double worst_centre = 0;
  for (size_t i = 0; i < centres.size(); ++i) {
    worst_centre =
        std::max(worst_centre,
                 ((similarity * centres[i].homogeneous()).head<3>() - scene.centres[i]).norm());
  }
  std::printf("sfm: worst camera centre error %.3f (tolerance %.3f)\n", worst_centre,
              kCentreTolerance);
  EXPECT_LT(worst_centre, kCentreTolerance);

  const Json marks = ReadJsonFile(scene.dir / "out" / "landmarks3d.json");
  std::vector<Eigen::Vector3d> landmarks, truth;
  for (int i = 0; i < kNumLandmarks; ++i) {
    const Json& xyz = marks["landmarks"][i]["xyz"];
    if (xyz.is_null()) continue;
    landmarks.emplace_back(xyz[0].get<double>(), xyz[1].get<double>(), xyz[2].get<double>());
    truth.push_back(scene.landmarks3d[i]);
  }
  EXPECT_EQ(landmarks.size(), static_cast<size_t>(kNumLandmarks));
  // Issue 6's 1 % of the head height, for the landmarks' shape after their
  // own similarity (the frame of a free-scale reconstruction is arbitrary;
  // calibrate places O on the landmarks themselves): measured 0.06-0.10,
  // asserted at a quarter of the tolerance. After the cameras' similarity
  // the figure also carries the errors of the cameras, 5-10x further from
  // the head: 0.96-2.2 run to run (COLMAP's mapper is not repeatable), so
  // it is held to 1.5x the tolerance only.
  const auto worst_after = [&](const Eigen::Matrix4d& t) {
    double worst = 0;
    for (size_t i = 0; i < landmarks.size(); ++i) {
      worst = std::max(worst, ((t * landmarks[i].homogeneous()).head<3>() - truth[i]).norm());
    }
    return worst;
  };
  const double worst_landmark = worst_after(BestSimilarity(landmarks, truth));
  std::printf(
      "sfm: %zu landmarks, worst error %.3f after their own similarity (tolerance %.3f), %.3f "
      "after the cameras'\n",
      landmarks.size(), worst_landmark, kLandmarkTolerance, worst_after(similarity));
  EXPECT_LT(worst_landmark, 0.25 * kLandmarkTolerance);
  EXPECT_LT(worst_after(similarity), 1.5 * kLandmarkTolerance);
  const Mesh cloud = ReadMesh(scene.dir / "out" / "points.ply");
  EXPECT_GT(cloud.num_vertices(), 500);
  EXPECT_TRUE(std::filesystem::exists(scene.dir / "out" / "colmap" / "masks" / "view_000.png.png"));
}

TEST(ReconstructTest, KnownRigTriangulatesMetricPoints) {
  const Scene scene = RenderScene("rig-scene", 6, 60);
  ReconstructOptions options;
  options.num_threads = 2;
  const auto start = std::chrono::steady_clock::now();
  const Json summary = Reconstruct(scene.images, scene.landmarks, options, scene.dir / "out");
  std::printf("rig: %s\n total %.1f s\n", summary.dump().c_str(),
              std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  EXPECT_TRUE(summary["two_view_tracks"].get<bool>());  // 6 photos
  const Json cameras = ReadJsonFile(scene.dir / "out" / "cameras.json");
  EXPECT_EQ(cameras["mode"], "known-rig");
  EXPECT_EQ(cameras["scale"]["method"], "rig");
  ASSERT_EQ(cameras["num_registered"], 6);
  // Poses are kept: the centres are the truth.
  const auto centres = Centres(cameras, scene);
  for (size_t i = 0; i < centres.size(); ++i) {
    EXPECT_NEAR((centres[i] - scene.centres[i]).norm(), 0, 1e-6);
  }
  // Points lie on the sphere.
  const Mesh cloud = ReadMesh(scene.dir / "out" / "points.ply");
  ASSERT_GT(cloud.num_vertices(), 500);
  std::vector<double> radii;
  for (int i = 0; i < cloud.num_vertices(); ++i) radii.push_back(cloud.vertices.row(i).norm());
  std::sort(radii.begin(), radii.end());
  EXPECT_NEAR(radii[radii.size() / 2], kSphereRadius, 0.005 * kSphereRadius);
  const Json marks = ReadJsonFile(scene.dir / "out" / "landmarks3d.json");
  for (int i = 0; i < kNumLandmarks; ++i) {
    const Json& xyz = marks["landmarks"][i]["xyz"];
    ASSERT_FALSE(xyz.is_null()) << i;
    const Eigen::Vector3d p(xyz[0].get<double>(), xyz[1].get<double>(), xyz[2].get<double>());
    EXPECT_NEAR((p - scene.landmarks3d[i]).norm(), 0, 0.01) << i;
  }
  // Without the points seen in only two photos, a 6-view ring has far fewer.
  options.two_view_tracks_max_photos = 0;
  const Json without = Reconstruct(scene.images, scene.landmarks, options, scene.dir / "out3");
  EXPECT_FALSE(without["two_view_tracks"].get<bool>());
  const int fewer = ReadMesh(scene.dir / "out3" / "points.ply").num_vertices();
  std::printf("rig: %d points with two-view tracks, %d without\n", cloud.num_vertices(), fewer);
  EXPECT_LT(fewer, 0.9 * cloud.num_vertices());
}

TEST(ReconstructTest, TooFewRegisteredIsAClearError) {
  const auto dir = testing::MakeTempDir("blank-scene");
  ImageSet set;
  set.photos_dir = dir;
  set.image_dir = dir;
  for (int v = 0; v < 3; ++v) {
    const std::string name = "blank_" + std::to_string(v) + ".png";
    WriteImageAtomic(dir / name, cv::Mat(120, 160, CV_8UC3, cv::Scalar(90, 90, 90)));
    PhotoInfo photo;
    photo.name = name;
    photo.path = dir / name;
    photo.width = 160;
    photo.height = 120;
    set.images.push_back(photo);
  }
  try {
    Reconstruct(set, {}, ReconstructOptions{}, dir / "out");
    FAIL();
  } catch (const StageError& error) {
    EXPECT_NE(std::string(error.what()).find("registered"), std::string::npos) << error.what();
  }
}

}  // namespace
}  // namespace headfit
