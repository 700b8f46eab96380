#include "calibration/nonrigid.h"

#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <mutex>
#include <cstdint>
#include <sstream>
#include <unordered_map>
#include <utility>
#ifdef HEADFIT_HAVE_CHOLMOD
#include <Eigen/CholmodSupport>
#endif

#include "calibration/rigid_alignment.h"
#include "core/config.h"
#include "core/error.h"
#include "core/log.h"

namespace headfit {

const OptionSchema<NonrigidOptions>& NonrigidOptions::Schema() {
  using O = NonrigidOptions;
  static const OptionSchema<O> schema =
      OptionSchema<O>("calibrate")
          .Text("deformation", &O::deformation, {"displacement", "affine"},
                "A 3-vector per vertex after one global affine map, or a 4x3 map per vertex "
                "(about 5x slower, no more accurate on the synthetic sets).")
          .NumberList("stiffness_schedule", &O::stiffness_schedule, Range::Above(0),
                      "Stiffness per level of the affine deformation, stiff to soft.")
          .NumberList("displacement_stiffness_schedule", &O::displacement_stiffness_schedule,
                      Range::Above(0),
                      "Stiffness per level of the displacement deformation (membrane term per "
                      "mean squared edge length, so independent of the mesh's resolution).")
          .Number("iterations_per_level", &O::iterations_per_level, Range::AtLeast(1),
                  "Correspondence and solve rounds per stiffness level.")
          .Number("nonrigid_gate_fraction", &O::gate_fraction_of_height, Range::Above(0),
                  "Points further than this fraction of the head height from the current "
                  "surface are ignored (hair, background, the inside of the mouth).")
          .Number("trim_fraction", &O::trim_fraction, Range::LeftOpen(0, 1),
                  "Of the gated points, this fraction with the smallest distances is kept.")
          .Number("robust_scale_fraction", &O::robust_scale_fraction, Range::Above(0),
                  "Smallest scale of the Cauchy kernel on point distances, fraction of the "
                  "head height.")
          .Number("point_weight", &O::point_weight, Range::AtLeast(0),
                  "Weight of all SfM points together (1 = as much as one point per vertex).")
          .Number("landmark_weight", &O::landmark_weight, Range::AtLeast(0),
                  "Weight of all triangulated 3D landmarks together, same normalisation.")
          .Number("ray_weight", &O::ray_weight, Range::AtLeast(0),
                  "Weight of all 2D landmark rays together: every view's landmarks pin C where "
                  "the points' depth is uncertain.")
          .Number("silhouette_weight", &O::silhouette_weight, Range::AtLeast(0),
                  "Weight of all silhouette rim rays together.")
          .Number("max_flipped_fraction", &O::max_flipped_fraction, Range::RightOpen(0, 1),
                  "A level that flips more than this fraction of faces is rejected and the "
                  "previous level kept.");
  return schema;
}

void NonrigidOptions::Check() const {
  Schema().CheckValues(*this);
  const char* schedule_key = deformation == "displacement"
                                 ? "calibrate.displacement_stiffness_schedule"
                                 : "calibrate.stiffness_schedule";
  const std::vector<double>& schedule = Schedule();
  CheckOption(!schedule.empty(), schedule_key, "needs at least one level");
  CheckOption(translation_stiffness > 0, "calibrate.translation_stiffness", "must be > 0");
  CheckOption(identity_weight > 0, "calibrate.identity_weight", "must be > 0");
}

double FlippedFaceFraction(const Vertices& reference, const Vertices& deformed,
                           const Faces& faces) {
  if (faces.rows() == 0) return 0.0;
  int flipped = 0;
  for (int f = 0; f < faces.rows(); ++f) {
    auto normal = [&](const Vertices& v) {
      const Eigen::Vector3d a = v.row(faces(f, 0)), b = v.row(faces(f, 1)), c = v.row(faces(f, 2));
      return Eigen::Vector3d((b - a).cross(c - a));
    };
    if (normal(reference).dot(normal(deformed)) < 0) ++flipped;
  }
  return static_cast<double>(flipped) / faces.rows();
}

namespace {

using Clock = std::chrono::steady_clock;

// The normal equations of the per-vertex problem with B unknowns per vertex
// and coordinate (B = 4: affine map, B = 1: displacement): BxB blocks on the
// vertex graph and Bx3 right-hand-side blocks. Data rows only couple the
// vertices of one face, i.e. edges. The matrix is symmetric and CHOLMOD reads
// only its lower triangle, so only blocks (i, j) with i >= j are stored, in a
// compressed-column pattern built once: every solve then adds into the values in place (no
// triplets, no re-sorting, no allocation), which is what made the assembly cost as much as the
// factorisation.
template <int B>
class NormalEquations {
 public:
  using Block = Eigen::Matrix<double, B, B>;
  using RhsBlock = Eigen::Matrix<double, B, 3>;
  using Lifted = Eigen::Matrix<double, B, 1>;

