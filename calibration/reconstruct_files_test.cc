#include "calibration/reconstruct_files.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "core/error.h"
#include "core/file_util.h"
#include "core/testing.h"

namespace headfit {
namespace {

using testing::HasAll;
using testing::InputErrorOf;

CamerasFile SomeCameras() {
  CamerasFile file;
  file.mode = "sfm";
  CameraEntry a;
  a.registered = true;
  a.width = 640;
  a.height = 480;
  a.fx = 1000.25;
  a.fy = 1001.5;
  a.cx = 319.5;
  a.cy = 239.5;
  a.k1 = -0.1;
  a.p2 = 1e-4;
  a.camera_from_world << 0, 0, 1, 0.1, 0, 1, 0, -0.2, -1, 0, 0, 300.0 / 7.0, 0, 0, 0, 1;
  a.centre = Eigen::Vector3d(300.0 / 7.0, 0.2, 0.1);
  a.colmap_camera_model = "SIMPLE_RADIAL";
  a.colmap_camera_id = 1;
  a.num_observations = 1234;
  file.images["a.jpg"] = a;
  file.images["b.jpg"] = CameraEntry{};
  file.num_images = 2;
  file.num_registered = 1;
  file.unregistered = {"b.jpg"};
  file.num_points = 5000;
  file.mean_reprojection_error = 0.123456789;
  file.landmark_tracks = {{"used", true}, {"median_error_px", 1.5}};
  file.camera_sharing = {{"option", "auto"}, {"single_camera", true}, {"reason", "one size"}};
  file.scale = {{"method", "ipd"}, {"scale", 12.5}, {"metric", true}, {"units", "mm"}};
  file.colmap_model = "/w/reconstruct/colmap/sparse/0";
  return file;
}

Landmarks3dFile SomeLandmarks3d() {
  Landmarks3dFile file;
  file.units = "mm";
  file.median_error_px_as_detected = 2.25;
  for (int k = 0; k < 68; ++k) {
    Landmark3dEntry e;
    e.ibug = k + 1;
    if (k % 5 == 0) {
      e.failure = "seen in one registered view";
      e.views = {"a.jpg"};
    } else {
      e.xyz = Eigen::Vector3d(k / 3.0, -k, 0.5 * k);
      e.views = {"a.jpg", "c.jpg"};
      e.rejected_views =
          k % 7 == 0 ? std::vector<std::string>{"b.jpg"} : std::vector<std::string>{};
      e.num_views = 2;
      e.reprojection_error_px = 0.1 * k;
      ++file.num_triangulated;
    }
    file.landmarks.push_back(e);
  }
  return file;
}

TEST(CamerasFileTest, RoundTrips) {
  const auto dir = testing::MakeTempDir("cameras_file");
  const CamerasFile file = SomeCameras();
  WriteCamerasFile(dir / "cameras.json", file);
  const CamerasFile back = ReadCamerasFile(dir / "cameras.json");
  EXPECT_EQ(back, file);
  EXPECT_TRUE(back.Metric());
  // Written again, the bytes do not change (a leave-one-out fold rewrites it).
  WriteCamerasFile(dir / "again.json", back);
  EXPECT_EQ(ReadFileToString(dir / "again.json"), ReadFileToString(dir / "cameras.json"));
}

// The keys and values reconstruct wrote before the typed writer, built here
// as its code built them: existing workspaces hold exactly these.
TEST(CamerasFileTest, WritesTheSameBytesAsTheFormerHandWrittenJson) {
  const auto dir = testing::MakeTempDir("cameras_bytes");
  CamerasFile file = SomeCameras();
  file.mean_reprojection_error = std::numeric_limits<double>::quiet_NaN();  // no points
  const CameraEntry& a = file.images["a.jpg"];
  Json rows = Json::array();
  for (int r = 0; r < 4; ++r) {
    rows.push_back({a.camera_from_world(r, 0), a.camera_from_world(r, 1), a.camera_from_world(r, 2),
                    a.camera_from_world(r, 3)});
  }
  const Json images = {{"a.jpg",
                        {{"registered", true},
                         {"width", a.width},
                         {"height", a.height},
                         {"fx", a.fx},
                         {"fy", a.fy},
                         {"cx", a.cx},
                         {"cy", a.cy},
                         {"distortion", {{"k1", a.k1}, {"k2", a.k2}, {"p1", a.p1}, {"p2", a.p2}}},
                         {"colmap_camera_model", "SIMPLE_RADIAL"},
                         {"colmap_camera_id", 1},
                         {"camera_from_world", rows},
                         {"centre", {a.centre.x(), a.centre.y(), a.centre.z()}},
                         {"num_observations", size_t{1234}}}},
                       {"b.jpg", {{"registered", false}}}};
  const Json former = {{"format", "headfit-cameras/1"},
                       {"pixel_convention", "0-based pixel centres (COLMAP's cx, cy minus 0.5)"},
                       {"mode", "sfm"},
                       {"images", images},
                       {"num_images", 2},
                       {"num_registered", 1},
                       {"unregistered", std::vector<std::string>{"b.jpg"}},
                       {"num_points", size_t{5000}},
                       {"mean_reprojection_error", file.mean_reprojection_error},
                       {"landmark_tracks", file.landmark_tracks},
                       {"camera_sharing", file.camera_sharing},
                       {"scale", file.scale},
                       {"colmap_model", file.colmap_model}};
  WriteCamerasFile(dir / "cameras.json", file);
  EXPECT_EQ(ReadFileToString(dir / "cameras.json"), former.dump(2) + "\n");
  // ... and such a file reads back (NaN stays NaN, written as null).
  WriteJsonFile(dir / "former.json", former);
  EXPECT_EQ(ReadCamerasFile(dir / "former.json"), file);
}

TEST(CamerasFileTest, RejectsAnotherKindOfFileAndNewerVersions) {
  const auto dir = testing::MakeTempDir("cameras_tags");
  Json json = CamerasFileToJson(SomeCameras());
  json["format"] = "headfit-landmarks3d/1";
  WriteJsonFile(dir / "other.json", json);
  EXPECT_TRUE(HasAll(InputErrorOf([&] { ReadCamerasFile(dir / "other.json"); }),
                     {"other.json", "\"headfit-landmarks3d/1\"", "\"headfit-cameras/1\""}));
  json["format"] = "headfit-cameras/2";
  WriteJsonFile(dir / "newer.json", json);
  EXPECT_TRUE(HasAll(InputErrorOf([&] { ReadCamerasFile(dir / "newer.json"); }),
                     {"newer.json", "\"headfit-cameras/2\"", "version 2", "up to version 1"}));
  json.erase("format");
  WriteJsonFile(dir / "untagged.json", json);
  EXPECT_TRUE(HasAll(InputErrorOf([&] { ReadCamerasFile(dir / "untagged.json"); }),
                     {"untagged.json", "no \"format\"", "headfit-cameras/1"}));
}

TEST(CamerasFileTest, RejectsMissingOrBadFieldsNamingThem) {
  const auto dir = testing::MakeTempDir("cameras_fields");
  const Json good = CamerasFileToJson(SomeCameras());
  for (const char* key : {"registered", "width", "fx", "cy", "camera_from_world"}) {
    Json json = good;
    json["images"]["a.jpg"].erase(key);
    WriteJsonFile(dir / "cameras.json", json);
    EXPECT_TRUE(HasAll(InputErrorOf([&] { ReadCamerasFile(dir / "cameras.json"); }),
                       {"cameras.json", "image 'a.jpg'", "missing required field",
                        (std::string("\"") + key + "\"").c_str()}))
        << key;
  }
  Json json = good;
  json.erase("images");
  WriteJsonFile(dir / "cameras.json", json);
  EXPECT_TRUE(HasAll(InputErrorOf([&] { ReadCamerasFile(dir / "cameras.json"); }),
                     {"cameras.json", "missing required field \"images\""}));
  json = good;
  json["images"]["a.jpg"]["fx"] = -3.0;
  WriteJsonFile(dir / "cameras.json", json);
  EXPECT_TRUE(HasAll(InputErrorOf([&] { ReadCamerasFile(dir / "cameras.json"); }),
                     {"image 'a.jpg'", "intrinsics"}));
  json = good;
  json["images"]["a.jpg"]["camera_from_world"][2] = {0, 1};
  WriteJsonFile(dir / "cameras.json", json);
  EXPECT_TRUE(HasAll(InputErrorOf([&] { ReadCamerasFile(dir / "cameras.json"); }),
                     {"image 'a.jpg'", "camera_from_world row 2"}));
  json = good;
  json["images"]["a.jpg"]["fy"] = "1000";
  WriteJsonFile(dir / "cameras.json", json);
  EXPECT_TRUE(HasAll(InputErrorOf([&] { ReadCamerasFile(dir / "cameras.json"); }),
                     {"image 'a.jpg'", "\"fy\" must be a number"}));
}

TEST(CamerasFileTest, DiagnosticsAreOptionalAndTheCentreIsDerived) {
  const auto dir = testing::MakeTempDir("cameras_minimal");
  Eigen::Matrix4d pose = Eigen::Matrix4d::Identity();
  pose(2, 3) = 5;
  WriteJsonFile(
      dir / "cameras.json",
      Json{{"format", "headfit-cameras/1"},
           {"images",
            {{"a.jpg",
              {{"registered", true},
               {"width", 64},
               {"height", 48},
               {"fx", 100},
               {"fy", 100},
               {"cx", 32},
               {"cy", 24},
               {"camera_from_world", {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 5}, {0, 0, 0, 1}}}}}}},
           {"scale", {{"method", "free"}}}});
  const CamerasFile file = ReadCamerasFile(dir / "cameras.json");
  ASSERT_EQ(file.images.size(), 1u);
  const CameraEntry& a = file.images.at("a.jpg");
  EXPECT_EQ(a.camera_from_world, pose);
  EXPECT_EQ(a.centre, Eigen::Vector3d(0, 0, -5));
  EXPECT_EQ(a.k1, 0.0);
  EXPECT_FALSE(a.num_observations.has_value());
  EXPECT_EQ(file.num_registered, 1);
  EXPECT_FALSE(file.Metric());
}

TEST(Landmarks3dFileTest, RoundTripsWithTheFormerKeys) {
  const auto dir = testing::MakeTempDir("landmarks3d_file");
  const Landmarks3dFile file = SomeLandmarks3d();
  WriteLandmarks3dFile(dir / "landmarks3d.json", file);
  const Landmarks3dFile back = ReadLandmarks3dFile(dir / "landmarks3d.json");
  EXPECT_EQ(back, file);
  const auto positions = back.Positions();
  ASSERT_EQ(positions.size(), 68u);
  EXPECT_FALSE(positions[0].has_value());
  EXPECT_EQ(*positions[1], Eigen::Vector3d(1 / 3.0, -1, 0.5));

  // The entries as reconstruct wrote them by hand before.
  const Json json = ReadJsonFile(dir / "landmarks3d.json");
  EXPECT_EQ(json["format"], "headfit-landmarks3d/1");
  EXPECT_EQ(json["scheme"], "ibug68");
  EXPECT_EQ(json["units"], "mm");
  EXPECT_EQ(json["num_triangulated"], file.num_triangulated);
  EXPECT_EQ(json["median_error_px_as_detected"], 2.25);
  EXPECT_EQ(json["landmarks"][0], (Json{{"index", 0},
                                        {"ibug", 1},
                                        {"num_views", 0},
                                        {"views", {"a.jpg"}},
                                        {"rejected_views", Json::array()},
                                        {"reprojection_error_px", nullptr},
                                        {"xyz", nullptr},
                                        {"failure", "seen in one registered view"}}));
  EXPECT_EQ(json["landmarks"][7], (Json{{"index", 7},
                                        {"ibug", 8},
                                        {"num_views", 2},
                                        {"views", {"a.jpg", "c.jpg"}},
                                        {"rejected_views", {"b.jpg"}},
                                        {"reprojection_error_px", 0.1 * 7},
                                        {"xyz", {7 / 3.0, -7.0, 3.5}}}));
  WriteLandmarks3dFile(dir / "again.json", back);
  EXPECT_EQ(ReadFileToString(dir / "again.json"), ReadFileToString(dir / "landmarks3d.json"));
}

TEST(Landmarks3dFileTest, RejectsAnotherKindOfFileAndNewerVersions) {
  const auto dir = testing::MakeTempDir("landmarks3d_tags");
  WriteLandmarks3dFile(dir / "good.json", SomeLandmarks3d());
  Json json = ReadJsonFile(dir / "good.json");
  json["format"] = "headfit-landmarks/1";  // the 2D landmarks' or a model binding's tag
  WriteJsonFile(dir / "other.json", json);
  EXPECT_TRUE(HasAll(InputErrorOf([&] { ReadLandmarks3dFile(dir / "other.json"); }),
                     {"other.json", "\"headfit-landmarks/1\"", "\"headfit-landmarks3d/1\""}));
  json["format"] = "headfit-landmarks3d/7";
  WriteJsonFile(dir / "newer.json", json);
  EXPECT_TRUE(HasAll(InputErrorOf([&] { ReadLandmarks3dFile(dir / "newer.json"); }),
                     {"newer.json", "\"headfit-landmarks3d/7\"", "up to version 1"}));
}

TEST(Landmarks3dFileTest, RejectsMissingOrBadFieldsNamingThem) {
  const auto dir = testing::MakeTempDir("landmarks3d_fields");
  WriteLandmarks3dFile(dir / "good.json", SomeLandmarks3d());
  const Json good = ReadJsonFile(dir / "good.json");
  for (const char* key : {"ibug", "xyz"}) {
    Json json = good;
    json["landmarks"][3].erase(key);
    WriteJsonFile(dir / "l.json", json);
    EXPECT_TRUE(HasAll(InputErrorOf([&] { ReadLandmarks3dFile(dir / "l.json"); }),
                       {"l.json", "landmark 3", "missing required field",
                        (std::string("\"") + key + "\"").c_str()}))
        << key;
  }
  Json json = good;
  json.erase("landmarks");
  WriteJsonFile(dir / "l.json", json);
  EXPECT_TRUE(HasAll(InputErrorOf([&] { ReadLandmarks3dFile(dir / "l.json"); }),
                     {"l.json", "missing required field \"landmarks\""}));
  json = good;
  json["landmarks"][4]["ibug"] = 69;
  WriteJsonFile(dir / "l.json", json);
  EXPECT_TRUE(HasAll(InputErrorOf([&] { ReadLandmarks3dFile(dir / "l.json"); }),
                     {"landmark 4", "69", "outside 1..68"}));
  json = good;
  json["landmarks"][4]["ibug"] = 3;
  WriteJsonFile(dir / "l.json", json);
  EXPECT_TRUE(HasAll(InputErrorOf([&] { ReadLandmarks3dFile(dir / "l.json"); }),
                     {"landmark 4", "iBUG 3 twice"}));
  json = good;
  json["landmarks"][4]["xyz"] = {1, 2};
  WriteJsonFile(dir / "l.json", json);
  EXPECT_TRUE(HasAll(InputErrorOf([&] { ReadLandmarks3dFile(dir / "l.json"); }),
                     {"landmark 4", "\"xyz\" must be 3 numbers"}));
}

// One figure per triangulated landmark; the larger middle one of an even
// count, as every median of the pipeline.
TEST(LandmarkQualityTest, TriangulationErrorIsTheUpperMedianOverTriangulatedLandmarks) {
  Landmarks3dFile file;
  for (const double error : {4.0, 1.0, 3.0, 2.0}) {
    Landmark3dEntry entry;
    entry.ibug = static_cast<int>(file.landmarks.size()) + 1;
    entry.xyz = Eigen::Vector3d::Zero();
    entry.reprojection_error_px = error;
    file.landmarks.push_back(entry);
  }
  Landmark3dEntry missing;
  missing.ibug = 5;
  file.landmarks.push_back(missing);
  EXPECT_EQ(MedianLandmarkTriangulationErrorPx(file), 3.0);
  EXPECT_EQ(MedianLandmarkTriangulationErrorPx({2.0, 9.0, 1.0}), 2.0);
  EXPECT_FALSE(MedianLandmarkTriangulationErrorPx(Landmarks3dFile{}));
}

}  // namespace
}  // namespace headfit
