// MatchColmapDatabase on a database with COLMAP 3.8's tables, two images
// whose features correspond under a known epipolar geometry.
#include "calibration/feature_matching.h"

#include <gtest/gtest.h>
#include <sqlite3.h>

#include <algorithm>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "calibration/colmap_runner.h"
#include "core/testing.h"

namespace headfit {
namespace {

void Exec(sqlite3* db, const std::string& sql) {
  ASSERT_EQ(sqlite3_exec(db, sql.c_str(), nullptr, nullptr, nullptr), SQLITE_OK)
      << sqlite3_errmsg(db);
}

template <typename T>
void InsertBlob(sqlite3* db, const std::string& table, int id, int rows, int cols,
                const std::vector<T>& data) {
  sqlite3_stmt* statement = nullptr;
  sqlite3_prepare_v2(db, ("INSERT INTO " + table + " VALUES (?, ?, ?, ?)").c_str(), -1,
                     &statement, nullptr);
  sqlite3_bind_int(statement, 1, id);
  sqlite3_bind_int(statement, 2, rows);
  sqlite3_bind_int(statement, 3, cols);
  sqlite3_bind_blob(statement, 4, data.data(), static_cast<int>(data.size() * sizeof(T)),
                    SQLITE_TRANSIENT);
  EXPECT_EQ(sqlite3_step(statement), SQLITE_DONE) << sqlite3_errmsg(db);
  sqlite3_finalize(statement);
}

// Image 2 sees image 1's first `kTrue` features moved along their rows (a
// camera translated sideways: epipolar lines are the image rows), with
// slightly disturbed descriptors, in shuffled order; its other features copy
// descriptors of image 1 at positions off their epipolar lines.
constexpr int kTrue = 120;
constexpr int kWrong = 30;

std::filesystem::path MakeDatabase(const std::string& name, std::vector<int>* true_partner) {
  const auto path = testing::MakeTempDir(name) / "database.db";
  sqlite3* db = nullptr;
  sqlite3_open(path.c_str(), &db);
  Exec(db, "CREATE TABLE images (image_id INTEGER PRIMARY KEY, name TEXT, camera_id INTEGER)");
  Exec(db, "CREATE TABLE keypoints (image_id INTEGER PRIMARY KEY NOT NULL, rows INTEGER NOT NULL, "
           "cols INTEGER NOT NULL, data BLOB)");
  Exec(db, "CREATE TABLE descriptors (image_id INTEGER PRIMARY KEY NOT NULL, rows INTEGER NOT "
           "NULL, cols INTEGER NOT NULL, data BLOB)");
  Exec(db, "CREATE TABLE matches (pair_id INTEGER PRIMARY KEY NOT NULL, rows INTEGER NOT NULL, "
           "cols INTEGER NOT NULL, data BLOB)");
  Exec(db, "CREATE TABLE two_view_geometries (pair_id INTEGER PRIMARY KEY NOT NULL, rows INTEGER "
           "NOT NULL, cols INTEGER NOT NULL, data BLOB, config INTEGER NOT NULL, F BLOB, E BLOB, "
           "H BLOB, qvec BLOB, tvec BLOB)");
  Exec(db, "INSERT INTO images VALUES (1, 'a.png', 1), (2, 'b.png', 1)");
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> coordinate(20.0f, 600.0f);
  std::uniform_int_distribution<int> byte(0, 255);
  std::uniform_int_distribution<int> jitter(-3, 3);
  const int n1 = kTrue + kWrong;
  std::vector<float> keypoints1, keypoints2;
  std::vector<uint8_t> descriptors1(static_cast<size_t>(n1) * 128), descriptors2;
  for (auto& d : descriptors1) d = static_cast<uint8_t>(byte(rng));
  for (int i = 0; i < n1; ++i) {
    keypoints1.insert(keypoints1.end(), {coordinate(rng), coordinate(rng), 1.0f, 0.0f});
  }
  // Image 2: a shuffled copy of image 1's features.
  std::vector<int> order(n1);
  for (int i = 0; i < n1; ++i) order[i] = i;
  std::shuffle(order.begin(), order.end(), rng);
  true_partner->assign(n1, -1);
  for (int row = 0; row < n1; ++row) {
    const int i = order[row];
    const float x = keypoints1[4 * i], y = keypoints1[4 * i + 1];
    if (i < kTrue) {
      keypoints2.insert(keypoints2.end(), {x - 5.0f - 40.0f * (i % 7), y, 1.0f, 0.0f});
      (*true_partner)[i] = row;
    } else {
      keypoints2.insert(keypoints2.end(), {coordinate(rng), coordinate(rng), 1.0f, 0.0f});
    }
    for (int k = 0; k < 128; ++k) {
      descriptors2.push_back(static_cast<uint8_t>(
          std::clamp(int(descriptors1[static_cast<size_t>(i) * 128 + k]) + jitter(rng), 0, 255)));
    }
  }
  InsertBlob(db, "keypoints", 1, n1, 4, keypoints1);
  InsertBlob(db, "keypoints", 2, n1, 4, keypoints2);
  InsertBlob(db, "descriptors", 1, n1, 128, descriptors1);
  InsertBlob(db, "descriptors", 2, n1, 128, descriptors2);
  sqlite3_close(db);
  return path;
}

// (rows, data) of one table's row for the pair (1, 2).
std::pair<int, std::vector<uint32_t>> PairRow(const std::filesystem::path& path,
                                              const std::string& table) {
  sqlite3* db = nullptr;
  sqlite3_open(path.c_str(), &db);
  sqlite3_stmt* statement = nullptr;
  sqlite3_prepare_v2(db, ("SELECT rows, data FROM " + table + " WHERE pair_id = ?").c_str(), -1,
                     &statement, nullptr);
  sqlite3_bind_int64(statement, 1, ColmapPairId(1, 2));
  std::pair<int, std::vector<uint32_t>> row{-1, {}};
  if (sqlite3_step(statement) == SQLITE_ROW) {
    row.first = sqlite3_column_int(statement, 0);
    const auto* data = static_cast<const uint32_t*>(sqlite3_column_blob(statement, 1));
    row.second.assign(data, data + 2 * row.first);
  }
  sqlite3_finalize(statement);
  sqlite3_close(db);
  return row;
}

TEST(FeatureMatchingTest, VerifiedMatchesAreTheTrueCorrespondences) {
  std::vector<int> partner;
  const auto path = MakeDatabase("feature-matching", &partner);
  FeatureMatchingOptions options;
  const nlohmann::json summary = MatchColmapDatabase(path, options);
  EXPECT_EQ(summary["pairs"], 1);
  EXPECT_EQ(summary["verified_pairs"], 1);
  const auto [raw_rows, raw] = PairRow(path, "matches");
  const auto [rows, verified] = PairRow(path, "two_view_geometries");
  // Every feature finds its copy by descriptor; only the true ones lie on
  // their epipolar line.
  EXPECT_EQ(raw_rows, kTrue + kWrong);
  EXPECT_GE(rows, kTrue - 2);
  int wrong = 0;
  for (int k = 0; k < rows; ++k) wrong += partner[verified[2 * k]] != int(verified[2 * k + 1]);
  EXPECT_LE(wrong, 2) << "verified matches off their epipolar line";
}

TEST(FeatureMatchingTest, RepeatableWhateverTheThreadCount) {
  std::vector<int> partner;
  const auto first = MakeDatabase("feature-matching-a", &partner);
  const auto second = MakeDatabase("feature-matching-b", &partner);
  FeatureMatchingOptions one_thread;
  one_thread.num_threads = 1;
  FeatureMatchingOptions all_threads;
  MatchColmapDatabase(first, one_thread);
  MatchColmapDatabase(second, all_threads);
  EXPECT_EQ(PairRow(first, "matches"), PairRow(second, "matches"));
  EXPECT_EQ(PairRow(first, "two_view_geometries"), PairRow(second, "two_view_geometries"));
  // Matching again replaces what is there.
  MatchColmapDatabase(first, all_threads);
  EXPECT_EQ(PairRow(first, "two_view_geometries"), PairRow(second, "two_view_geometries"));
}

}  // namespace
}  // namespace headfit