  // `pairs`: the coupled vertex pairs (i != j, each pair once, any order).
  NormalEquations(int num_vertices, const std::vector<std::pair<int, int>>& pairs)
      : n_(num_vertices) {
    // Block b = (row_vertex, col_vertex) with row_vertex >= col_vertex.
    std::vector<std::pair<int, int>> blocks;
    blocks.reserve(n_ + pairs.size());
    for (int i = 0; i < n_; ++i) blocks.emplace_back(i, i);
    for (const auto& [a, b] : pairs) blocks.emplace_back(std::max(a, b), std::min(a, b));
    std::vector<Eigen::Triplet<double>> triplets;
    triplets.reserve(blocks.size() * B * B);
    for (const auto& [i, j] : blocks) {
      for (int c = 0; c < B; ++c) {
        for (int r = 0; r < B; ++r) {
          if (i == j && r < c) continue;  // upper half of a diagonal block
          triplets.emplace_back(B * i + r, B * j + c, 0.0);
        }
      }
    }
    matrix_.resize(B * n_, B * n_);
    matrix_.setFromTriplets(triplets.begin(), triplets.end());
    matrix_.makeCompressed();
    // Offset of entry (Bi, Bj + c) in the value array, per block and column;
    // rows Bi..Bi+B-1 of a column follow it contiguously (rows are sorted).
    column_offset_.resize(blocks.size());
    const int* outer = matrix_.outerIndexPtr();
    const int* inner = matrix_.innerIndexPtr();
    for (size_t b = 0; b < blocks.size(); ++b) {
      const auto [i, j] = blocks[b];
      for (int c = 0; c < B; ++c) {
        const int col = B * j + c;
        const int first_row = i == j ? B * i + c : B * i;
        const int* pos = std::lower_bound(inner + outer[col], inner + outer[col + 1], first_row);
        // For a diagonal block, column c starts at row Bi + c; shift so that
        // offset + r addresses row Bi + r.
        column_offset_[b][c] = static_cast<int>(pos - inner) - (first_row - B * i);
      }
      if (i != j) block_of_[Key(i, j)] = static_cast<int>(b);
    }
    rhs_ = Eigen::MatrixXd::Zero(B * n_, 3);
    base_values_.assign(matrix_.nonZeros(), 0.0);
  }

  // Block index of pair (i, j), either order; diagonal blocks are i.
  int PairBlock(int i, int j) const {
    return i == j ? i : block_of_.at(Key(std::max(i, j), std::min(i, j)));
  }

  // Adds m to the stored lower block (i, j), i >= j.
  void AddLowerBlock(int i, int j, const Block& m) {
    if (i == j) {
      AddLower(i, m, true);
    } else {
      AddLower(block_of_.at(Key(i, j)), m, false);
    }
  }
  void AddDiagonal(int i, const Block& m) { AddLower(i, m, true); }
  void AddPair(int block, const Block& m) { AddLower(block, m, false); }
  void AddRhs(int i, const RhsBlock& m) { rhs_.template block<B, 3>(B * i, 0) += m; }

