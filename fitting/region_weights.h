// Region weights for nu (config `fit.region_weights`): a user emphasis per
// face region, with the regions found from the model's 68-point (iBUG)
// landmarks on the base mesh, so they work for any model that binds its
// landmarks.
//
// Regions (iBUG indices, 1-based):
//   jaw 1-17, brows 18-27, nose 28-36, eyes 37-48, mouth 49-68: the vertices
//     within fit.region_radius x head height of any landmark of the group
//     have membership m = 1; beyond that m falls smoothly (smoothstep) to 0
//     over a further fit.region_falloff x head height;
//   back: the vertices behind the coronal plane through the midpoint of
//     landmarks 1 and 17 (where the jaw line meets the ears), m rising
//     smoothly from 0 at the plane to 1 at fit.region_falloff x head height
//     behind it.
// Head height = extent of the base mesh along the model's up axis.
//
// The factor of vertex i is prod_r (1 + m_r(i) (w_r - 1)): weight 1 (the
// default of every region) changes nothing, a vertex deep inside a region
// gets exactly w_r, overlapping regions multiply, and w_r = 0 zeroes every
// vertex with m_r = 1. Precedence: the factor MULTIPLIES the model's
// importance (nu_i = importance_i x factor_i, uniform importance when the
// model has none or fit.use_importance is false), so vertices the model
// marks unimportant (importance 0) stay out of the loss whatever the region
// weights say; set fit.use_importance: false to let the region weights act
// alone.
#ifndef HEADFIT_FITTING_REGION_WEIGHTS_H_
#define HEADFIT_FITTING_REGION_WEIGHTS_H_

#include <Eigen/Core>
#include <map>
#include <string>
#include <vector>

#include "core/mesh.h"
#include "models/model.h"

namespace headfit {

// Landmark positions on the base mesh, by iBUG index (1-based); bindings
// outside the mesh are absent. (Also what the tangential metric measures
// its distances from.)
std::map<int, Eigen::Vector3d> LandmarkPositions(const HeadModel& model,
                                                 const Vertices& base_vertices);

// Extent of the base mesh along the model's up axis (0 for no vertices).
double HeadHeight(const HeadModel& model, const Vertices& base_vertices);

// The known region names, in the order of the header comment.
const std::vector<std::string>& RegionNames();

// True when some region weight differs from 1 (otherwise the factor is 1
// everywhere and no landmarks are needed).
bool RegionWeightsActive(const std::map<std::string, double>& region_weights);

// Throws InputError("option 'fit.region_weights.<name>': ...") for an
// unknown region name or a weight that is negative or not finite.
void CheckRegionWeights(const std::map<std::string, double>& region_weights);

// Per-vertex factor (size = base_vertices.rows()), see the header comment.
// radius and falloff are fractions of the head height. Throws InputError
// naming the option when a weighted region's landmarks are missing from
// the model.
Eigen::VectorXd RegionWeightFactors(const HeadModel& model, const Vertices& base_vertices,
                                    const std::map<std::string, double>& region_weights,
                                    double radius, double falloff);

}  // namespace headfit

#endif  // HEADFIT_FITTING_REGION_WEIGHTS_H_
