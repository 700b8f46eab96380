// AppendColmapTracks and SetColmapCameraSharing on a database with COLMAP
// 3.8's tables (only those they touch).
#include <gtest/gtest.h>
#include <sqlite3.h>

#include <cstdint>
#include <vector>

#include "calibration/colmap_runner.h"
#include "core/error.h"
#include "core/testing.h"

namespace headfit {
namespace {

class Db {
 public:
  explicit Db(const std::filesystem::path& path) { sqlite3_open(path.c_str(), &db_); }
  ~Db() { sqlite3_close(db_); }
  void Exec(const std::string& sql) {
    ASSERT_EQ(sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, nullptr), SQLITE_OK)
        << sqlite3_errmsg(db_);
  }
  template <typename T>
  void Insert(const std::string& sql, int64_t id, int rows, int cols, const std::vector<T>& data) {
    sqlite3_stmt* statement = nullptr;
    sqlite3_prepare_v2(db_, sql.c_str(), -1, &statement, nullptr);
    sqlite3_bind_int64(statement, 1, id);
    sqlite3_bind_int(statement, 2, rows);
    sqlite3_bind_int(statement, 3, cols);
    sqlite3_bind_blob(statement, 4, data.data(), static_cast<int>(data.size() * sizeof(T)),
                      SQLITE_TRANSIENT);
    EXPECT_EQ(sqlite3_step(statement), SQLITE_DONE) << sqlite3_errmsg(db_);
    sqlite3_finalize(statement);
  }
  // rows, cols, config and the blob of one row; rows -1 when absent.
  template <typename T>
  std::vector<T> Read(const std::string& sql, int64_t id, int* rows, int* cols, int* config) {
    sqlite3_stmt* statement = nullptr;
    sqlite3_prepare_v2(db_, sql.c_str(), -1, &statement, nullptr);
    sqlite3_bind_int64(statement, 1, id);
    std::vector<T> data;
    *rows = -1;
    if (sqlite3_step(statement) == SQLITE_ROW) {
      *rows = sqlite3_column_int(statement, 0);
      *cols = sqlite3_column_int(statement, 1);
      *config = sqlite3_column_int(statement, 2);
      const auto* blob = static_cast<const T*>(sqlite3_column_blob(statement, 3));
      data.assign(blob, blob + sqlite3_column_bytes(statement, 3) / sizeof(T));
    }
    sqlite3_finalize(statement);
    return data;
  }

