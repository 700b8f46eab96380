#include "calibration/silhouette.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <utility>

#include "core/config.h"
#include "core/parallel.h"

namespace headfit {

const OptionSchema<SilhouetteOptions>& SilhouetteOptions::Schema() {
  using O = SilhouetteOptions;
  static const OptionSchema<O> schema =
      OptionSchema<O>("calibrate")
          .Text("silhouette_region", &O::region, {"head", "face"},
                "Which part of C's outline is matched to the photos' head masks: all of it "
                "(a bald or rendered head), or between chin and brows (hair and shoulders make "
                "the rest of a real photo's outline).")
          .Number("silhouette_search_px", &O::search_px, Range::Above(0),
                  "Search range along the projected normal for the mask's outline, pixels.")
          .Number("silhouette_robust_px", &O::robust_px, Range::Above(0),
                  "Scale of the Cauchy weight on the distance to the outline; wide, so that "
                  "parts far outside O's outline (pointed ears) still pull.")
          .Number("silhouette_outline_weight", &O::outline_weight, Range::AtLeast(0),
                  "Weight of the reverse matches, outline to rim (region head only): a thin "
                  "part of the outline C does not reach is found from its own side.");
  return schema;
}

void SilhouetteOptions::Check() const { Schema().CheckValues(*this); }

namespace {

// The projected mesh's coverage at a reduced resolution: which pixels'
// centres some projected triangle contains.
class Coverage {
 public:
  Coverage(const std::vector<Eigen::Vector2d>& pixel, const Faces& faces,
           const std::vector<bool>& use_face, int width, int height, double downscale)
      : scale_(1.0 / downscale),
        cols_(static_cast<int>(std::ceil(width * scale_))),
        rows_(static_cast<int>(std::ceil(height * scale_))),
        covered_(static_cast<size_t>(cols_) * rows_, 0) {
    for (int f = 0; f < faces.rows(); ++f) {
      if (!use_face[f]) continue;
      const Eigen::Vector2d a = Cell(pixel[faces(f, 0)]), b = Cell(pixel[faces(f, 1)]),
                            c = Cell(pixel[faces(f, 2)]);
      const Eigen::Vector2d ab = b - a, ac = c - a;
      const double det = ab.x() * ac.y() - ac.x() * ab.y();
      if (!(std::abs(det) > 1e-12)) continue;
      const int x0 = std::max(0, static_cast<int>(std::ceil(std::min({a.x(), b.x(), c.x()}))));
      const int x1 = std::min(cols_ - 1, static_cast<int>(std::max({a.x(), b.x(), c.x()})));
      const int y0 = std::max(0, static_cast<int>(std::ceil(std::min({a.y(), b.y(), c.y()}))));
      const int y1 = std::min(rows_ - 1, static_cast<int>(std::max({a.y(), b.y(), c.y()})));
      // Barycentric u, v are affine in the pixel: step them along a row.
      const double inv = 1.0 / det;
      const double du_dx = ac.y() * inv, du_dy = -ac.x() * inv;
      const double dv_dx = -ab.y() * inv, dv_dy = ab.x() * inv;
      for (int y = y0; y <= y1; ++y) {
        double u = (x0 - a.x()) * du_dx + (y - a.y()) * du_dy;
        double v = (x0 - a.x()) * dv_dx + (y - a.y()) * dv_dy;
        uint8_t* row = &covered_[static_cast<size_t>(y) * cols_];
        for (int x = x0; x <= x1; ++x, u += du_dx, v += dv_dx) {
          if (u >= 0 && v >= 0 && u + v <= 1) row[x] = 1;
        }
      }
    }
  }
  bool Covered(const Eigen::Vector2d& pixel) const {
    const Eigen::Vector2d q = Cell(pixel);
    const long x = std::lround(q.x()), y = std::lround(q.y());
    if (x < 0 || y < 0 || x >= cols_ || y >= rows_) return false;
    return covered_[static_cast<size_t>(y) * cols_ + x] != 0;
  }

