#include "core/parallel.h"

#include <gtest/gtest.h>

#include <atomic>
#include <stdexcept>
#include <string>
#include <vector>

namespace headfit {
namespace {

TEST(ParallelForTest, RunsEveryIndexOnce) {
  for (int threads : {1, 2, 3, 0}) {
    std::vector<std::atomic<int>> runs(101);
    ParallelFor(101, threads, [&](int i) { ++runs[i]; });
    for (int i = 0; i < 101; ++i) EXPECT_EQ(runs[i], 1) << "index " << i << ", threads " << threads;
  }
  ParallelFor(0, 2, [](int) { FAIL() << "no index to run"; });
}

TEST(ParallelForTest, RethrowsTheLowestFailingIndex) {
  // Indices 3 and 7 throw; whatever the scheduling, the caller sees index
  // 3's error, as from the sequential loop, and every index below 3 ran.
  for (int attempt = 0; attempt < 50; ++attempt) {
    std::vector<std::atomic<int>> runs(10);
    try {
      ParallelFor(10, 2, [&](int i) {
        ++runs[i];
        if (i == 3 || i == 7) throw std::runtime_error("photo " + std::to_string(i));
      });
      FAIL() << "expected an exception";
    } catch (const std::runtime_error& e) {
      EXPECT_STREQ(e.what(), "photo 3");
    }
    for (int i = 0; i <= 3; ++i) EXPECT_EQ(runs[i], 1) << i;
  }
}

}  // namespace
}  // namespace headfit