 private:
  sqlite3* db_ = nullptr;
};

// The two tables as COLMAP 3.8 creates them.
void CreateTables(Db* db) {
  db->Exec(
      "CREATE TABLE keypoints (image_id INTEGER PRIMARY KEY NOT NULL, rows INTEGER NOT NULL, "
      "cols INTEGER NOT NULL, data BLOB)");
  db->Exec(
      "CREATE TABLE two_view_geometries (pair_id INTEGER PRIMARY KEY NOT NULL, rows INTEGER "
      "NOT NULL, cols INTEGER NOT NULL, data BLOB, config INTEGER NOT NULL, F BLOB, E BLOB, "
      "H BLOB, qvec BLOB, tvec BLOB)");
}

TEST(ColmapTracksTest, AppendsKeypointsAndMatchesForEveryPairThatSeesAPoint) {
  const auto dir = testing::MakeTempDir("colmap-tracks");
  const auto path = dir / "database.db";
  {
    Db db(path);
    CreateTables(&db);
    // Images 1 and 2: two SIFT keypoints each (affine shape columns), one
    // verified match; image 3: one keypoint, no verified pair.
    const std::string keypoints = "INSERT INTO keypoints VALUES (?, ?, ?, ?)";
    db.Insert<float>(keypoints, 1, 2, 6, std::vector<float>(12, 7.0f));
    db.Insert<float>(keypoints, 2, 2, 6, std::vector<float>(12, 7.0f));
    db.Insert<float>(keypoints, 3, 1, 6, std::vector<float>(6, 7.0f));
    db.Insert<uint32_t>(
        "INSERT INTO two_view_geometries (pair_id, rows, cols, data, config) "
        "VALUES (?, ?, ?, ?, 2)",
        ColmapPairId(1, 2), 1, 2, std::vector<uint32_t>{0, 1});
  }
  // Point 0 in all three images, point 1 in images 1 and 3 only.
  std::map<int, std::vector<std::optional<Eigen::Vector2d>>> points;
  points[1] = {Eigen::Vector2d(10.5, 20.5), Eigen::Vector2d(30.5, 40.5)};
  points[2] = {Eigen::Vector2d(11.5, 21.5), std::nullopt};
  points[3] = {Eigen::Vector2d(12.5, 22.5), Eigen::Vector2d(32.5, 42.5)};
  const std::map<int, int> first = AppendColmapTracks(path, points);
  EXPECT_EQ(first, (std::map<int, int>{{1, 2}, {2, 2}, {3, 1}}));

  Db db(path);
  int rows = 0, cols = 0, config = 0;
  const std::string keypoints = "SELECT rows, cols, 0, data FROM keypoints WHERE image_id = ?";
  const std::vector<float> image1 = db.Read<float>(keypoints, 1, &rows, &cols, &config);
  ASSERT_EQ(rows, 4);
  ASSERT_EQ(image1.size(), 24u);
  EXPECT_EQ(image1[0], 7.0f);  // the SIFT keypoints stay
  // The added ones: position, then an identity affine shape.
  EXPECT_EQ(std::vector<float>(image1.begin() + 12, image1.begin() + 18),
            (std::vector<float>{10.5f, 20.5f, 1.0f, 0.0f, 0.0f, 1.0f}));
  EXPECT_EQ(image1[18], 30.5f);
  db.Read<float>(keypoints, 2, &rows, &cols, &config);
  EXPECT_EQ(rows, 4);  // an unseen point keeps its row: index t is point t everywhere

  const std::string pairs =
      "SELECT rows, cols, config, data FROM two_view_geometries WHERE pair_id = ?";
  EXPECT_EQ(db.Read<uint32_t>(pairs, ColmapPairId(1, 2), &rows, &cols, &config),
            (std::vector<uint32_t>{0, 1, 2, 2}));
  EXPECT_EQ(rows, 2);
  EXPECT_EQ(db.Read<uint32_t>(pairs, ColmapPairId(1, 3), &rows, &cols, &config),
            (std::vector<uint32_t>{2, 1, 3, 2}));
  EXPECT_EQ(config, 2);  // a new pair is a calibrated one
  EXPECT_EQ(db.Read<uint32_t>(pairs, ColmapPairId(2, 3), &rows, &cols, &config),
            (std::vector<uint32_t>{2, 1}));
}

TEST(ColmapTracksTest, MissingImageIsAStageError) {
  const auto dir = testing::MakeTempDir("colmap-tracks-missing");
  const auto path = dir / "database.db";
  {
    Db db(path);
    CreateTables(&db);
  }
  std::map<int, std::vector<std::optional<Eigen::Vector2d>>> points;
  points[5] = {Eigen::Vector2d(1, 2)};
  EXPECT_THROW(AppendColmapTracks(path, points), StageError);
}

// A newer COLMAP's database (3.9 moved the pose priors out of images) is
// refused by its schema version, naming the file, before anything is read
// or written; 3.8's own version is accepted.
TEST(ColmapDatabaseTest, SchemaNewerThanColmap38IsRefusedByName) {
  const auto dir = testing::MakeTempDir("colmap-schema");
  const auto path = dir / "database.db";
  {
    Db db(path);
    CreateTables(&db);
    db.Exec("PRAGMA user_version = 3900");
  }
  std::map<int, std::vector<std::optional<Eigen::Vector2d>>> points;
  points[1] = {Eigen::Vector2d(1, 2)};
  try {
    AppendColmapTracks(path, points);
    FAIL() << "expected StageError";
  } catch (const StageError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find(path.string()), std::string::npos) << message;
    EXPECT_NE(message.find("schema version 3900"), std::string::npos) << message;
    EXPECT_NE(message.find("3.6-3.8"), std::string::npos) << message;
  }
  {
    Db db(path);
    db.Exec("PRAGMA user_version = 3800");
  }
  try {
    AppendColmapTracks(path, points);
  } catch (const StageError& e) {
    EXPECT_EQ(std::string(e.what()).find("schema version"), std::string::npos) << e.what();
  }
}