 private:
  // Full-resolution pixel centre -> reduced-resolution pixel coordinates.
  Eigen::Vector2d Cell(const Eigen::Vector2d& p) const {
    return (p + Eigen::Vector2d(0.5, 0.5)) * scale_ - Eigen::Vector2d(0.5, 0.5);
  }
  double scale_;
  int cols_, rows_;
  std::vector<uint8_t> covered_;
};

// The edges of the mesh with exactly two faces (boundary and non-manifold
// edges are left out), as (a, b, face, face).
std::vector<std::array<int, 4>> InteriorEdges(const Faces& faces) {
  struct HalfEdge {
    int a, b, face;
  };
  std::vector<HalfEdge> half;
  half.reserve(faces.rows() * 3);
  for (int f = 0; f < faces.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const auto [a, b] = std::minmax(faces(f, k), faces(f, (k + 1) % 3));
      half.push_back({a, b, f});
    }
  }
  std::sort(half.begin(), half.end(), [](const HalfEdge& x, const HalfEdge& y) {
    return x.a != y.a ? x.a < y.a : x.b != y.b ? x.b < y.b : x.face < y.face;
  });
  std::vector<std::array<int, 4>> edges;
  for (size_t i = 0; i < half.size();) {
    size_t j = i;
    while (j < half.size() && half[j].a == half[i].a && half[j].b == half[i].b) ++j;
    if (j - i == 2) edges.push_back({half[i].a, half[i].b, half[i].face, half[i + 1].face});
    i = j;
  }
  return edges;
}

// Signed distance (pixels, along `direction` from `origin`) of the nearest
// head-to-background transition of the mask within +-range; NaN if none.
// Scanned in 2 px steps, nearest first, then bisected to half a pixel: a
// wide range costs a quarter of a half-pixel scan. (A part of the mask
// thinner than the step can be missed; a head's outline has none.)
double OutlineOffset(const CalibrationView& view, const Eigen::Vector2d& origin,
                     const Eigen::Vector2d& direction, double range) {
  constexpr double kScanStep = 2.0, kResolution = 0.5;
  const int steps = static_cast<int>(std::ceil(range / kScanStep));
  const auto inside = [&](double t) { return view.InSilhouette(origin + t * direction); };
  // Transition between samples k and k + 1, nearest to 0 first.
  for (int d = 0; d <= steps; ++d) {
    for (const int k : {d, -d - 1}) {
      if (k < -steps || k + 1 > steps) continue;
      double in = k * kScanStep, out = (k + 1) * kScanStep;
      if (!inside(in) || inside(out)) continue;
      while (out - in > kResolution) {
        const double mid = 0.5 * (in + out);
        (inside(mid) ? in : out) = mid;
      }
      return 0.5 * (in + out);
    }
  }
  return std::nan("");
}

// Samples of the mask's outline, at most one per kSpacing x kSpacing cell:
// each half a pixel from a head pixel towards a background 4-neighbour. The
// image's border is no outline (the head leaves the picture there).
std::vector<Eigen::Vector2d> OutlineSamples(const CalibrationView& view) {
  constexpr int kSpacing = 4;
  std::vector<Eigen::Vector2d> samples;
  if (!view.HasSilhouette()) return samples;
  const int width = view.width, height = view.height;
  const int cols = (width + kSpacing - 1) / kSpacing;
  std::vector<uint8_t> taken(static_cast<size_t>(cols) * ((height + kSpacing - 1) / kSpacing), 0);
  const auto head = [&](int x, int y) {
    return view.silhouette[static_cast<size_t>(y) * width + x] != 0;
  };
  constexpr std::array<std::array<int, 2>, 4> kNeighbours = {{{1, 0}, {-1, 0}, {0, 1}, {0, -1}}};
  for (int y = 1; y + 1 < height; ++y) {
    for (int x = 1; x + 1 < width; ++x) {
      if (!head(x, y)) continue;
      uint8_t& cell = taken[static_cast<size_t>(y / kSpacing) * cols + x / kSpacing];
      if (cell) continue;
      for (const auto& [dx, dy] : kNeighbours) {
        if (head(x + dx, y + dy)) continue;
        cell = 1;
        samples.emplace_back(x + 0.5 * dx, y + 0.5 * dy);
        break;
      }
    }
  }
  return samples;
}

}  // namespace

SilhouetteMatcher::SilhouetteMatcher(const Faces& faces, const std::vector<CalibrationView>& views,
                                     const SilhouetteOptions& options, std::vector<bool> use_vertex)
    : faces_(faces), views_(views), options_(options), use_vertex_(std::move(use_vertex)) {
  options_.Check();
  for (const auto& e : InteriorEdges(faces_)) {
    const bool used =
        use_vertex_.empty() || (static_cast<size_t>(std::max(e[0], e[1])) < use_vertex_.size() &&
                                use_vertex_[e[0]] && use_vertex_[e[1]]);
    if (used) edges_.push_back({e[0], e[1], e[2], e[3]});
  }
  centers_.reserve(views_.size());
  for (const CalibrationView& view : views_) centers_.push_back(view.Center());
  outline_.resize(views_.size());
  if (options_.outline_weight > 0 && options_.region == "head") {
    ParallelFor(static_cast<int>(views_.size()), 0,
                [&](int v) { outline_[v] = OutlineSamples(views_[v]); });
  }
}

