// Normal equations of the weighted linearised fit problem
//   min_z 1/2 sum_i u_i |r_i + A_i z|^2,   z = (d_alpha, d_pose),
// i.e. h = A^T U A and g = A^T U r, with A_i = [J_i | [q_i]x, -I, -q_i]
// (rotation, translation and scale of the target about its centroid;
// q_i = C'_i - centroid). pose_dims is 0, 6 or 7; `lever` (q) is only read
// when pose_dims > 0.
//
// Why a builder: the Jacobian J stays the same over many IRLS iterations
// (linear models: always; LAD: between kink crossings; black boxes: over
// the inner iterations on one linearisation) while the weights u change
// every iteration. So the per-vertex products J_i^T J_i (K_i x K_i, K_i =
// parameters that move vertex i) are computed once per Jacobian, packed as
// upper triangles; each build then costs sum_i K_i^2 / 2 contiguous
// multiply-adds instead of 3 sum_i K_i^2 scattered ones (one dense update
// per Jacobian row, both triangles), and vertices with the same parameter
// pattern are summed locally and scattered into h together. When the packed
// products would be much larger than the Jacobian itself (dense black-box
// linearisations with many parameters), they are formed on the fly instead.
#ifndef HEADFIT_FITTING_NORMAL_EQUATIONS_H_
#define HEADFIT_FITTING_NORMAL_EQUATIONS_H_

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "core/mesh.h"
#include "fitting/weights.h"

namespace headfit {

class NormalEquationBuilder {
 public:
  NormalEquationBuilder() = default;
  explicit NormalEquationBuilder(const RowJacobian& jacobian);

  int NumColumns() const { return num_cols_; }
  int NumVertices() const { return num_vertices_; }
  // Number of distinct per-vertex parameter patterns.
  int NumGroups() const { return static_cast<int>(groups_.size()); }
  // True when the per-vertex products are stored (the fast path).
  bool Cached() const { return cached_; }

  // h ((K + pose_dims) square, symmetric) and g as in the header comment.
  // residual, u and lever have one row per vertex of the Jacobian. With
  // `radial` (s_i per vertex), h = sum_i A_i^T (u_i I - s_i r_i r_i^T) A_i
  // instead: s_i = u_i / |r_i|^2 gives the exact Hessian of sum_i omega_i
  // |r_i| in r (its curvature across r_i only), i.e. a Newton model.
  void Build(const Vertices& residual, const Eigen::VectorXd& u, const Vertices& lever,
             int pose_dims, Eigen::MatrixXd* h, Eigen::VectorXd* g,
             const Eigen::VectorXd* radial = nullptr) const;

 private:
  // Vertices whose rows touch the same set of columns (a morph model has
  // few such patterns: 205 for LAD's 1132 vertices). Per group the sums run
  // over contiguous local arrays and are scattered into h once.
  struct Group {
    int cols_begin = 0;      // into group_cols_
    int num_cols = 0;        // K of the pattern
    int vertices_begin = 0;  // into group_vertices_
    int num_vertices = 0;
    int64_t jac_begin = 0;   // into jac_: per vertex 3 x K, row-major
    int64_t gram_begin = 0;  // into gram_: per vertex packed upper K x K (by columns)
  };
  int num_cols_ = 0;
  int num_vertices_ = 0;
  bool cached_ = false;
  std::vector<Group> groups_;
  std::vector<int> group_cols_;      // sorted columns of each pattern
  std::vector<int> group_vertices_;  // vertex ids, group by group
  std::vector<double> jac_;
  std::vector<double> gram_;
};

// One-off build (constructs a builder for `jacobian`).
void BuildNormalEquations(const RowJacobian& jacobian, const Vertices& residual,
                          const Eigen::VectorXd& u, const Vertices& lever, int pose_dims,
                          Eigen::MatrixXd* h, Eigen::VectorXd* g);

}  // namespace headfit

#endif  // HEADFIT_FITTING_NORMAL_EQUATIONS_H_
