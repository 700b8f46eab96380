// Non-rigid registration of a template mesh to multi-view data: the
// optimal-step non-rigid ICP of Amberg et al. (CVPR 2007). Two
// parametrisations of the deformation share everything else:
//  - "affine" (Amberg): every vertex gets an affine map X_i (4x3); the
//    stiffness term penalises the difference of the maps of neighbouring
//    vertices. The system has 4x4 blocks (4N unknowns per coordinate).
//  - "displacement": one affine map A of the whole template is fitted to the
//    same data first (a membrane would pay for every global stretch), then
//    every vertex gets a displacement d_i (C_i = A(V_i) + d_i); the stiffness
//    term is the membrane energy sum over edges of ||d_i - d_j||^2 (a
//    uniform-Laplacian bending term was tried and never helped). As all data terms
//    are point-to-point with scalar weights, the system is N x N and the
//    same for x, y and z: a ~30-60x cheaper factorisation.
// Regions without data follow their neighbours smoothly. The stiffness is
// lowered level by level (stiff to soft); within a level correspondences are
// re-found and the linear system (one sparse matrix, three right-hand sides)
// is solved by sparse Cholesky (CHOLMOD supernodal when available, else
// Eigen's SimplicialLDLT), later rounds of a level by conjugate gradients
// preconditioned with the level's factor.
//
// Data terms, all point-to-point in the registration frame:
//  - SfM points to their closest surface point (face + barycentric), gated by
//    distance, trimmed and weighted by a Cauchy kernel;
//  - triangulated 3D landmarks to their bound surface points;
//  - 2D landmarks: the bound surface point to the closest point on the
//    observation's viewing ray (the reprojection error linearised; the
//    ray-distance is the pixel error times depth / focal length).
#ifndef HEADFIT_CALIBRATION_NONRIGID_H_
#define HEADFIT_CALIBRATION_NONRIGID_H_

#include <Eigen/Core>
#include <functional>
#include <string>
#include <vector>

#include "core/mesh.h"
#include "core/options.h"

namespace headfit {

// A point on the template: sum_k weights[k] * vertex[vertices[k]].
struct BoundPoint {
  Eigen::Vector3i vertices = Eigen::Vector3i::Zero();
  Eigen::Vector3d weights = Eigen::Vector3d(1, 0, 0);

  Eigen::Vector3d On(const Vertices& v) const {
    return weights[0] * v.row(vertices[0]).transpose() +
           weights[1] * v.row(vertices[1]).transpose() +
           weights[2] * v.row(vertices[2]).transpose();
  }
};

struct LandmarkTarget {
  int landmark = 0;  // iBUG index (1-based), for reports
  BoundPoint point;
  Eigen::Vector3d target = Eigen::Vector3d::Zero();
  double weight = 1.0;
};

struct RayTarget {
  int landmark = 0;  // iBUG index (1-based)
  int view = 0;      // caller's view index, for reports
  BoundPoint point;
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();      // camera centre
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();  // unit, world
  double weight = 1.0;
};

struct NonrigidData {
  Eigen::Matrix3Xd points;  // SfM points, already gated to the head region
  std::vector<LandmarkTarget> landmarks;
  std::vector<RayTarget> rays;
  // Rays that follow the surface (silhouette rims): called in every
  // correspondence round with the current vertices (caller's frame); empty =
  // none. Weighted together by NonrigidOptions::silhouette_weight.
  std::function<std::vector<RayTarget>(const Vertices& current)> silhouette_rays;
};

struct NonrigidOptions {
  // "displacement" (a 3-vector per vertex, after one global affine map) or
  // "affine" (a 4x3 map per vertex). Displacement is ~5x faster and was as
  // accurate or better on the synthetic sample photo sets.
  std::string deformation = "displacement";
  // Stiffness per level of the affine variant, stiff to soft (dimensionless:
  // the mesh is scaled to unit height and the data terms to one point per
  // vertex).
  std::vector<double> stiffness_schedule = {100, 40, 15, 6, 3, 1.5, 0.7, 0.3};
  // Stiffness per level of the displacement variant. The membrane term of an
  // edge is divided by the mean squared edge length (unit-height frame), so
  // the values do not depend on the mesh resolution; they are not comparable
  // with the affine ones (which penalise differences of maps, not of
  // displacements).
  std::vector<double> displacement_stiffness_schedule = {0.3,    0.12,   0.045,  0.018, 0.009,
                                                         0.0045, 0.0021, 0.0009, 0.0004};
  // Correspondence/solve rounds per stiffness level.
  int iterations_per_level = 4;
  // Points further than this fraction of the height from the current surface
  // are ignored (hair, background, the inside of the mouth).
  double gate_fraction_of_height = 0.03;
  // Of the gated points, keep this fraction with the smallest distances.
  double trim_fraction = 0.9;
  // Smallest scale of the Cauchy kernel on point distances, fraction of the
  // height (the kernel is at least the median match distance).
  double robust_scale_fraction = 0.005;
  // Weight of all SfM points together (1 = as much as one point per vertex).
  double point_weight = 1.0;
  // Weight of all 3D landmarks together, same normalisation.
  double landmark_weight = 1.0;
  // Weight of all 2D landmark rays together, same normalisation.
  double ray_weight = 20.0;
  // Weight of all silhouette rim rays together, same normalisation.
  double silhouette_weight = 1.0;
  // Weight of the translation column in the stiffness term (Amberg's gamma;
  // affine only).
  double translation_stiffness = 1.0;
  // Pull of every affine map towards the identity (of every displacement
  // towards zero), keeps the system definite.
  double identity_weight = 1e-4;
  // A level that flips more than this fraction of faces (against the
  // template's normals) is rejected and the previous level is kept.
  double max_flipped_fraction = 0.002;

  // The stiffness schedule of the chosen deformation.
  const std::vector<double>& Schedule() const {
    return deformation == "displacement" ? displacement_stiffness_schedule : stiffness_schedule;
  }
  static const OptionSchema<NonrigidOptions>& Schema();  // section "calibrate"
  void Check() const;  // InputError naming "calibrate.*" keys
};

struct NonrigidLevelReport {
  double stiffness = 0;
  int num_points = 0;           // gated and trimmed points used
  double rms_points = 0;        // registration-frame units
  double rms_landmarks = 0;     // 3D landmark residual
  double rms_rays = 0;          // distance to the viewing rays
  int num_silhouette = 0;       // silhouette rim rays at the level's end
  double rms_silhouette = 0;    // their distance to the rim points
  double flipped_fraction = 0;  // faces flipped against the template
  double seconds = 0;
  bool accepted = true;
};

struct NonrigidResult {
  Vertices vertices;  // deformed template, same order as the input
  std::vector<NonrigidLevelReport> levels;
  std::vector<std::string> warnings;
  // Sparse Cholesky factorisations done (the dominant cost); the other
  // rounds were solved by conjugate gradients preconditioned by the factor.
  int factorizations = 0;
  int rounds = 0;
};

// Deforms `mesh` (same frame as the data) towards the data.
NonrigidResult DeformNonrigid(const Mesh& mesh, const NonrigidData& data,
                              const NonrigidOptions& options);

// Fraction of faces whose normal turned by more than 90 degrees.
double FlippedFaceFraction(const Vertices& reference, const Vertices& deformed, const Faces& faces);

}  // namespace headfit

#endif  // HEADFIT_CALIBRATION_NONRIGID_H_