std::vector<RayTarget> SilhouetteMatcher::Rays(const Vertices& vertices,
                                               SilhouetteMatchStats* stats) const {
  SilhouetteMatchStats total;
  std::vector<RayTarget> rays;
  if (vertices.rows() == 0 || faces_.rows() == 0) {
    if (stats) *stats = total;
    return rays;
  }
  Eigen::MatrixX3d face_normal(faces_.rows(), 3), face_center(faces_.rows(), 3);
  for (int f = 0; f < faces_.rows(); ++f) {
    const Eigen::Vector3d p0 = vertices.row(faces_(f, 0)), p1 = vertices.row(faces_(f, 1)),
                          p2 = vertices.row(faces_(f, 2));
    face_normal.row(f) = (p1 - p0).cross(p2 - p0).normalized().transpose();
    face_center.row(f) = ((p0 + p1 + p2) / 3.0).transpose();
  }
  const int n = static_cast<int>(views_.size());
  std::vector<std::vector<RayTarget>> per_view(n);
  std::vector<SilhouetteMatchStats> per_view_stats(n);
  ParallelFor(n, 0, [&](int v) {
    per_view[v] = ViewRays(vertices, face_normal, face_center, v, &per_view_stats[v]);
  });
  double squared_error_sum = 0, outline_squared_error_sum = 0;
  for (int v = 0; v < n; ++v) {
    const SilhouetteMatchStats& s = per_view_stats[v];
    total.views += s.views;
    total.rim_points += s.rim_points;
    total.matched += s.matched;
    squared_error_sum += s.rms_px * s.rms_px * s.matched;
    total.outline_samples += s.outline_samples;
    total.outline_matched += s.outline_matched;
    outline_squared_error_sum += s.outline_rms_px * s.outline_rms_px * s.outline_matched;
    rays.insert(rays.end(), per_view[v].begin(), per_view[v].end());
  }
  if (total.matched > 0) total.rms_px = std::sqrt(squared_error_sum / total.matched);
  if (total.outline_matched > 0) {
    total.outline_rms_px = std::sqrt(outline_squared_error_sum / total.outline_matched);
  }
  if (stats) *stats = total;
  return rays;
}

std::vector<RayTarget> SilhouetteMatcher::ViewRays(const Vertices& vertices,
                                                   const Eigen::MatrixX3d& face_normal,
                                                   const Eigen::MatrixX3d& face_center, int v,
                                                   SilhouetteMatchStats* stats) const {
  std::vector<RayTarget> rays;
  SilhouetteMatchStats& s = *stats;
  const CalibrationView& view = views_[v];
  if (!view.registered || !view.HasSilhouette()) return rays;
  s.views = 1;
  const Eigen::Vector3d& center = centers_[v];
  // Projection of every vertex; a vertex behind the camera disables the
  // view (a head photo never has one).
  std::vector<Eigen::Vector2d> pixel(vertices.rows());
  for (int i = 0; i < vertices.rows(); ++i) {
    const Eigen::Vector3d x = vertices.row(i).transpose();
    if (view.ToCamera(x).z() <= 0) return rays;
    pixel[i] = view.Project(x);
  }
  std::vector<bool> front(faces_.rows());
  for (int f = 0; f < faces_.rows(); ++f) {
    front[f] = face_normal.row(f).dot(center.transpose() - face_center.row(f)) > 0;
  }
  // The faces turned towards the camera cover the projection of a closed
  // surface; the back faces would only add work.
  constexpr double kCoverageDownscale = 2.0;
  const Coverage coverage(pixel, faces_, front, view.width, view.height, kCoverageDownscale);
  // An inner contour (the side of the nose, the rim of an ear in front of
  // the head) has the mesh somewhere beyond it within the search range.
  const auto outer = [&](const Eigen::Vector2d& p, const Eigen::Vector2d& outward) {
    for (double d = 1.5 * kCoverageDownscale; d <= options_.search_px + 2 * kCoverageDownscale;
         d += kCoverageDownscale) {
      if (coverage.Covered(p + d * outward)) return false;
    }
    return true;
  };

  double squared_error_sum = 0;
  std::vector<RimPoint> rim;  // for the outline-to-rim matches
  // The occluding contour of the polygons: edges between a face turned
  // towards the camera and one turned away. On the outer outline, the
  // rendered mask's boundary runs exactly along them.
  for (const Edge& e : edges_) {
    if (front[e.left] == front[e.right]) continue;
    const Eigen::Vector3d x = 0.5 * (vertices.row(e.a) + vertices.row(e.b)).transpose();
    const Eigen::Vector3d n = (face_normal.row(e.left) + face_normal.row(e.right)).transpose();
    if (!(n.norm() > 1e-9)) continue;
    const Eigen::Vector2d p = view.Project(x);
    // The outward direction in the image: perpendicular to the projected
    // edge, on the side the (mean) normal points to.
    const Eigen::Vector2d along = pixel[e.b] - pixel[e.a];
    if (!(along.norm() > 1e-9)) continue;
    Eigen::Vector2d outward = Eigen::Vector2d(-along.y(), along.x()).normalized();
    const double step = 0.1 * (vertices.row(e.a) - vertices.row(e.b)).norm();
    if ((view.Project(x + step * n.normalized()) - p).dot(outward) < 0) outward = -outward;
    if (!outer(p, outward)) continue;
    ++s.rim_points;
    rim.push_back({p, outward, along.norm(), e.a, e.b});
    const double offset = OutlineOffset(view, p, outward, options_.search_px);
    if (!std::isfinite(offset)) continue;
    ++s.matched;
    squared_error_sum += offset * offset;
    rays.push_back(RimRay(v, rim.back(), offset));
  }
  if (s.matched > 0) s.rms_px = std::sqrt(squared_error_sum / s.matched);
  AppendOutlineRays(rim, v, &rays, &s);
  return rays;
}