  // Data-independent part (stiffness, identity prior): saved once per level,
  // restored before every round of data terms.
  void SaveBase() {
    std::copy(matrix_.valuePtr(), matrix_.valuePtr() + matrix_.nonZeros(), base_values_.begin());
    base_rhs_ = rhs_;
  }
  void RestoreBase() {
    std::copy(base_values_.begin(), base_values_.end(), matrix_.valuePtr());
    rhs_ = base_rhs_;
  }
  void Clear() {
    std::fill(matrix_.valuePtr(), matrix_.valuePtr() + matrix_.nonZeros(), 0.0);
    rhs_.setZero();
  }

  // One data row: sum_k w_k * h_k^T X_{i_k} = target (3 columns), with h_k
  // the lifted template vertex (the caller moves any part of the vertex that
  // is not carried by the unknowns into the target).
  void AddPointRow(const BoundPoint& p, const std::vector<Lifted>& lifted,
                   const Eigen::Vector3d& target, double weight) {
    Lifted h[3];
    for (int k = 0; k < 3; ++k) h[k] = p.weights[k] * lifted[p.vertices[k]];
    for (int k = 0; k < 3; ++k) {
      if (p.weights[k] == 0) continue;
      for (int l = 0; l < 3; ++l) {
        if (p.weights[l] == 0) continue;
        const int a = p.vertices[k], b = p.vertices[l];
        // The symmetric partner (l, k) adds the transpose into the same
        // stored block, so off-diagonal pairs are added once, from a > b.
        if (a < b) continue;
        AddLowerBlock(a, b, weight * h[k] * h[l].transpose());
      }
      AddRhs(p.vertices[k], weight * h[k] * target.transpose());
    }
  }

  const Eigen::SparseMatrix<double>& Matrix() const { return matrix_; }
  const Eigen::MatrixXd& Rhs() const { return rhs_; }

 private:
  static uint64_t Key(int i, int j) {
    return (static_cast<uint64_t>(i) << 32) | static_cast<uint32_t>(j);
  }
  // Diagonal blocks store only rows r >= c.
  void AddLower(int block, const Block& m, bool diagonal) {
    double* values = matrix_.valuePtr();
    const auto& offsets = column_offset_[block];
    for (int c = 0; c < B; ++c) {
      for (int r = diagonal ? c : 0; r < B; ++r) values[offsets[c] + r] += m(r, c);
    }
  }

  int n_;
  Eigen::SparseMatrix<double> matrix_;
  std::vector<std::array<int, B>> column_offset_;
  std::unordered_map<uint64_t, int> block_of_;
  std::vector<double> base_values_;
  Eigen::MatrixXd rhs_, base_rhs_;
};

// How the unknowns X_i (B x 3 per vertex) make the deformed vertex:
// C_i = Rest(V_i) + X_i^T Lift(V_i).
//
// Affine (Amberg): X_i is a 4x3 map, Lift = [V 1], Rest = 0; the stiffness
// block of an edge is diag(1, 1, 1, gamma^2), the prior pulls X_i to the
// identity map.
struct AffineDeformation {
  static constexpr int kBlock = 4;
  static constexpr bool kGlobalAffineFirst = false;  // the stiff levels do it
  static Eigen::Vector4d Lift(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z(), 1.0}; }
  static Eigen::Vector3d Rest(const Eigen::Vector3d&) { return Eigen::Vector3d::Zero(); }
  static Eigen::Matrix4d EdgeStiffness(const NonrigidOptions& options) {
    const double g = options.translation_stiffness;
    return Eigen::Vector4d(1, 1, 1, g * g).asDiagonal();
  }
  static Eigen::Matrix<double, 4, 3> Prior() {
    Eigen::Matrix<double, 4, 3> identity = Eigen::Matrix<double, 4, 3>::Zero();
    identity.topRows<3>().setIdentity();
    return identity;
  }
};

// Displacement: X_i = d_i^T (1x3), Lift = 1, Rest = V; the stiffness block
// of an edge is 1 (membrane), the prior pulls d_i to zero.
struct DisplacementDeformation {
  static constexpr int kBlock = 1;
  static constexpr bool kGlobalAffineFirst = true;
  static Eigen::Matrix<double, 1, 1> Lift(const Eigen::Vector3d&) {
    return Eigen::Matrix<double, 1, 1>::Ones();
  }
  static Eigen::Vector3d Rest(const Eigen::Vector3d& v) { return v; }
  static Eigen::Matrix<double, 1, 1> EdgeStiffness(const NonrigidOptions&) {
    return Eigen::Matrix<double, 1, 1>::Ones();
  }
  static Eigen::Matrix<double, 1, 3> Prior() { return Eigen::Matrix<double, 1, 3>::Zero(); }
};

std::vector<std::pair<int, int>> UniqueEdges(const Faces& faces) {
  std::vector<std::pair<int, int>> edges;
  edges.reserve(faces.rows() * 3);
  for (int f = 0; f < faces.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      int a = faces(f, k), b = faces(f, (k + 1) % 3);
      if (a > b) std::swap(a, b);
      edges.emplace_back(a, b);
    }
  }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  return edges;
}

