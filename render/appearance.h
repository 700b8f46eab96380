// The look of a synthetic head: skin, eyes, brows, lips and hair as an
// albedo function of a point's position ON THE BASE MODEL O.
//
// Because the renderer interpolates base positions as a vertex attribute,
// every detail is glued to the surface: changing alpha moves and stretches
// the freckles and pores with the skin, as texture on a real face would, and
// keypoints stay attached to the same surface points in every view.
// Feature regions (eyes, brows, lips) come from the model's landmarks on O,
// measured in the model frame (Frame(): up, forward, units).
#ifndef HEADFIT_RENDER_APPEARANCE_H_
#define HEADFIT_RENDER_APPEARANCE_H_

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "core/mesh.h"
#include "models/model.h"

namespace headfit {

struct AppearanceOptions {
  // Seed of the procedural skin/hair pattern (same seed, same person).
  uint32_t seed = 7;
  // Paint a hair cap on the scalp (the models are bald).
  bool hair = true;
  // Freckle density in [0, 1]; freckles are the strongest keypoints.
  double freckles = 0.7;

  void Check() const;
};

class HeadAppearance {
 public:
  // Uses O = T(neutral alpha) of the model and its landmarks.
  HeadAppearance(const HeadModel& model, const AppearanceOptions& options);
  HeadAppearance(const Vertices& base_vertices, const Faces& faces,
                 const LandmarkMap& landmarks, const ModelFrame& frame,
                 const AppearanceOptions& options);

  const Vertices& base_vertices() const { return base_vertices_; }
  // Linear-RGB albedo in [0, 1] at a point given by its position on O.
  Eigen::Vector3d Albedo(const Eigen::Vector3d& base_position) const;
  // Which features were found (false when their landmarks are missing).
  bool has_eyes() const { return eyes_[0].valid && eyes_[1].valid; }
  bool has_lips() const { return outer_lip_.valid; }

  // One closed or open 2D outline in the frontal (left, up) plane, in mm.
  struct Outline {
    bool valid = false;
    std::vector<Eigen::Vector2d> points;
    double depth_mm = 0.0;  // mean forward coordinate of its landmarks
    Eigen::Vector2d centre = Eigen::Vector2d::Zero();
    double width_mm = 0.0;
    double height_mm = 0.0;
    Eigen::Vector2d lo = Eigen::Vector2d::Zero(),
                    hi = Eigen::Vector2d::Zero();  // bounds
  };

 private:
  void Build(const Faces& faces, const LandmarkMap& landmarks);
  Eigen::Vector3d Skin(const Eigen::Vector3d& q) const;

  AppearanceOptions options_;
  Vertices base_vertices_;
  Eigen::Vector3d left_, up_, forward_, centre_;
  double mm_per_unit_ = 1.0;
  Outline eyes_[2], brows_[2], outer_lip_, inner_lip_;
  double brow_top_mm_ = 0.0, eye_level_mm_ = 0.0, top_mm_ = 0.0;
  bool has_face_levels_ = false;
};

}  // namespace headfit

#endif  // HEADFIT_RENDER_APPEARANCE_H_