// COLMAP 3.8's cameras and images tables (the columns the sharing reads).
void CreateCameraTables(Db* db) {
  db->Exec(
      "CREATE TABLE cameras (camera_id INTEGER PRIMARY KEY AUTOINCREMENT NOT NULL, model "
      "INTEGER NOT NULL, width INTEGER NOT NULL, height INTEGER NOT NULL, params BLOB, "
      "prior_focal_length INTEGER NOT NULL)");
  db->Exec(
      "CREATE TABLE images (image_id INTEGER PRIMARY KEY AUTOINCREMENT NOT NULL, name TEXT NOT "
      "NULL UNIQUE, camera_id INTEGER NOT NULL)");
}

// camera_id of each image, by image id; and the number of camera rows.
std::vector<int> CameraOfImages(const std::filesystem::path& path, int* num_cameras) {
  sqlite3* db = nullptr;
  sqlite3_open(path.c_str(), &db);
  std::vector<int> cameras;
  sqlite3_stmt* statement = nullptr;
  sqlite3_prepare_v2(db, "SELECT camera_id FROM images ORDER BY image_id", -1, &statement,
                     nullptr);
  while (sqlite3_step(statement) == SQLITE_ROW) cameras.push_back(sqlite3_column_int(statement, 0));
  sqlite3_finalize(statement);
  sqlite3_prepare_v2(db, "SELECT COUNT(*), COUNT(DISTINCT params) FROM cameras", -1, &statement,
                     nullptr);
  sqlite3_step(statement);
  *num_cameras = sqlite3_column_int(statement, 0);
  EXPECT_EQ(sqlite3_column_int(statement, 1), 1);  // the copies carry the same parameters
  sqlite3_finalize(statement);
  sqlite3_close(db);
  return cameras;
}

// A database with the cameras and images of the given VALUES lists.
std::filesystem::path CameraDatabase(const std::string& name, const std::string& cameras,
                                     const std::string& images) {
  const auto path = testing::MakeTempDir(name) / "database.db";
  Db db(path);
  CreateCameraTables(&db);
  db.Exec("INSERT INTO cameras VALUES " + cameras);
  db.Exec("INSERT INTO images VALUES " + images);
  return path;
}

TEST(ColmapCameraSharingTest, OnePerImageAndBackToOneShared) {
  const auto path = CameraDatabase("colmap-cameras", "(1, 2, 800, 600, x'0102', 1)",
                                   "(1, 'a.jpg', 1), (2, 'b.jpg', 1), (3, 'c.jpg', 1)");
  int num_cameras = 0;
  ASSERT_TRUE(SetColmapCameraSharing(path, /*shared=*/false));
  const std::vector<int> per_image = CameraOfImages(path, &num_cameras);
  ASSERT_EQ(per_image.size(), 3u);
  EXPECT_EQ(num_cameras, 3);
  EXPECT_EQ(per_image[0], 1);  // the first image keeps its camera
  EXPECT_NE(per_image[1], per_image[0]);
  EXPECT_NE(per_image[2], per_image[1]);
  EXPECT_NE(per_image[2], per_image[0]);

  ASSERT_TRUE(SetColmapCameraSharing(path, /*shared=*/true));
  EXPECT_EQ(CameraOfImages(path, &num_cameras), (std::vector<int>{1, 1, 1}));
  EXPECT_EQ(num_cameras, 1);  // the others are gone, not left unused
}

TEST(ColmapCameraSharingTest, PhotosOfDifferentSizesCannotShare) {
  const auto path =
      CameraDatabase("colmap-cameras-sizes", "(1, 2, 1000, 1000, x'01', 0), (2, 2, 998, 1000, x'01', 0)",
                     "(1, 'a.jpg', 1), (2, 'b.jpg', 2)");
  EXPECT_FALSE(SetColmapCameraSharing(path, /*shared=*/true));
  int num_cameras = 0;
  EXPECT_EQ(CameraOfImages(path, &num_cameras), (std::vector<int>{1, 2}));  // unchanged
  EXPECT_EQ(num_cameras, 2);
}

}  // namespace
}  // namespace headfit