struct PointMatch {
  int index;
  BoundPoint point;
  Eigen::Vector3d target;
  double distance;
};

// Gated, trimmed closest-surface matches of the data points.
std::vector<PointMatch> MatchPoints(const Eigen::Matrix3Xd& points, const Vertices& current,
                                    const Faces& faces, const NonrigidOptions& options) {
  std::vector<PointMatch> matches;
  if (points.cols() == 0) return matches;
  const SurfaceQuery query(current, faces);
  for (int j = 0; j < points.cols(); ++j) {
    const SurfacePoint s = query.Closest(points.col(j));
    if (s.face < 0 || !(s.distance < options.gate_fraction_of_height)) continue;
    PointMatch m;
    m.index = j;
    m.point.vertices = faces.row(s.face).transpose();
    m.point.weights = s.barycentric;
    m.target = points.col(j);
    m.distance = s.distance;
    matches.push_back(m);
  }
  std::sort(matches.begin(), matches.end(),
            [](const PointMatch& a, const PointMatch& b) { return a.distance < b.distance; });
  const size_t keep = static_cast<size_t>(std::ceil(options.trim_fraction * matches.size()));
  matches.resize(std::min(matches.size(), keep));
  return matches;
}

Eigen::Vector3d RayTargetFor(const RayTarget& ray, const Eigen::Vector3d& x) {
  const double t = std::max(ray.direction.dot(x - ray.origin), 0.0);
  return ray.origin + t * ray.direction;
}

// RMS distance of the rays' bound points to their rays (0 without rays).
double RmsRayDistance(const std::vector<RayTarget>& rays, const Vertices& current) {
  double sum = 0;
  for (const auto& r : rays) {
    const Eigen::Vector3d x = r.point.On(current);
    sum += (x - RayTargetFor(r, x)).squaredNorm();
  }
  return rays.empty() ? 0.0 : std::sqrt(sum / rays.size());
}

// `rims`: the silhouette rays of the level's last round (matched before its
// solve; re-matching them costs as much as a round's rim search).
void Evaluate(const NonrigidData& data, const std::vector<PointMatch>& matches,
              const std::vector<RayTarget>& rims, const Vertices& current,
              NonrigidLevelReport* report) {
  double sum = 0;
  for (const auto& m : matches) sum += (m.point.On(current) - m.target).squaredNorm();
  report->num_points = static_cast<int>(matches.size());
  report->rms_points = matches.empty() ? 0.0 : std::sqrt(sum / matches.size());
  sum = 0;
  for (const auto& l : data.landmarks) sum += (l.point.On(current) - l.target).squaredNorm();
  report->rms_landmarks = data.landmarks.empty() ? 0.0 : std::sqrt(sum / data.landmarks.size());
  report->rms_rays = RmsRayDistance(data.rays, current);
  if (data.silhouette_rays) {
    report->num_silhouette = static_cast<int>(rims.size());
    report->rms_silhouette = RmsRayDistance(rims, current);
  }
}

