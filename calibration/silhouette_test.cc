#include "calibration/silhouette.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "calibration/calibrate_test_scene.h"
#include "core/error.h"

namespace headfit {
namespace {

Vertices ScaledAboutCentroid(const Vertices& v, double factor) {
  const Eigen::RowVector3d c = v.colwise().mean();
  return ((v.rowwise() - c) * factor).rowwise() + c;
}

// Every view's mask of the scene's base mesh; returns that mesh in the world.
Vertices MaskEveryView(test_scene::Scene* s) {
  const Vertices world = s->world_from_model.Apply(s->base.vertices);
  for (auto& view : s->input.views) {
    view.silhouette = test_scene::RasterizeMask(world, s->base.faces, view);
  }
  return world;
}

TEST(SilhouetteTest, RimOfTheMeshThatMadeTheMaskLiesOnTheOutline) {
  test_scene::Scene s = test_scene::MakeScene(/*deform=*/false, 10, 1);
  const Vertices world = MaskEveryView(&s);
  SilhouetteMatchStats stats;
  const std::vector<RayTarget> rays =
      SilhouetteMatcher(s.base.faces, s.input.views, SilhouetteOptions()).Rays(world, &stats);
  EXPECT_EQ(stats.views, 5);
  EXPECT_GE(stats.rim_points, 5 * 80);
  EXPECT_GE(stats.matched, 0.95 * stats.rim_points);
  // Every outline sample across the rim finds it: the neck is closed in
  // this scene.
  EXPECT_GE(stats.outline_matched, 0.95 * stats.outline_samples);
  EXPECT_EQ(static_cast<int>(rays.size()), stats.matched + stats.outline_matched);
  // The mask is the polygons' outline; the rim is on the mesh's edges.
  EXPECT_LT(stats.rms_px, 0.7) << stats.rms_px;
  EXPECT_LT(stats.outline_rms_px, 0.7) << stats.outline_rms_px;
}

TEST(SilhouetteTest, RaysPullAShrunkMeshOutToTheOutline) {
  test_scene::Scene s = test_scene::MakeScene(/*deform=*/false, 10, 1);
  const Vertices world = MaskEveryView(&s);
  const Vertices shrunk = ScaledAboutCentroid(world, 0.97);
  const Eigen::Vector3d centroid = shrunk.colwise().mean().transpose();
  SilhouetteMatchStats stats;
  const std::vector<RayTarget> rays =
      SilhouetteMatcher(s.base.faces, s.input.views, SilhouetteOptions()).Rays(shrunk, &stats);
  ASSERT_GT(rays.size(), 300u);
  // 3% of a ~150 px wide half-head: the outline is a few pixels out.
  EXPECT_GT(stats.rms_px, 2.0);
  EXPECT_LT(stats.rms_px, 8.0);
  int outward = 0;
  for (const RayTarget& r : rays) {
    const Eigen::Vector3d x = r.point.On(shrunk);
    const Eigen::Vector3d on_ray =
        r.origin + std::max(0.0, r.direction.dot(x - r.origin)) * r.direction;
    if ((on_ray - centroid).norm() > (x - centroid).norm()) ++outward;
    EXPECT_EQ(r.landmark, 0);
    EXPECT_GT(r.weight, 0);
  }
  EXPECT_GE(outward, 0.95 * rays.size());
}

// Pixel distance between where a ray pulls its rim point and where that
// point is seen now.
double PullPx(const RayTarget& r, const Vertices& vertices, const CalibrationView& view) {
  return (view.Project(r.origin + r.direction) - view.Project(r.point.On(vertices))).norm();
}

TEST(SilhouetteTest, AThinObliqueSpikeOfTheOutlineIsReachedFromItsTip) {
  test_scene::Scene s = test_scene::MakeScene(/*deform=*/false, 10, 1);
  const Vertices world = MaskEveryView(&s);
  // A spike leaning 45 degrees from the top of view 0's outline, 40 px long
  // and tapering from 6 px: a pointed ear tip that O's round ear lacks.
  CalibrationView& view = s.input.views[0];
  int top_x = -1, top_y = view.height;
  for (int y = 0; y < view.height && top_x < 0; ++y) {
    for (int x = 0; x < view.width; ++x) {
      if (view.silhouette[static_cast<size_t>(y) * view.width + x]) {
        top_x = x, top_y = y;
        break;
      }
    }
  }
  ASSERT_GE(top_x, 0);
  constexpr int kLength = 40;
  for (int t = -4; t <= kLength; ++t) {
    const int half_width = std::max(0, 3 * (kLength - t) / kLength);
    for (int w = -half_width; w <= half_width; ++w) {
      const int x = top_x + t + w, y = top_y + 2 - t + w;
      view.silhouette[static_cast<size_t>(y) * view.width + x] = 1;
    }
  }
  const Eigen::Vector2d tip(top_x + kLength, top_y + 2 - kLength);
  // The largest pull in view 0 towards the tip (within 10 px of it).
  const auto pull_to_tip = [&](const SilhouetteOptions& options, SilhouetteMatchStats* stats) {
    double largest = 0;
    for (const RayTarget& r :
         SilhouetteMatcher(s.base.faces, s.input.views, options).Rays(world, stats)) {
      if (r.view != 0) continue;
      const Eigen::Vector2d target = view.Project(r.origin + r.direction);
      if ((target - tip).norm() < 10) largest = std::max(largest, PullPx(r, world, view));
    }
    return largest;
  };
  SilhouetteMatchStats stats;
  EXPECT_GT(pull_to_tip(SilhouetteOptions(), &stats), 25.0);
  EXPECT_GT(stats.outline_matched, 0);
  // The rim's normals pass the leaning spike by: from the rim alone, nothing
  // pulls towards its tip.
  SilhouetteOptions rim_to_outline_only;
  rim_to_outline_only.outline_weight = 0;
  EXPECT_EQ(pull_to_tip(rim_to_outline_only, &stats), 0.0);
  EXPECT_EQ(stats.outline_samples, 0);
}

TEST(SilhouetteTest, AnOutlineFarOutsideTheMeshIsReachedByTheWideSearch) {
  test_scene::Scene s = test_scene::MakeScene(/*deform=*/false, 10, 1);
  const Vertices world = MaskEveryView(&s);
  // 15 % smaller: the outline lies tens of pixels outside the mesh's, as
  // the LAD head's pointed ear tips lie outside O's.
  const Vertices shrunk = ScaledAboutCentroid(world, 0.85);
  SilhouetteMatchStats wide, narrow;
  SilhouetteOptions rim_to_outline;
  rim_to_outline.outline_weight = 0;
  const std::vector<RayTarget> rays =
      SilhouetteMatcher(s.base.faces, s.input.views, rim_to_outline).Rays(shrunk, &wide);
  EXPECT_GE(wide.matched, 0.95 * wide.rim_points);
  EXPECT_GT(wide.rms_px, 20.0) << wide.rms_px;
  EXPECT_LT(wide.rms_px, 50.0);
  // The Cauchy weights at such distances stay comparable with a near match.
  double mean_weight = 0;
  for (const RayTarget& r : rays) mean_weight += r.weight / rays.size();
  EXPECT_GT(mean_weight, 0.3);
  // The former range (20 px) reaches almost none of them.
  SilhouetteOptions former = rim_to_outline;
  former.search_px = 20.0;
  former.robust_px = 4.0;
  SilhouetteMatcher(s.base.faces, s.input.views, former).Rays(shrunk, &narrow);
  EXPECT_LT(narrow.matched, 0.05 * narrow.rim_points);
}

TEST(SilhouetteTest, ViewsWithoutMaskGiveNoRays) {
  test_scene::Scene s = test_scene::MakeScene(/*deform=*/false, 10, 1);
  const Vertices world = s.world_from_model.Apply(s.base.vertices);
  SilhouetteMatchStats stats;
  EXPECT_TRUE(SilhouetteMatcher(s.base.faces, s.input.views, SilhouetteOptions())
                  .Rays(world, &stats)
                  .empty());
  EXPECT_EQ(stats.views, 0);
  // A mask that is all background: rims are found, none matched.
  s.input.views[0].silhouette.assign(1000 * 1000, 0);
  EXPECT_TRUE(SilhouetteMatcher(s.base.faces, s.input.views, SilhouetteOptions())
                  .Rays(world, &stats)
                  .empty());
  EXPECT_EQ(stats.views, 1);
  EXPECT_GT(stats.rim_points, 0);
  EXPECT_EQ(stats.matched, 0);
}

TEST(SilhouetteTest, RimPointsOnlyOnTheChosenVertices) {
  test_scene::Scene s = test_scene::MakeScene(/*deform=*/false, 10, 1);
  const Vertices world = MaskEveryView(&s);
  // The lower half of the head (model frame: y up).
  std::vector<bool> lower(s.base.num_vertices());
  for (int i = 0; i < s.base.num_vertices(); ++i) lower[i] = s.base.vertices(i, 1) < 0;
  SilhouetteMatchStats all_stats, lower_stats;
  SilhouetteMatcher(s.base.faces, s.input.views, SilhouetteOptions()).Rays(world, &all_stats);
  const std::vector<RayTarget> rays =
      SilhouetteMatcher(s.base.faces, s.input.views, SilhouetteOptions(), lower)
          .Rays(world, &lower_stats);
  ASSERT_FALSE(rays.empty());
  for (const RayTarget& r : rays) {
    EXPECT_TRUE(lower[r.point.vertices[0]] && lower[r.point.vertices[1]]);
  }
  EXPECT_LT(lower_stats.rim_points, 0.7 * all_stats.rim_points);
  EXPECT_GT(lower_stats.rim_points, 0.3 * all_stats.rim_points);
}

TEST(SilhouetteTest, OptionsCheckNamesTheKey) {
  SilhouetteOptions options;
  options.search_px = 0;
  try {
    options.Check();
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("calibrate.silhouette_search_px"), std::string::npos);
  }
  options = SilhouetteOptions();
  options.region = "hair";
  EXPECT_THROW(options.Check(), InputError);
  options = SilhouetteOptions();
  options.outline_weight = -1;
  EXPECT_THROW(options.Check(), InputError);
}

}  // namespace
}  // namespace headfit
