#include "render/appearance.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <utility>

#include "core/error.h"
#include "render/noise.h"

namespace headfit {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

Vector3d SrgbToLinear(double r, double g, double b) {
  auto f = [](double c) { return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4); };
  return {f(r), f(g), f(b)};
}

// Closed Catmull-Rom subdivision: a smooth outline through the landmarks.
std::vector<Vector2d> SmoothClosed(const std::vector<Vector2d>& p, int steps) {
  std::vector<Vector2d> out;
  const int n = static_cast<int>(p.size());
  for (int i = 0; i < n; ++i) {
    const Vector2d& p0 = p[(i + n - 1) % n];
    const Vector2d& p1 = p[i];
    const Vector2d& p2 = p[(i + 1) % n];
    const Vector2d& p3 = p[(i + 2) % n];
    for (int s = 0; s < steps; ++s) {
      const double t = static_cast<double>(s) / steps, t2 = t * t, t3 = t2 * t;
      out.push_back(0.5 *
                    ((2.0 * p1) + (-p0 + p2) * t + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * t2 +
                     (-p0 + 3.0 * p1 - 3.0 * p2 + p3) * t3));
    }
  }
  return out;
}

bool InsidePolygon(const std::vector<Vector2d>& poly, const Vector2d& p) {
  bool inside = false;
  const size_t n = poly.size();
  for (size_t i = 0, j = n - 1; i < n; j = i++) {
    if ((poly[i].y() > p.y()) != (poly[j].y() > p.y()) &&
        p.x() < (poly[j].x() - poly[i].x()) * (p.y() - poly[i].y()) / (poly[j].y() - poly[i].y()) +
                    poly[i].x()) {
      inside = !inside;
    }
  }
  return inside;
}

// Distance to a polyline (closed: also the last-to-first segment); `along`
// receives the arc-length fraction of the nearest point.
double DistanceToPolyline(const std::vector<Vector2d>& poly, bool closed, const Vector2d& p,
                          double* along = nullptr) {
  double best = std::numeric_limits<double>::infinity();
  double start = 0.0, best_at = 0.0;
  const size_t segments = closed ? poly.size() : poly.size() - 1;
  for (size_t i = 0; i < segments; ++i) {
    const Vector2d& a = poly[i];
    const Vector2d& b = poly[(i + 1) % poly.size()];
    const Vector2d ab = b - a;
    const double len2 = ab.squaredNorm();
    const double t = len2 > 0.0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
    const double d2 = (a + t * ab - p).squaredNorm();
    const double length = along != nullptr ? std::sqrt(len2) : 0.0;
    if (d2 < best) {
      best = d2;
      best_at = start + t * length;
    }
    start += length;
  }
  if (along != nullptr) *along = start > 0.0 ? best_at / start : 0.0;
  return std::sqrt(best);
}

// True when p is farther than `margin` from the outline's bounding box.
bool FarFrom(const HeadAppearance::Outline& outline, const Vector2d& p, double margin) {
  return p.x() < outline.lo.x() - margin || p.y() < outline.lo.y() - margin ||
         p.x() > outline.hi.x() + margin || p.y() > outline.hi.y() + margin;
}

Vector3d Mix(const Vector3d& a, const Vector3d& b, double t) { return a + t * (b - a); }

}  // namespace

const OptionSchema<AppearanceOptions>& AppearanceOptions::Schema() {
  using O = AppearanceOptions;
  static const OptionSchema<O> schema =
      OptionSchema<O>("synth")
          .Text("texture", &O::texture, {"auto", "procedural"},
                "Skin of the synthetic head: the model's own texture through its UVs when it "
                "has one (LAD), or always the procedural skin. The --texture flag overrides it.")
          .Text("texture_base", &O::texture_base, {"procedural", "tone"},
                "Textured skin: the colour under the texture layers, the procedural pattern "
                "(its blotches and pores give SIFT keypoints) or one uniform tone.")
          .Number("texture_detail_strength", &O::texture_detail_strength, Range::Closed(0, 4),
                  "Textured skin: strength of the grain layer; 1 = as the model's layer set, 0 "
                  "= none.");
  return schema;
}