#ifdef HEADFIT_HAVE_CHOLMOD
using SparseSolver = Eigen::CholmodSupernodalLLT<Eigen::SparseMatrix<double>>;
#else
using SparseSolver = Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>>;
#endif

std::mutex& SparseSolverMutex() {
  static std::mutex mutex;
  return mutex;
}

// Nested dissection (METIS) gives a ~30% cheaper factor than CHOLMOD's
// default minimum-degree choice on closed head meshes; fall back to the
// default when this CHOLMOD has no METIS.
void AnalyzePattern(const Eigen::SparseMatrix<double>& matrix, SparseSolver* solver) {
#ifdef HEADFIT_HAVE_CHOLMOD
  solver->cholmod().nmethods = 1;
  solver->cholmod().method[0].ordering = CHOLMOD_METIS;
  solver->analyzePattern(matrix);
  if (solver->info() == Eigen::Success) return;
  solver->cholmod().nmethods = 0;
#endif
  solver->analyzePattern(matrix);
  if (solver->info() != Eigen::Success) {
    throw StageError("non-rigid step: the sparse system could not be analysed");
  }
}

// Preconditioned conjugate gradients on A x = b (A: lower triangle stored),
// preconditioned by a factor of a nearby matrix, from the start value in *x.
// False when it does not reach the tolerance quickly (the caller then
// re-factorises).
bool RefineWithFactor(const Eigen::SparseMatrix<double>& lower, const Eigen::MatrixXd& b,
                      const SparseSolver& factor, Eigen::MatrixXd* x) {
  constexpr int kMaxIterations = 25;
  constexpr double kRelativeTolerance = 1e-6;
  if (x->rows() != b.rows() || x->cols() != b.cols()) return false;
  const auto a = lower.selfadjointView<Eigen::Lower>();
  Eigen::MatrixXd r = b - a * (*x);
  const Eigen::RowVectorXd b_norm = b.colwise().norm().cwiseMax(1e-300);
  Eigen::MatrixXd z = factor.solve(r);
  Eigen::MatrixXd p = z;
  Eigen::RowVectorXd rz = (r.cwiseProduct(z)).colwise().sum();
  const auto converged = [&] {
    return ((r.colwise().norm().array() / b_norm.array()) <= kRelativeTolerance).all();
  };
  for (int k = 0; k < kMaxIterations; ++k) {
    if (converged()) return true;
    const Eigen::MatrixXd ap = a * p;
    const Eigen::RowVectorXd pap = (p.cwiseProduct(ap)).colwise().sum();
    for (int c = 0; c < b.cols(); ++c) {
      if (!(pap[c] > 0)) continue;  // this column has converged exactly
      const double alpha = rz[c] / pap[c];
      x->col(c) += alpha * p.col(c);
      r.col(c) -= alpha * ap.col(c);
    }
    z = factor.solve(r);
    const Eigen::RowVectorXd rz_next = (r.cwiseProduct(z)).colwise().sum();
    for (int c = 0; c < b.cols(); ++c) {
      const double beta = rz[c] > 0 ? rz_next[c] / rz[c] : 0.0;
      p.col(c) = z.col(c) + beta * p.col(c);
    }
    rz = rz_next;
  }
  return converged();
}

