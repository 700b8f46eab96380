#include "calibration/nonrigid.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <sstream>
#include <unordered_map>
#include <utility>

#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#ifdef HEADFIT_HAVE_CHOLMOD
#include <Eigen/CholmodSupport>
#endif

#include "calibration/rigid_alignment.h"
#include "core/config.h"
#include "core/error.h"
#include "core/log.h"

namespace headfit {

void NonrigidOptions::Check() const {
  CheckOption(!stiffness_schedule.empty(), "calibrate.stiffness_schedule",
              "needs at least one level");
  for (size_t i = 0; i < stiffness_schedule.size(); ++i) {
    CheckOption(stiffness_schedule[i] > 0, "calibrate.stiffness_schedule",
                "every stiffness must be > 0");
  }
  CheckOption(iterations_per_level >= 1, "calibrate.iterations_per_level", "must be >= 1");
  CheckOption(gate_fraction_of_height > 0, "calibrate.nonrigid_gate_fraction", "must be > 0");
  CheckOption(trim_fraction > 0 && trim_fraction <= 1, "calibrate.trim_fraction",
              "must be in (0, 1]");
  CheckOption(robust_scale_fraction > 0, "calibrate.robust_scale_fraction", "must be > 0");
  CheckOption(point_weight >= 0, "calibrate.point_weight", "must be >= 0");
  CheckOption(landmark_weight >= 0, "calibrate.landmark_weight", "must be >= 0");
  CheckOption(ray_weight >= 0, "calibrate.ray_weight", "must be >= 0");
  CheckOption(translation_stiffness > 0, "calibrate.translation_stiffness", "must be > 0");
  CheckOption(identity_weight > 0, "calibrate.identity_weight", "must be > 0");
  CheckOption(max_flipped_fraction >= 0 && max_flipped_fraction < 1,
              "calibrate.max_flipped_fraction", "must be in [0, 1)");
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

// The normal equations of the affine-per-vertex problem: 4x4 blocks on the
// vertex graph and 4x3 right-hand-side blocks. Data rows only couple the
// vertices of one face, i.e. edges. The matrix is symmetric and CHOLMOD reads
// only its lower triangle, so only blocks (i, j) with i >= j are stored, in a
// compressed-column pattern built once: every solve then adds into the
// values in place (no triplets, no re-sorting, no allocation), which is what
// made the assembly cost as much as the factorisation.
class NormalEquations {
 public:
  NormalEquations(int num_vertices, const std::vector<std::pair<int, int>>& edges)
      : n_(num_vertices) {
    // Block b = (row_vertex, col_vertex) with row_vertex >= col_vertex.
    std::vector<std::pair<int, int>> blocks;
    blocks.reserve(n_ + edges.size());
    for (int i = 0; i < n_; ++i) blocks.emplace_back(i, i);
    for (const auto& [a, b] : edges) blocks.emplace_back(std::max(a, b), std::min(a, b));
    std::vector<Eigen::Triplet<double>> triplets;
    triplets.reserve(blocks.size() * 16);
    for (const auto& [i, j] : blocks) {
      for (int c = 0; c < 4; ++c) {
        for (int r = 0; r < 4; ++r) {
          if (i == j && r < c) continue;  // upper half of a diagonal block
          triplets.emplace_back(4 * i + r, 4 * j + c, 0.0);
        }
      }
    }
    matrix_.resize(4 * n_, 4 * n_);
    matrix_.setFromTriplets(triplets.begin(), triplets.end());
    matrix_.makeCompressed();
    // Offset of entry (4i, 4j + c) in the value array, per block and column;
    // rows 4i..4i+3 of a column follow it contiguously (rows are sorted).
    column_offset_.resize(blocks.size());
    const int* outer = matrix_.outerIndexPtr();
    const int* inner = matrix_.innerIndexPtr();
    for (size_t b = 0; b < blocks.size(); ++b) {
      const auto [i, j] = blocks[b];
      for (int c = 0; c < 4; ++c) {
        const int col = 4 * j + c;
        const int first_row = i == j ? 4 * i + c : 4 * i;
        const int* pos = std::lower_bound(inner + outer[col], inner + outer[col + 1], first_row);
        // For a diagonal block, column c starts at row 4i + c; shift so that
        // offset + r addresses row 4i + r.
        column_offset_[b][c] = static_cast<int>(pos - inner) - (first_row - 4 * i);
      }
      if (i != j) block_of_[Key(i, j)] = static_cast<int>(b);
    }
    rhs_ = Eigen::MatrixXd::Zero(4 * n_, 3);
    base_values_.assign(matrix_.nonZeros(), 0.0);
  }

  // Block index of edge (i, j), either order; diagonal blocks are i.
  int EdgeBlock(int i, int j) const { return block_of_.at(Key(std::max(i, j), std::min(i, j))); }

  // Adds m to the stored lower block (i, j), i >= j.
  void AddLowerBlock(int i, int j, const Eigen::Matrix4d& m) {
    if (i == j) {
      AddLower(i, m, true);
    } else {
      AddLower(block_of_.at(Key(i, j)), m, false);
    }
  }
  void AddDiagonal(int i, const Eigen::Matrix4d& m) { AddLower(i, m, true); }
  void AddEdge(int block, const Eigen::Matrix4d& m) { AddLower(block, m, false); }
  void AddRhs(int i, const Eigen::Matrix<double, 4, 3>& m) { rhs_.block<4, 3>(4 * i, 0) += m; }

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

  // One data row: sum_k w_k * [v_k 1] X_{i_k} = target (3 columns).
  void AddPointRow(const BoundPoint& p, const Vertices& tmpl, const Eigen::Vector3d& target,
                   double weight) {
    Eigen::Vector4d h[3];
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d v = tmpl.row(p.vertices[k]);
      h[k] = p.weights[k] * Eigen::Vector4d(v.x(), v.y(), v.z(), 1.0);
    }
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
  void AddLower(int block, const Eigen::Matrix4d& m, bool diagonal) {
    double* values = matrix_.valuePtr();
    const auto& offsets = column_offset_[block];
    for (int c = 0; c < 4; ++c) {
      for (int r = diagonal ? c : 0; r < 4; ++r) values[offsets[c] + r] += m(r, c);
    }
  }

  int n_;
  Eigen::SparseMatrix<double> matrix_;
  std::vector<std::array<int, 4>> column_offset_;
  std::unordered_map<uint64_t, int> block_of_;
  std::vector<double> base_values_;
  Eigen::MatrixXd rhs_, base_rhs_;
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

void Evaluate(const NonrigidData& data, const std::vector<PointMatch>& matches,
              const Vertices& current, NonrigidLevelReport* report) {
  double sum = 0;
  for (const auto& m : matches) sum += (m.point.On(current) - m.target).squaredNorm();
  report->num_points = static_cast<int>(matches.size());
  report->rms_points = matches.empty() ? 0.0 : std::sqrt(sum / matches.size());
  sum = 0;
  for (const auto& l : data.landmarks) sum += (l.point.On(current) - l.target).squaredNorm();
  report->rms_landmarks = data.landmarks.empty() ? 0.0 : std::sqrt(sum / data.landmarks.size());
  sum = 0;
  for (const auto& r : data.rays) {
    const Eigen::Vector3d x = r.point.On(current);
    sum += (x - RayTargetFor(r, x)).squaredNorm();
  }
  report->rms_rays = data.rays.empty() ? 0.0 : std::sqrt(sum / data.rays.size());
}

#ifdef HEADFIT_HAVE_CHOLMOD
using SparseSolver = Eigen::CholmodSupernodalLLT<Eigen::SparseMatrix<double>>;
#else
using SparseSolver = Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>>;
#endif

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

}  // namespace

NonrigidResult DeformNonrigid(const Mesh& mesh, const NonrigidData& data_in,
                              const NonrigidOptions& options) {
  options.Check();
  const int n = mesh.num_vertices();
  NonrigidResult result;
  result.vertices = mesh.vertices;
  if (n == 0) return result;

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

  const std::vector<std::pair<int, int>> edges = UniqueEdges(mesh.faces);
  NormalEquations equations(n, edges);
  std::vector<int> edge_blocks(edges.size());
  for (size_t e = 0; e < edges.size(); ++e) {
    edge_blocks[e] = equations.EdgeBlock(edges[e].first, edges[e].second);
  }
  SparseSolver solver;
  bool pattern_known = false;
  Eigen::MatrixXd x;  // the affine transforms, 4 rows per vertex

  const Eigen::Vector4d g2(1, 1, 1, options.translation_stiffness * options.translation_stiffness);
  Eigen::Matrix<double, 4, 3> identity = Eigen::Matrix<double, 4, 3>::Zero();
  identity.topRows<3>().setIdentity();

  double landmark_total = 0, ray_total = 0;
  for (const auto& l : data.landmarks) landmark_total += l.weight;
  for (const auto& r : data.rays) ray_total += r.weight;

  Vertices current = tmpl;
  for (double stiffness : options.stiffness_schedule) {
    const auto start = Clock::now();
    NonrigidLevelReport report;
    report.stiffness = stiffness;
    const Vertices before_level = current;
    std::vector<PointMatch> matches;
    // Stiffness and identity prior do not change within a level.
    equations.Clear();
    {
      const Eigen::Matrix4d s = stiffness * g2.asDiagonal().toDenseMatrix();
      for (size_t e = 0; e < edges.size(); ++e) {
        equations.AddDiagonal(edges[e].first, s);
        equations.AddDiagonal(edges[e].second, s);
        equations.AddEdge(edge_blocks[e], -s);
      }
      for (int i = 0; i < n; ++i) {
        equations.AddDiagonal(i, options.identity_weight * Eigen::Matrix4d::Identity());
        equations.AddRhs(i, options.identity_weight * identity);
      }
      equations.SaveBase();
    }
    for (int it = 0; it < options.iterations_per_level; ++it) {
      matches = MatchPoints(data.points, current, mesh.faces, options);
      equations.RestoreBase();
      if (!matches.empty()) {
        const double each = options.point_weight * n / matches.size();
        // The kernel widens while the surface is still far from the data
        // (early, stiff levels), so that distant inliers are not ignored.
        const double c = std::max(options.robust_scale_fraction,
                                  matches[matches.size() / 2].distance);
        for (const auto& m : matches) {
          const double robust = 1.0 / (1.0 + (m.distance / c) * (m.distance / c));
          equations.AddPointRow(m.point, tmpl, m.target, each * robust);
        }
      }
      if (landmark_total > 0) {
        const double each = options.landmark_weight * n / landmark_total;
        for (const auto& l : data.landmarks) {
          equations.AddPointRow(l.point, tmpl, l.target, each * l.weight);
        }
      }
      if (ray_total > 0) {
        const double each = options.ray_weight * n / ray_total;
        for (const auto& r : data.rays) {
          const Eigen::Vector3d target = RayTargetFor(r, r.point.On(current));
          equations.AddPointRow(r.point, tmpl, target, each * r.weight);
        }
      }
      const Eigen::SparseMatrix<double>& matrix = equations.Matrix();
      if (!pattern_known) {
        AnalyzePattern(matrix, &solver);
        pattern_known = true;
      }
      // Rounds after the first of a level change only the data terms (new
      // matches, reweighting), so the level's factor is a near-exact
      // preconditioner: a few conjugate-gradient steps from the previous
      // solution replace a full re-factorisation (which costs ~1 GFLOP on
      // the 6762-vertex sample head).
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
        const Eigen::Vector4d h(tmpl(i, 0), tmpl(i, 1), tmpl(i, 2), 1.0);
        next.row(i) = h.transpose() * x.block<4, 3>(4 * i, 0);
      }
      if (!next.allFinite()) throw StageError("non-rigid step: the solve diverged");
      const double change = (next - current).rowwise().norm().maxCoeff();
      current = next;
      // Converged within the level: nothing moved 0.01% of the height.
      if (change < 1e-4) break;
    }
    Evaluate(data, MatchPoints(data.points, current, mesh.faces, options), current, &report);
    report.flipped_fraction = FlippedFaceFraction(tmpl, current, mesh.faces);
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
    std::ostringstream msg;
    msg << "non-rigid level stiffness=" << stiffness << ": points " << report.num_points
        << " rms " << report.rms_points * height << ", landmarks rms "
        << report.rms_landmarks * height << ", rays rms " << report.rms_rays * height << " ("
        << report.seconds << " s)";
    LogVerbose(msg.str());
    result.levels.push_back(report);
  }
  // Back to the caller's frame; residuals reported in the caller's units.
  for (auto& r : result.levels) {
    r.rms_points *= height;
    r.rms_landmarks *= height;
    r.rms_rays *= height;
  }
  result.vertices = (current * height).rowwise() + center;
  return result;
}

}  // namespace headfit
