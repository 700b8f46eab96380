#include "fitting/normal_equations.h"

#include <algorithm>
#include <unordered_map>

#include "core/error.h"

namespace headfit {
namespace {

// Packed per-vertex products are kept while they need at most this many
// doubles per Jacobian non-zero (plus a fixed allowance): sparse morph
// Jacobians stay far below it, dense linearisations with many parameters
// (K_i / 6 doubles per non-zero) go above it and are built on the fly.
constexpr int64_t kGramPerNonZero = 8;
constexpr int64_t kGramAllowance = int64_t{1} << 20;

int64_t Packed(int k) { return static_cast<int64_t>(k) * (k + 1) / 2; }

struct PatternHash {
  size_t operator()(const std::vector<int>& v) const {
    uint64_t h = 1469598103934665603ull;
    for (int x : v) h = (h ^ static_cast<uint32_t>(x)) * 1099511628211ull;
    return static_cast<size_t>(h);
  }
};

}  // namespace

NormalEquationBuilder::NormalEquationBuilder(const RowJacobian& jacobian)
    : num_cols_(static_cast<int>(jacobian.cols())) {
  if (jacobian.rows() % 3 != 0) {
    throw InputError("Jacobian has " + std::to_string(jacobian.rows()) + " rows, not 3 per vertex");
  }
  num_vertices_ = static_cast<int>(jacobian.rows() / 3);
  const int nv = num_vertices_;
  // Pass 1: each vertex's pattern (sorted union of its rows' columns) and
  // its group of vertices with the same pattern.
  std::unordered_map<std::vector<int>, int, PatternHash> group_of_pattern;
  std::vector<int> vertex_group(static_cast<size_t>(nv));
  std::vector<char> seen(static_cast<size_t>(num_cols_), 0);
  std::vector<int> pattern;
  std::vector<int> group_size;
  for (int i = 0; i < nv; ++i) {
    pattern.clear();
    for (int c = 0; c < 3; ++c) {
      for (RowJacobian::InnerIterator it(jacobian, 3 * i + c); it; ++it) {
        const int k = static_cast<int>(it.col());
        if (!seen[k]) {
          seen[k] = 1;
          pattern.push_back(k);
        }
      }
    }
    for (int k : pattern) seen[k] = 0;
    std::sort(pattern.begin(), pattern.end());
    int gid;
    const auto found = group_of_pattern.find(pattern);
    if (found != group_of_pattern.end()) {
      gid = found->second;
    } else {
      gid = static_cast<int>(groups_.size());
      group_of_pattern.emplace(pattern, gid);
      Group g;
      g.cols_begin = static_cast<int>(group_cols_.size());
      g.num_cols = static_cast<int>(pattern.size());
      group_cols_.insert(group_cols_.end(), pattern.begin(), pattern.end());
      groups_.push_back(g);
      group_size.push_back(0);
    }
    vertex_group[i] = gid;
    ++group_size[gid];
  }
  // Offsets: vertices, Jacobian blocks and products stored group by group.
  int64_t jac_size = 0, gram_size = 0;
  int vertex_offset = 0;
  for (size_t gid = 0; gid < groups_.size(); ++gid) {
    Group& g = groups_[gid];
    g.vertices_begin = vertex_offset;
    g.num_vertices = group_size[gid];
    g.jac_begin = jac_size;
    g.gram_begin = gram_size;
    vertex_offset += g.num_vertices;
    jac_size += 3 * static_cast<int64_t>(g.num_cols) * g.num_vertices;
    gram_size += Packed(g.num_cols) * g.num_vertices;
  }
  cached_ = gram_size <= kGramPerNonZero * jacobian.nonZeros() + kGramAllowance;
  // Pass 2: fill each vertex's dense 3 x K block (row-major, zero where a
  // row lacks a column) and, when cached, its packed J_i^T J_i.
  group_vertices_.assign(static_cast<size_t>(nv), 0);
  jac_.assign(static_cast<size_t>(jac_size), 0.0);
  if (cached_) gram_.assign(static_cast<size_t>(gram_size), 0.0);
  std::vector<int> filled(groups_.size(), 0);
  std::vector<int> slot(static_cast<size_t>(num_cols_), -1);
  for (int i = 0; i < nv; ++i) {
    const Group& g = groups_[vertex_group[i]];
    const int k = g.num_cols;
    const int index = filled[vertex_group[i]]++;
    group_vertices_[g.vertices_begin + index] = i;
    const int* cols = group_cols_.data() + g.cols_begin;
    for (int p = 0; p < k; ++p) slot[cols[p]] = p;
    double* j = jac_.data() + g.jac_begin + 3 * static_cast<int64_t>(k) * index;
    for (int c = 0; c < 3; ++c) {
      for (RowJacobian::InnerIterator it(jacobian, 3 * i + c); it; ++it) {
        j[c * k + slot[it.col()]] += it.value();
      }
    }
    for (int p = 0; p < k; ++p) slot[cols[p]] = -1;
    if (!cached_) continue;
    double* __restrict gram = gram_.data() + g.gram_begin + Packed(k) * index;
    const double* __restrict j0 = j;
    const double* __restrict j1 = j + k;
    const double* __restrict j2 = j + 2 * k;
    for (int q = 0; q < k; ++q) {
      for (int p = 0; p <= q; ++p) gram[p] = j0[p] * j0[q] + j1[p] * j1[q] + j2[p] * j2[q];
      gram += q + 1;
    }
  }
}

void NormalEquationBuilder::Build(const Vertices& residual, const Eigen::VectorXd& u,
                                  const Vertices& lever, int pose_dims, Eigen::MatrixXd* h,
                                  Eigen::VectorXd* g, const Eigen::VectorXd* radial) const {
  const int kf = num_cols_;
  const int n = kf + pose_dims;
  const int nv = num_vertices_;
  if (residual.rows() != nv || u.size() != nv || (pose_dims > 0 && lever.rows() != nv) ||
      (radial != nullptr && radial->size() != nv)) {
    throw InputError("normal equations: per-vertex inputs do not match the Jacobian's " +
                     std::to_string(nv) + " vertices");
  }
  h->setZero(n, n);
  g->setZero(n);
  double* hd = h->data();  // column-major: h(r, c) = hd[c * n + r]
  double* gd = g->data();
  // Per group, in its local columns: the packed upper triangle of the
  // parameter block, the gradient part, and the pose x parameter block
  // (pose row p, local column q). Summing contiguously per group and
  // scattering once per group is what makes this cheap: the vertices of a
  // morph model fall into few groups with the same parameter pattern.
  std::vector<double> acc, gacc, cross, v;
  double a[3][7];
  double vpose[7];
  for (const Group& grp : groups_) {
    const int k = grp.num_cols;
    const int64_t packed = Packed(k);
    acc.assign(static_cast<size_t>(packed), 0.0);
    gacc.assign(static_cast<size_t>(k), 0.0);
    cross.assign(static_cast<size_t>(pose_dims) * k, 0.0);
    v.resize(static_cast<size_t>(k));
    bool any = false;
    for (int index = 0; index < grp.num_vertices; ++index) {
      const int i = group_vertices_[grp.vertices_begin + index];
      const double ui = u[i];
      if (ui == 0.0) continue;
      any = true;
      const double* j = jac_.data() + grp.jac_begin + 3 * static_cast<int64_t>(k) * index;
      const double rc[3] = {residual(i, 0), residual(i, 1), residual(i, 2)};
      // u_i J_i^T J_i.
      if (cached_) {
        const double* __restrict gram = gram_.data() + grp.gram_begin + packed * index;
        double* __restrict sum = acc.data();
        for (int64_t e = 0; e < packed; ++e) sum[e] += ui * gram[e];
      } else {
        double* out = acc.data();
        for (int q = 0; q < k; ++q) {
          const double jq0 = ui * j[q], jq1 = ui * j[k + q], jq2 = ui * j[2 * k + q];
          for (int p = 0; p <= q; ++p) {
            *out++ += jq0 * j[p] + jq1 * j[k + p] + jq2 * j[2 * k + p];
          }
        }
      }
      // v = J_i^T r_i; gradient part u_i v.
      for (int p = 0; p < k; ++p) {
        v[p] = j[p] * rc[0] + j[k + p] * rc[1] + j[2 * k + p] * rc[2];
        gacc[p] += ui * v[p];
      }
      const double si = radial != nullptr ? (*radial)[i] : 0.0;
      if (pose_dims > 0) {
        // d r / d(omega, t, s): r = T - C', C' -> R_d (C' - c) + c + t + s (C' - c).
        const double qx = lever(i, 0), qy = lever(i, 1), qz = lever(i, 2);
        const double cr[3][3] = {{0.0, -qz, qy}, {qz, 0.0, -qx}, {-qy, qx, 0.0}};
        for (int c = 0; c < 3; ++c) {
          for (int d = 0; d < 3; ++d) a[c][d] = cr[c][d];
          for (int d = 0; d < 3; ++d) a[c][3 + d] = (d == c) ? -1.0 : 0.0;
          if (pose_dims == 7) a[c][6] = -lever(i, c);
        }
        for (int p = 0; p < pose_dims; ++p) {
          vpose[p] = a[0][p] * rc[0] + a[1][p] * rc[1] + a[2][p] * rc[2];
          gd[kf + p] += ui * vpose[p];
          // Pose-pose block (upper: rows q <= p), straight into h.
          double* column = hd + static_cast<size_t>(kf + p) * n;
          for (int q = 0; q <= p; ++q) {
            column[kf + q] += ui * (a[0][p] * a[0][q] + a[1][p] * a[1][q] + a[2][p] * a[2][q]) -
                              si * vpose[p] * vpose[q];
          }
          const double up0 = ui * a[0][p], up1 = ui * a[1][p], up2 = ui * a[2][p];
          const double sp = si * vpose[p];
          double* row = cross.data() + static_cast<size_t>(p) * k;
          for (int q = 0; q < k; ++q) {
            row[q] += up0 * j[q] + up1 * j[k + q] + up2 * j[2 * k + q] - sp * v[q];
          }
        }
      }
      // Newton curvature: - s_i v v^T.
      if (si != 0.0) {
        double* __restrict out = acc.data();
        const double* __restrict vv = v.data();
        for (int q = 0; q < k; ++q) {
          const double sq = si * vv[q];
          for (int p = 0; p <= q; ++p) out[p] -= sq * vv[p];
          out += q + 1;
        }
      }
    }
    if (!any) continue;
    // Scatter: local (p <= q) -> global (cols[p] <= cols[q]), the upper triangle.
    const int* cols = group_cols_.data() + grp.cols_begin;
    const double* in = acc.data();
    for (int q = 0; q < k; ++q) {
      double* column = hd + static_cast<size_t>(cols[q]) * n;
      for (int p = 0; p <= q; ++p) column[cols[p]] += *in++;
      gd[cols[q]] += gacc[q];
    }
    for (int p = 0; p < pose_dims; ++p) {
      double* column = hd + static_cast<size_t>(kf + p) * n;
      const double* row = cross.data() + static_cast<size_t>(p) * k;
      for (int q = 0; q < k; ++q) column[cols[q]] += row[q];
    }
  }
  // Mirror the upper triangle.
  for (int c = 0; c < n; ++c) {
    for (int r = c + 1; r < n; ++r) {
      hd[static_cast<size_t>(c) * n + r] = hd[static_cast<size_t>(r) * n + c];
    }
  }
}

void BuildNormalEquations(const RowJacobian& jacobian, const Vertices& residual,
                          const Eigen::VectorXd& u, const Vertices& lever, int pose_dims,
                          Eigen::MatrixXd* h, Eigen::VectorXd* g) {
  NormalEquationBuilder(jacobian).Build(residual, u, lever, pose_dims, h, g);
}

}  // namespace headfit