// The stiff-to-soft levels on the unit-height template `tmpl`, for one
// parametrisation; residuals in the unit frame (`height` only scales the
// per-level log line to the caller's units).
template <class Deformation>
NonrigidResult RunLevels(const Vertices& tmpl, const Faces& faces, const NonrigidData& data,
                         const NonrigidOptions& options, double height) {
  constexpr int B = Deformation::kBlock;
  using Equations = NormalEquations<B>;
  using Block = typename Equations::Block;
  const int n = static_cast<int>(tmpl.rows());
  NonrigidResult result;

  const std::vector<std::pair<int, int>> edges = UniqueEdges(faces);
  Equations equations(n, edges);
  std::vector<int> edge_blocks(edges.size());
  for (size_t e = 0; e < edges.size(); ++e) {
    edge_blocks[e] = equations.PairBlock(edges[e].first, edges[e].second);
  }
  // Lifted template vertices and the part of each vertex not carried by the
  // unknowns (C_i = rest_i + X_i^T lifted_i).
  std::vector<typename Equations::Lifted> lifted(n);
  Vertices rest(n, 3);
  for (int i = 0; i < n; ++i) {
    lifted[i] = Deformation::Lift(tmpl.row(i).transpose());
    rest.row(i) = Deformation::Rest(tmpl.row(i).transpose()).transpose();
  }
  // The displacement membrane sum ||d_i - d_j||^2 grows with the squared
  // edge length, the data terms (normalised to one point per vertex) do not:
  // dividing by the mean squared edge length makes the stiffness independent
  // of the mesh resolution. The affine term compares maps, not positions.
  double edge_scale = 1.0, mean_squared_edge = 0.0;
  for (const auto& [a, b] : edges) mean_squared_edge += (tmpl.row(a) - tmpl.row(b)).squaredNorm();
  if (!edges.empty()) mean_squared_edge /= edges.size();
  if (B == 1 && mean_squared_edge > 0) edge_scale = 1.0 / mean_squared_edge;
  const Block edge_stiffness = Deformation::EdgeStiffness(options);
  const Eigen::Matrix<double, B, 3> prior = Deformation::Prior();

  SparseSolver solver;
  bool pattern_known = false;
  Eigen::MatrixXd x;  // the unknowns, B rows per vertex

  double landmark_total = 0;
  for (const auto& l : data.landmarks) landmark_total += l.weight;
  // Rays weighted together by `weight` (normalised to one row per vertex),
  // each to the closest point of its ray to the current bound point.
  const auto sink_rays = [n](const std::vector<RayTarget>& rays, double weight,
                             const Vertices& current, const auto& sink) {
    double total = 0;
    for (const auto& r : rays) total += r.weight;
    if (!(total > 0)) return;
    const double each = weight * n / total;
    for (const auto& r : rays) sink(r.point, RayTargetFor(r, r.point.On(current)), each * r.weight);
  };
  // Calls sink(bound point, target, weight) for every data row at the
  // current surface: gated, trimmed, Cauchy-weighted point matches, the 3D
  // landmarks and the closest points on the 2D landmarks' viewing rays.
  std::vector<RayTarget> rims;  // the last round's silhouette rays
  const auto for_each_data_row = [&](const Vertices& current, const auto& sink) {
    const std::vector<PointMatch> matches = MatchPoints(data.points, current, faces, options);
    if (!matches.empty()) {
      const double each = options.point_weight * n / matches.size();
      // The kernel widens while the surface is still far from the data
      // (early, stiff levels), so that distant inliers are not ignored.
      const double c =
          std::max(options.robust_scale_fraction, matches[matches.size() / 2].distance);
      for (const auto& m : matches) {
        const double robust = 1.0 / (1.0 + (m.distance / c) * (m.distance / c));
        sink(m.point, m.target, each * robust);
      }
    }
    if (landmark_total > 0) {
      const double each = options.landmark_weight * n / landmark_total;
      for (const auto& l : data.landmarks) sink(l.point, l.target, each * l.weight);
    }
    sink_rays(data.rays, options.ray_weight, current, sink);
    if (data.silhouette_rays && options.silhouette_weight > 0) {
      rims = data.silhouette_rays(current);
      sink_rays(rims, options.silhouette_weight, current, sink);
    }
  };

  // A membrane pays for every global stretch (a wider or taller head is a
  // large displacement far from the centre) where the affine variant's
  // stiff levels get it for free; so the displacement variant first fits
  // one affine map of the whole template to the data and measures the
  // displacements from that.
  Vertices current = tmpl;
  if (Deformation::kGlobalAffineFirst) {
    const Eigen::Matrix<double, 4, 3> identity = AffineDeformation::Prior();
    for (int it = 0; it < options.iterations_per_level; ++it) {
      Eigen::Matrix4d m = options.identity_weight * n * Eigen::Matrix4d::Identity();
      Eigen::Matrix<double, 4, 3> rhs = options.identity_weight * n * identity;
      for_each_data_row(
          current, [&](const BoundPoint& p, const Eigen::Vector3d& target, double weight) {
            Eigen::Vector4d h = Eigen::Vector4d::Zero();
            for (int k = 0; k < 3; ++k) {
              h += p.weights[k] * AffineDeformation::Lift(tmpl.row(p.vertices[k]).transpose());
            }
            m += weight * h * h.transpose();
            rhs += weight * h * target.transpose();
          });
      const Eigen::Matrix<double, 4, 3> map = m.ldlt().solve(rhs);
      if (!map.allFinite()) break;
      for (int i = 0; i < n; ++i) {
        current.row(i) = AffineDeformation::Lift(tmpl.row(i).transpose()).transpose() * map;
      }
    }
    for (int i = 0; i < n; ++i) {
      rest.row(i) = Deformation::Rest(current.row(i).transpose()).transpose();
    }
  }
  // One data row: the bound point of the deformed mesh to `target`.
  const auto add_point = [&](const BoundPoint& p, const Eigen::Vector3d& target, double weight) {
    equations.AddPointRow(p, lifted, target - p.On(rest), weight);
  };

  for (double stiffness : options.Schedule()) {
    const auto start = Clock::now();
    NonrigidLevelReport report;
    report.stiffness = stiffness;
    const Vertices before_level = current;
    // Stiffness and identity prior do not change within a level.
    equations.Clear();
    {
      const Block s = stiffness * edge_scale * edge_stiffness;
      for (size_t e = 0; e < edges.size(); ++e) {
        equations.AddDiagonal(edges[e].first, s);
        equations.AddDiagonal(edges[e].second, s);
        equations.AddPair(edge_blocks[e], -s);
      }
      for (int i = 0; i < n; ++i) {
        equations.AddDiagonal(i, options.identity_weight * Block::Identity());
        equations.AddRhs(i, options.identity_weight * prior);
      }
      equations.SaveBase();
    }
    for (int it = 0; it < options.iterations_per_level; ++it) {
      equations.RestoreBase();
      for_each_data_row(current, add_point);
      const Eigen::SparseMatrix<double>& matrix = equations.Matrix();
      // CHOLMOD's supernodal factor runs on the system's BLAS, and two
      // threads factorising at once (the uncertainty's resampled faces run
      // one per core) failed nearly every factorisation on Debian 12's:
      // one solver at a time; the rest of a level runs in parallel.
      const std::lock_guard<std::mutex> one_factorisation_at_a_time(SparseSolverMutex());
      if (!pattern_known) {
        AnalyzePattern(matrix, &solver);
        pattern_known = true;
      }
      // Rounds after the first of a level change only the data terms (new
      // matches, reweighting), so the level's factor is a near-exact
      // preconditioner: a few conjugate-gradient steps from the previous
      // solution replace a full re-factorisation (which costs ~1 GFLOP on
      // the 6762-vertex sample head with the affine parametrisation).
      if (it == 0 || !RefineWithFactor(matrix, equations.Rhs(), solver, &x)) {
        solver.factorize(matrix);
        if (solver.info() != Eigen::Success) {
          throw StageError("non-rigid step: the sparse system could not be factorised");
        }
        x = solver.solve(equations.Rhs());
        ++result.factorizations;
      }
      ++result.rounds;
      Vertices next(n, 3);
      for (int i = 0; i < n; ++i) {
        next.row(i) = rest.row(i) + lifted[i].transpose() * x.template block<B, 3>(B * i, 0);
      }
      if (!next.allFinite()) throw StageError("non-rigid step: the solve diverged");
      const double change = (next - current).rowwise().norm().maxCoeff();
      current = next;
      // Converged within the level: nothing moved 0.01% of the height.
      if (change < 1e-4) break;
    }
    Evaluate(data, MatchPoints(data.points, current, faces, options), rims, current, &report);
    report.flipped_fraction = FlippedFaceFraction(tmpl, current, faces);
    report.seconds = std::chrono::duration<double>(Clock::now() - start).count();
    if (report.flipped_fraction > options.max_flipped_fraction) {
      report.accepted = false;
      current = before_level;
      std::ostringstream msg;
      msg << "non-rigid step: stiffness " << stiffness << " folds "
          << 100.0 * report.flipped_fraction
          << "% of the faces; keeping the previous, stiffer level";
      result.warnings.push_back(msg.str());
      LogWarning(msg.str());
      result.levels.push_back(report);
      break;
    }
    // As each level ends: a long registration shows its progress.
    std::ostringstream msg;
    msg << "non-rigid " << options.deformation << " level stiffness=" << stiffness << ": points "
        << report.num_points << " rms " << report.rms_points * height << ", landmarks rms "
        << report.rms_landmarks * height << ", rays rms " << report.rms_rays * height;
    if (data.silhouette_rays) {
      msg << ", silhouette " << report.num_silhouette << " rms " << report.rms_silhouette * height;
    }
    msg << " (" << report.seconds << " s)";
    LogVerbose(msg.str());
    result.levels.push_back(report);
  }
  result.vertices = current;
  return result;
}

}  // namespace

