// The look of a synthetic head: skin, eyes, brows, lips and hair as an
// albedo function of a point's position ON THE BASE MODEL O.
//
// Because the renderer interpolates base positions as a vertex attribute,
// every detail is glued to the surface: changing alpha moves and stretches
// the freckles and pores with the skin, as texture on a real face would, and
// keypoints stay attached to the same surface points in every view.
// Feature regions (eyes, brows, lips) come from the model's landmarks on O,
// measured in the model frame (Frame(): up, forward, units).
//
// A model with its own texture (HeadModel::Texture(), i.e. LAD) can use it
// for the skin instead: the renderer then interpolates the per-vertex UVs
// (perspective-correct) and the skin under the features is the model's
// layers, colour layer over (skin tone x detail layer). Eyes, brows, lips
// and hair are still painted over it, since LAD's head layers are plain skin.
#ifndef HEADFIT_RENDER_APPEARANCE_H_
#define HEADFIT_RENDER_APPEARANCE_H_

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/mesh.h"
#include "core/options.h"
#include "models/model.h"
#include "render/texture.h"

namespace headfit {

struct AppearanceOptions {
  // Seed of the procedural skin/hair pattern (same seed, same person).
  uint32_t seed = 7;
  // Paint a hair cap on the scalp (the models are bald).
  bool hair = true;
  // Freckle density in [0, 1]; freckles are the strongest keypoints.
  double freckles = 0.7;
  // "auto": the model's own texture when it has one (LAD), else the
  // procedural skin; "procedural": always the procedural skin.
  std::string texture = "auto";
  // Textured skin: how strongly the detail layer modulates the skin colour,
  // factor = 1 + strength * (detail - 1) in linear light; 1 = as the model's
  // layer set multiplies it, 0 = ignore the detail layer. In [0, 4].
  double texture_detail_strength = 1.0;
  // Textured skin: the colour under the layers. "tone": one uniform skin
  // colour (LAD's viewer multiplies its layers with the avatar's skin
  // colour); "procedural": the procedural skin pattern (blotches, pores,
  // freckles) in place of the uniform colour.
  std::string texture_base = "procedural";

  // The options of config section "synth" (the others are synth's flags).
  static const OptionSchema<AppearanceOptions>& Schema();
  void Check() const;
};

class HeadAppearance {
 public:
  // Uses O = T(neutral alpha) of the model and its landmarks.
  // Also loads the model's texture when options.texture is "auto" and the
  // model has one (InputError naming a bad texture file).
  HeadAppearance(const HeadModel& model, const AppearanceOptions& options);
  // `texture` (may be null): a loaded texture with one UV per base vertex.
  HeadAppearance(const Vertices& base_vertices, const Faces& faces, const LandmarkMap& landmarks,
                 const ModelFrame& frame, const AppearanceOptions& options,
                 std::shared_ptr<const SurfaceTexture> texture = nullptr);

  const Vertices& base_vertices() const { return base_vertices_; }
  // True when the skin comes from a texture: call the UV overload of
  // Albedo() with the interpolated texture().uvs.
  bool textured() const { return texture_ != nullptr; }
  const SurfaceTexture* texture() const { return texture_.get(); }
  // Linear-RGB albedo in [0, 1] at a point given by its position on O,
  // procedural skin.
  Eigen::Vector3d Albedo(const Eigen::Vector3d& base_position) const;
  // Same with the skin from the texture at `uv` (procedural skin when the
  // appearance is not textured).
  Eigen::Vector3d Albedo(const Eigen::Vector3d& base_position, const Eigen::Vector2d& uv) const;
  // Linear-RGB albedo of an eyeball (RenderPart kind "eyeball") at a point
  // in the eye's own frame (RenderPart::local: centre at 0, cornea along
  // +X), from the direction only: off-white sclera, slightly darker and
  // pinker away from the cornea, an iris with radial fibres, limbal ring and
  // collarette, a near-black pupil; the rims are smooth so that the
  // supersampling anti-aliases them.
  Eigen::Vector3d EyeballAlbedo(const Eigen::Vector3d& local_position) const;
  // Albedo of a render part of `kind` at its local position: the eyeball
  // for "eyeball", a neutral grey for kinds it does not know.
  Eigen::Vector3d PartAlbedo(const std::string& kind, const Eigen::Vector3d& local_position) const;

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
  Eigen::Vector3d TexturedSkin(const Eigen::Vector3d& q, const Eigen::Vector2d& uv) const;
  // Frontal coordinates (mm) of a base position.
  Eigen::Vector3d Frontal(const Eigen::Vector3d& base_position) const;
  // Hair, brows, lips and eyes painted over `skin` at q.
  Eigen::Vector3d Features(const Eigen::Vector3d& q, Eigen::Vector3d colour) const;

  AppearanceOptions options_;
  Vertices base_vertices_;
  Eigen::Vector3d left_, up_, forward_, centre_;
  double mm_per_unit_ = 1.0;
  Outline eyes_[2], brows_[2], outer_lip_, inner_lip_;
  double brow_top_mm_ = 0.0, eye_level_mm_ = 0.0, top_mm_ = 0.0;
  bool has_face_levels_ = false;
  std::shared_ptr<const SurfaceTexture> texture_;
  bool tone_base_ = false;  // options_.texture_base == "tone"
};

}  // namespace headfit

#endif  // HEADFIT_RENDER_APPEARANCE_H_