void AppearanceOptions::Check() const {
  Schema().CheckValues(*this);
  if (!(freckles >= 0.0 && freckles <= 1.0)) {
    throw InputError("option 'synth.freckles': must be in [0, 1]");
  }
}

namespace {

std::shared_ptr<const SurfaceTexture> ModelTexture(const HeadModel& model,
                                                   const AppearanceOptions& options) {
  options.Check();
  if (options.texture != "auto" || model.Texture() == nullptr) return nullptr;
  return std::make_shared<const SurfaceTexture>(
      SurfaceTexture::Load(*model.Texture(), model.NumVertices()));
}

}  // namespace

HeadAppearance::HeadAppearance(const HeadModel& model, const AppearanceOptions& options)
    : HeadAppearance(model.Evaluate(model.NeutralAlpha()), model.GetFaces(), model.Landmarks(),
                     model.Frame(), options, ModelTexture(model, options)) {}

HeadAppearance::HeadAppearance(const Vertices& base_vertices, const Faces& faces,
                               const LandmarkMap& landmarks, const ModelFrame& frame,
                               const AppearanceOptions& options,
                               std::shared_ptr<const SurfaceTexture> texture)
    : options_(options), base_vertices_(base_vertices), texture_(std::move(texture)) {
  options_.Check();
  tone_base_ = options_.texture_base == "tone";
  if (texture_ != nullptr && texture_->uvs.rows() != base_vertices.rows()) {
    throw InputError("texture: " + std::to_string(texture_->uvs.rows()) + " UVs for " +
                     std::to_string(base_vertices.rows()) + " vertices");
  }
  up_ = frame.up.normalized();
  forward_ = (frame.forward - frame.forward.dot(up_) * up_).normalized();
  left_ = up_.cross(forward_);
  mm_per_unit_ = frame.meters_per_unit * 1000.0;
  const Vector3d lo = base_vertices.colwise().minCoeff().transpose();
  const Vector3d hi = base_vertices.colwise().maxCoeff().transpose();
  centre_ = 0.5 * (lo + hi);
  double top = -std::numeric_limits<double>::infinity();
  for (int v = 0; v < base_vertices.rows(); ++v) {
    top = std::max(top, (base_vertices.row(v).transpose() - centre_).dot(up_));
  }
  top_mm_ = top * mm_per_unit_;
  Build(faces, landmarks);
}

void HeadAppearance::Build(const Faces& faces, const LandmarkMap& landmarks) {
  // Landmarks in frontal coordinates (mm): x = left, y = up, depth = forward.
  std::vector<bool> have(69, false);
  std::vector<Vector3d> point(69, Vector3d::Zero());
  for (const LandmarkBinding& binding : landmarks.bindings) {
    if (binding.ibug_index < 1 || binding.ibug_index > 68) continue;
    const Vector3d p = landmarks.Position(binding, base_vertices_, faces) - centre_;
    point[binding.ibug_index] = mm_per_unit_ * Vector3d(p.dot(left_), p.dot(up_), p.dot(forward_));
    have[binding.ibug_index] = true;
  }
  auto make = [&](int first, int last, bool closed, int steps) {
    Outline outline;
    std::vector<Vector2d> raw;
    double depth = 0.0;
    for (int i = first; i <= last; ++i) {
      if (!have[i]) return outline;
      raw.emplace_back(point[i].x(), point[i].y());
      depth += point[i].z();
    }
    outline.valid = true;
    outline.depth_mm = depth / static_cast<double>(raw.size());
    outline.points = closed ? SmoothClosed(raw, steps) : raw;
    Vector2d lo = raw[0], hi = raw[0], sum = Vector2d::Zero();
    for (const Vector2d& p : raw) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
      sum += p;
    }
    outline.centre = sum / static_cast<double>(raw.size());
    outline.width_mm = hi.x() - lo.x();
    outline.height_mm = hi.y() - lo.y();
    return outline;
  };
  eyes_[0] = make(37, 42, true, 6);
  eyes_[1] = make(43, 48, true, 6);
  brows_[0] = make(18, 22, false, 1);
  brows_[1] = make(23, 27, false, 1);
  outer_lip_ = make(49, 60, true, 4);
  inner_lip_ = make(61, 68, true, 4);
  // The iBUG brow points trace the brow's upper edge: centre the band below.
  for (Outline& brow : brows_) {
    for (Vector2d& p : brow.points) p.y() -= 2.0;
  }
  for (Outline* outline :
       {&eyes_[0], &eyes_[1], &brows_[0], &brows_[1], &outer_lip_, &inner_lip_}) {
    if (!outline->valid) continue;
    outline->lo = outline->hi = outline->points[0];
    for (const Vector2d& p : outline->points) {
      outline->lo = outline->lo.cwiseMin(p);
      outline->hi = outline->hi.cwiseMax(p);
    }
  }
  if (brows_[0].valid && brows_[1].valid && has_eyes()) {
    brow_top_mm_ = -std::numeric_limits<double>::infinity();
    for (int i = 18; i <= 27; ++i) brow_top_mm_ = std::max(brow_top_mm_, point[i].y());
    eye_level_mm_ = 0.5 * (eyes_[0].centre.y() + eyes_[1].centre.y());
    has_face_levels_ = true;
  }
}