RayTarget SilhouetteMatcher::RimRay(int v, const RimPoint& rim, double offset_px) const {
  const CalibrationView& view = views_[v];
  RayTarget r;
  r.landmark = 0;
  r.view = v;
  r.point.vertices = Eigen::Vector3i(rim.a, rim.b, rim.a);
  r.point.weights = Eigen::Vector3d(0.5, 0.5, 0);
  r.origin = centers_[v];
  r.direction = view.RayDirection(rim.pixel + offset_px * rim.outward);
  const double u = offset_px / options_.robust_px;
  r.weight = 1.0 / (1.0 + u * u);
  return r;
}

void SilhouetteMatcher::AppendOutlineRays(const std::vector<RimPoint>& rim, int v,
                                          std::vector<RayTarget>* rays,
                                          SilhouetteMatchStats* stats) const {
  const std::vector<Eigen::Vector2d>& outline = outline_[v];
  if (outline.empty() || rim.empty()) return;
  const double max_squared = options_.search_px * options_.search_px;
  std::vector<RayTarget> reverse;
  double squared_error_sum = 0;
  for (const Eigen::Vector2d& q : outline) {
    ++stats->outline_samples;
    int nearest = -1;
    double nearest_squared = max_squared;
    for (size_t j = 0; j < rim.size(); ++j) {
      const double d2 = (rim[j].pixel - q).squaredNorm();
      if (d2 <= nearest_squared) nearest_squared = d2, nearest = static_cast<int>(j);
    }
    if (nearest < 0) continue;
    // Only across the rim, within 60 degrees of its normal (plus the
    // spacing of rim points, about an edge): along it, the outline belongs
    // to something the rim does not bound (the open neck). The pull, too, is
    // across the rim only, as for the rim-to-outline matches: along it, it
    // would drag C's vertices over the surface.
    const RimPoint& p = rim[nearest];
    const Eigen::Vector2d offset = q - p.pixel;
    const double across = offset.dot(p.outward);
    const double along = std::abs(offset.x() * p.outward.y() - offset.y() * p.outward.x());
    if (along > p.edge_px + std::sqrt(3.0) * std::abs(across)) continue;
    ++stats->outline_matched;
    squared_error_sum += across * across;
    reverse.push_back(RimRay(v, p, across));
  }
  if (reverse.empty()) return;
  stats->outline_rms_px = std::sqrt(squared_error_sum / reverse.size());
  // Together as much as the rim-to-outline matches of the view, times
  // outline_weight, whatever the outline's sampling and the mesh's density.
  const double scale =
      options_.outline_weight * std::max(1, stats->matched) / static_cast<double>(reverse.size());
  for (RayTarget& r : reverse) {
    r.weight *= scale;
    rays->push_back(r);
  }
}

}  // namespace headfit
