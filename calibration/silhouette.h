// Silhouette constraints for the non-rigid step: the head's outline in a
// photo (a binary mask from the landmarks stage) must be the outline of C
// seen from that camera.
//
// The correspondences follow the surface: for the current mesh and every
// view with a mask, the contour generator (where the interpolated vertex
// normal turns from facing the camera to facing away, a point on an edge) is
// found, points that lie on the mesh's own outer outline are kept (the
// contours of the nose or an ear inside the outline have the head behind
// them), and each is matched to the mask's outline along its projected
// normal. The match becomes a viewing ray through the outline pixel: the
// rim point is pulled onto that ray, like a 2D landmark. The reverse
// matches (outline samples to their nearest rim point, the pull again across
// the rim) reach thin parts of the outline that no rim normal meets.
#ifndef HEADFIT_CALIBRATION_SILHOUETTE_H_
#define HEADFIT_CALIBRATION_SILHOUETTE_H_

#include <string>
#include <vector>

#include "calibration/nonrigid.h"
#include "calibration/view.h"
#include "core/mesh.h"

namespace headfit {

struct SilhouetteOptions {
  // Which part of C's outline is matched: "head" (all of it: photos of a
  // bald head or a rendered one) or "face" (between the chin and the brows:
  // hair and shoulders make the rest of a real photo's outline).
  std::string region = "head";
  // Search range along the projected normal for the mask's outline (pixels);
  // rim points further from it are not matched.
  double search_px = 60.0;
  // Scale of the Cauchy weight on the pixel distance to the outline. Wide:
  // parts of the head far outside O's outline (the LAD head's pointed ears,
  // 60 px beyond it in a 1024 x 768 photo) must pull, or C never reaches
  // them (calibration/README.md).
  double robust_px = 30.0;
  // Weight of the reverse matches, outline to rim, against the rim-to-outline
  // ones (0 = none). Each sample of the mask's outline pulls the outer rim
  // point nearest to it in the image: a thin part of the outline that C's
  // rim does not reach (a pointed ear tip) is found from its own side, where
  // the normals of a round rim would pass it by. Used with region "head"
  // only: in a real photo the outline beyond the face is hair.
  double outline_weight = 2.0;

  static const OptionSchema<SilhouetteOptions>& Schema();  // section "calibrate"
  void Check() const;  // InputError naming "calibrate.silhouette_*" keys
};

struct SilhouetteMatchStats {
  int views = 0;              // views with a mask
  int rim_points = 0;         // outer contour points found
  int matched = 0;            // of them, with an outline within search_px
  double rms_px = 0;          // distance of the matched rim points to the outline
  int outline_samples = 0;    // samples of the masks' outlines
  int outline_matched = 0;    // of them, with a rim point within search_px
  double outline_rms_px = 0;  // their distance to that rim point
};

// Matches the rim of a mesh of fixed topology to the views' silhouettes;
// built once per registration (the edge table), queried every round.
class SilhouetteMatcher {
 public:
  // `use_vertex` (empty = all): rim points are taken only on edges between
  // two such vertices (e.g. the face, where real photos have no hair).
  SilhouetteMatcher(const Faces& faces, const std::vector<CalibrationView>& views,
                    const SilhouetteOptions& options, std::vector<bool> use_vertex = {});

  // The rim rays of the mesh (`vertices` in the views' world frame) for
  // every view that has a silhouette. RayTarget::landmark is 0,
  // RayTarget::view the index into the views, the weight the Cauchy weight
  // of the pixel distance.
  std::vector<RayTarget> Rays(const Vertices& vertices,
                              SilhouetteMatchStats* stats = nullptr) const;

 private:
  // An edge with the two faces beside it.
  struct Edge {
    int a, b;
    int left, right;
  };
  // An outer rim point of one view: its pixel, the outward direction in the
  // image, the edge it lies on and that edge's projected length.
  struct RimPoint {
    Eigen::Vector2d pixel, outward;
    double edge_px;
    int a, b;
  };
  // The ray of view `v` that pulls `rim` offset_px along its outward
  // direction, Cauchy-weighted by that distance.
  RayTarget RimRay(int v, const RimPoint& rim, double offset_px) const;
  // Appends the outline-to-rim rays of view `v` for its outer rim points.
  void AppendOutlineRays(const std::vector<RimPoint>& rim, int v, std::vector<RayTarget>* rays,
                         SilhouetteMatchStats* stats) const;
  std::vector<RayTarget> ViewRays(const Vertices& vertices, const Eigen::MatrixX3d& face_normal,
                                  const Eigen::MatrixX3d& face_center, int view,
                                  SilhouetteMatchStats* stats) const;

  Faces faces_;
  const std::vector<CalibrationView>& views_;
  std::vector<Eigen::Vector3d> centers_;  // per view: the camera centre, world frame
  // Per view: samples of the mask's outline (pixel coordinates, on the
  // boundary between a head pixel and a background one).
  std::vector<std::vector<Eigen::Vector2d>> outline_;
  SilhouetteOptions options_;
  std::vector<Edge> edges_;  // interior edges only: an open neck is no contour
  std::vector<bool> use_vertex_;
};

}  // namespace headfit

#endif  // HEADFIT_CALIBRATION_SILHOUETTE_H_