Vector3d HeadAppearance::Skin(const Vector3d& q) const {
  const uint32_t seed = options_.seed;
  static const Vector3d kSkin = SrgbToLinear(0.87, 0.66, 0.54);
  static const Vector3d kFlush = SrgbToLinear(0.84, 0.55, 0.48);
  static const Vector3d kFreckle = SrgbToLinear(0.62, 0.38, 0.26);
  // Large blotches of redness, then mid and fine brightness variation.
  const double blotch = FractalNoise(q.x() / 35.0, q.y() / 35.0, q.z() / 35.0, 3, 0.5, seed);
  Vector3d colour = Mix(kSkin, kFlush, SmoothStep(-0.3, 0.5, blotch));
  const double mid = FractalNoise(q.x() / 7.0, q.y() / 7.0, q.z() / 7.0, 3, 0.5, seed + 1);
  const double fine = FractalNoise(q.x() / 1.6, q.y() / 1.6, q.z() / 1.6, 2, 0.5, seed + 2);
  colour *= 1.0 + 0.10 * mid + 0.07 * fine;
  // Pores: small dark dots where a high-frequency noise peaks.
  const double pore = GradientNoise(q.x() / 0.9, q.y() / 0.9, q.z() / 0.9, seed + 3);
  colour *= 1.0 - 0.22 * SmoothStep(0.30, 0.55, pore);
  // Freckles: 1-3 mm spots whose density varies over the face.
  const double density = SmoothStep(
      -0.35, 0.35, FractalNoise(q.x() / 28.0, q.y() / 28.0, q.z() / 28.0, 2, 0.5, seed + 4));
  const double spot = GradientNoise(q.x() / 2.6, q.y() / 2.6, q.z() / 2.6, seed + 5);
  const double threshold = 0.62 - 0.30 * options_.freckles;
  const double freckle = SmoothStep(threshold, threshold + 0.12, spot) * density;
  colour = Mix(colour, kFreckle, 0.75 * freckle);
  return colour;
}

Vector3d HeadAppearance::TexturedSkin(const Vector3d& q, const Vector2d& uv) const {
  static const Vector3d kTone = SrgbToLinear(0.87, 0.66, 0.54);
  Vector3d colour = tone_base_ ? kTone : Skin(q);
  if (!texture_->detail.empty()) {
    // Grain: multiply, as the layer set's "base" layer multiplies the skin
    // colour; the strength scales its deviation from white.
    const Eigen::Vector4d grain = texture_->detail.Sample(uv);
    const double strength = options_.texture_detail_strength;
    for (int c = 0; c < 3; ++c) colour[c] *= std::max(0.0, 1.0 + strength * (grain[c] - 1.0));
  }
  if (!texture_->color.empty()) {
    // The "headcolor" layer: over the skin by its alpha (LAD: inner lids,
    // mouth cavity, teeth; elsewhere transparent).
    const Eigen::Vector4d paint = texture_->color.Sample(uv);  // premult.
    colour = (1.0 - paint[3]) * colour + paint.head<3>();
  }
  return colour;
}