NonrigidResult DeformNonrigid(const Mesh& mesh, const NonrigidData& data_in,
                              const NonrigidOptions& options) {
  options.Check();
  const int n = mesh.num_vertices();
  if (n == 0) {
    NonrigidResult result;
    result.vertices = mesh.vertices;
    return result;
  }

  // Work at unit height around the template's centroid, so that every
  // fraction and weight means the same for mm and for arbitrary SfM units.
  const Eigen::RowVector3d center = mesh.vertices.colwise().mean();
  const double height = BoundingBoxSize(mesh.vertices).maxCoeff();
  if (!(height > 0)) throw StageError("non-rigid step: the template mesh has no extent");
  auto to_unit = [&](const Eigen::Vector3d& x) {
    return Eigen::Vector3d((x - center.transpose()) / height);
  };
  const Vertices tmpl = (mesh.vertices.rowwise() - center) / height;
  NonrigidData data = data_in;
  for (int j = 0; j < data.points.cols(); ++j) data.points.col(j) = to_unit(data.points.col(j));
  for (auto& l : data.landmarks) l.target = to_unit(l.target);
  for (auto& r : data.rays) {
    r.origin = to_unit(r.origin);
    r.direction.normalize();
  }
  if (data_in.silhouette_rays) {
    // The caller finds rims in its own frame.
    data.silhouette_rays = [&](const Vertices& unit) {
      const Vertices caller = (unit * height).rowwise() + center;
      std::vector<RayTarget> rims = data_in.silhouette_rays(caller);
      for (auto& r : rims) {
        r.origin = to_unit(r.origin);
        r.direction.normalize();
      }
      return rims;
    };
  }

  NonrigidResult result =
      options.deformation == "displacement"
          ? RunLevels<DisplacementDeformation>(tmpl, mesh.faces, data, options, height)
          : RunLevels<AffineDeformation>(tmpl, mesh.faces, data, options, height);
  // Back to the caller's frame; residuals reported in the caller's units.
  for (auto& r : result.levels) {
    r.rms_points *= height;
    r.rms_landmarks *= height;
    r.rms_rays *= height;
    r.rms_silhouette *= height;
  }
  result.vertices = (result.vertices * height).rowwise() + center;
  return result;
}

}  // namespace headfit