Vector3d HeadAppearance::Frontal(const Vector3d& base_position) const {
  const Vector3d p = base_position - centre_;
  return mm_per_unit_ * Vector3d(p.dot(left_), p.dot(up_), p.dot(forward_));
}

Vector3d HeadAppearance::Albedo(const Vector3d& base_position) const {
  const Vector3d q = Frontal(base_position);
  return Features(q, Skin(q));
}

Vector3d HeadAppearance::Albedo(const Vector3d& base_position, const Vector2d& uv) const {
  const Vector3d q = Frontal(base_position);
  return Features(q, texture_ != nullptr ? TexturedSkin(q, uv) : Skin(q));
}

Vector3d HeadAppearance::EyeballAlbedo(const Vector3d& local_position) const {
  // Same iris colours as the eyes painted on a head without eyeballs.
  static const Vector3d kSclera = SrgbToLinear(0.90, 0.86, 0.82);
  static const Vector3d kScleraEdge = SrgbToLinear(0.76, 0.64, 0.60);
  static const Vector3d kVein = SrgbToLinear(0.74, 0.44, 0.42);
  static const Vector3d kIris = SrgbToLinear(0.38, 0.24, 0.12);
  static const Vector3d kIrisLight = SrgbToLinear(0.55, 0.42, 0.22);
  static const Vector3d kPupil(0.012, 0.010, 0.010);
  // Radii as the sine of the angle from the +X axis (no libm
  // transcendentals per sample, see noise.h): iris about 17 degrees (11-12
  // mm across on LAD's eyeball), pupil about 6.5 degrees.
  constexpr double kIrisRadius = 0.29;
  constexpr double kPupilRadius = 0.115;
  constexpr double kRim = 0.012;  // half-width of the soft boundaries
  const uint32_t seed = options_.seed;
  const double length = local_position.norm();
  if (!(length > 0.0)) return kSclera;
  const Vector3d d = local_position / length;
  const double across = std::sqrt(d.y() * d.y() + d.z() * d.z());
  // 0 at the cornea's centre, 1 at the equator, 2 at the back.
  const double rho = d.x() >= 0.0 ? across : 2.0 - across;
  const double veins = FractalNoise(9.0 * d.x(), 9.0 * d.y(), 9.0 * d.z(), 3, 0.55, seed + 60);
  Vector3d sclera = Mix(kSclera, kScleraEdge, SmoothStep(0.45, 1.0, rho));
  sclera = Mix(sclera, kVein, 0.3 * SmoothStep(0.3, 0.65, veins) * SmoothStep(0.45, 0.9, rho));
  if (rho >= kIrisRadius + kRim) return sclera;
  // Fibres run radially: fast along the azimuth, slow along the radius.
  const double t = rho / kIrisRadius;  // 0 at the centre, 1 at the limbus
  const Vector2d azimuth =
      across > 0.0 ? Vector2d(d.y() / across, d.z() / across) : Vector2d(1.0, 0.0);
  const double fibres =
      FractalNoise(8.0 * azimuth.x(), 8.0 * azimuth.y(), 2.0 * t, 3, 0.6, seed + 50);
  const double crypts = GradientNoise(3.0 * azimuth.x(), 3.0 * azimuth.y(), 5.0 * t, seed + 51);
  Vector3d iris = Mix(kIris, kIrisLight, SmoothStep(-0.35, 0.45, fibres));
  iris *= 1.0 - 0.3 * SmoothStep(0.15, 0.55, crypts);
  // A lighter collarette half way out, a dark limbal ring at the rim.
  iris = Mix(iris, 1.15 * kIrisLight, 0.35 * (1.0 - SmoothStep(0.0, 0.12, std::abs(t - 0.45))));
  iris *= 1.0 - 0.55 * SmoothStep(0.75, 1.0, t);
  Vector3d colour = Mix(iris, sclera, SmoothStep(kIrisRadius - kRim, kIrisRadius + kRim, rho));
  colour = Mix(kPupil, colour, SmoothStep(kPupilRadius - kRim, kPupilRadius + kRim, rho));
  return colour.cwiseMax(0.0).cwiseMin(1.0);
}

Vector3d HeadAppearance::PartAlbedo(const std::string& kind, const Vector3d& local_position) const {
  if (kind == "eyeball") return EyeballAlbedo(local_position);
  return Vector3d(0.5, 0.5, 0.5);
}

Vector3d HeadAppearance::Features(const Vector3d& q, Vector3d colour) const {
  const uint32_t seed = options_.seed;
  const Vector2d xy(q.x(), q.y());

  if (options_.hair && has_face_levels_) {
    // Hairline: high on the forehead, at the temples above the eyes, low at
    // the nape; blended by the horizontal direction around the up axis.
    const double horizontal = std::sqrt(q.x() * q.x() + q.z() * q.z());
    const double facing = horizontal > 0.0 ? q.z() / horizontal : 0.0;
    const double front = brow_top_mm_ + 0.42 * (top_mm_ - brow_top_mm_);
    const double side = brow_top_mm_ + 0.05 * (top_mm_ - brow_top_mm_);
    const double back = eye_level_mm_ - 45.0;
    double line = facing >= 0.0 ? side + (front - side) * SmoothStep(0.0, 0.75, facing)
                                : side + (back - side) * SmoothStep(0.0, 0.9, -facing);
    line += 5.0 * FractalNoise(q.x() / 18.0, q.y() / 18.0, q.z() / 18.0, 2, 0.5, seed + 20);
    const double cover = SmoothStep(line - 2.0, line + 4.0, q.y());
    if (cover > 0.0) {
      static const Vector3d kHair = SrgbToLinear(0.36, 0.25, 0.17);
      static const Vector3d kHairLight = SrgbToLinear(0.55, 0.41, 0.28);
      // Strands run down the head: fine across, long along the up axis.
      const double strands = FractalNoise(q.x() / 0.9, q.y() / 9.0, q.z() / 0.9, 3, 0.6, seed + 21);
      const double clumps = FractalNoise(q.x() / 6.0, q.y() / 14.0, q.z() / 6.0, 2, 0.5, seed + 22);
      Vector3d hair = Mix(kHair, kHairLight, SmoothStep(-0.4, 0.6, clumps));
      hair *= 0.55 + 0.9 * SmoothStep(-0.45, 0.45, strands);
      colour = Mix(colour, hair, cover);
    }
  }

  for (const Outline& brow : brows_) {
    if (!brow.valid || std::abs(q.z() - brow.depth_mm) > 25.0 || FarFrom(brow, xy, 6.0)) continue;
    double along = 0.0;
    const double d = DistanceToPolyline(brow.points, false, xy, &along);
    // Thick near the nose, thin at the tail: the inner end is the one
    // closest to the face's midline.
    const bool first_is_outer =
        std::abs(brow.points.front().x()) > std::abs(brow.points.back().x());
    const double inner = first_is_outer ? along : 1.0 - along;
    const double half = 1.8 + 2.2 * inner;
    if (d < half + 1.0) {
      static const Vector3d kBrow = SrgbToLinear(0.20, 0.13, 0.09);
      const double hairs = SmoothStep(
          -0.25, 0.35, FractalNoise(q.x() / 2.5, q.y() / 0.45, q.z() / 0.6, 2, 0.5, seed + 30));
      const double density = (1.0 - SmoothStep(half - 1.0, half + 1.0, d)) * (0.55 + 0.45 * hairs);
      colour = Mix(colour, kBrow, 0.92 * density);
    }
  }

  if (outer_lip_.valid && std::abs(q.z() - outer_lip_.depth_mm) < 20.0 &&
      !FarFrom(outer_lip_, xy, 2.0)) {
    const double d = DistanceToPolyline(outer_lip_.points, true, xy);
    const bool inside = InsidePolygon(outer_lip_.points, xy);
    const double signed_d = inside ? -d : d;
    if (signed_d < 1.0) {
      static const Vector3d kLip = SrgbToLinear(0.72, 0.38, 0.38);
      const double crease = FractalNoise(q.x() / 0.7, q.y() / 3.0, q.z() / 0.7, 2, 0.5, seed + 40);
      Vector3d lip = kLip * (1.0 + 0.12 * crease);
      colour = Mix(colour, lip, 1.0 - SmoothStep(-0.8, 0.8, signed_d));
    }
    if (inner_lip_.valid) {
      const double di = DistanceToPolyline(inner_lip_.points, true, xy);
      const bool in_mouth = InsidePolygon(inner_lip_.points, xy);
      // The line where the lips meet, and the mouth opening if any.
      const double dark = in_mouth ? 1.0 : 1.0 - SmoothStep(0.2, 0.9, di);
      static const Vector3d kMouth = SrgbToLinear(0.22, 0.08, 0.08);
      colour = Mix(colour, kMouth, 0.85 * dark);
    }
  }

  for (const Outline& eye : eyes_) {
    if (!eye.valid || std::abs(q.z() - eye.depth_mm) > 18.0 || FarFrom(eye, xy, 4.0)) continue;
    const double d = DistanceToPolyline(eye.points, true, xy);
    const bool inside = InsidePolygon(eye.points, xy);
    const bool upper = q.y() > eye.centre.y();
    if (!inside) {
      // Lid crease and lashes just outside the opening.
      if (d < 3.0 && upper) colour *= 0.75 + 0.25 * SmoothStep(0.6, 3.0, d);
      if (d < 1.0)
        colour = Mix(colour, Vector3d(0.02, 0.015, 0.012),
                     (upper ? 0.9 : 0.5) * (1.0 - SmoothStep(0.2, 1.0, d)));
      continue;
    }
    static const Vector3d kSclera = SrgbToLinear(0.90, 0.86, 0.82);
    static const Vector3d kIris = SrgbToLinear(0.38, 0.24, 0.12);
    static const Vector3d kIrisLight = SrgbToLinear(0.55, 0.42, 0.22);
    const double iris_r = std::min(0.62 * std::max(eye.height_mm, 1.0), 0.24 * eye.width_mm);
    const double pupil_r = 0.42 * iris_r;
    const double r = (xy - eye.centre).norm();
    Vector3d eye_colour;
    if (r < pupil_r) {
      eye_colour = Vector3d(0.012, 0.010, 0.010);
    } else if (r < iris_r) {
      const double fibres = FractalNoise(q.x() / 0.5, q.y() / 0.5, q.z() / 0.5, 2, 0.5, seed + 50);
      eye_colour = Mix(kIris, kIrisLight, SmoothStep(-0.3, 0.5, fibres));
      eye_colour *= 1.0 - 0.6 * SmoothStep(0.75 * iris_r, iris_r, r);  // limbal ring
    } else {
      // Whiter in the middle, pinker and darker towards the corners.
      const double corner =
          SmoothStep(0.3, 0.5, std::abs(q.x() - eye.centre.x()) / std::max(eye.width_mm, 1.0));
      eye_colour = Mix(kSclera, Vector3d(0.55, 0.35, 0.32), 0.5 * corner);
    }
    // Lash line inside the opening, heavier on the upper lid.
    const double lash = (upper ? 1.0 : 0.6) * (1.0 - SmoothStep(0.3, upper ? 1.3 : 0.8, d));
    colour = Mix(eye_colour, Vector3d(0.02, 0.015, 0.012), lash);
  }
  return colour.cwiseMax(0.0).cwiseMin(1.0);
}

}  // namespace headfit
