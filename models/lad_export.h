// Export of a LAD fit in LAD's own appearance format: a <linden_genepool>
// archetype, as the viewer's genepool.xml, so results can go back into a
// Second Life / OpenSim viewer workflow.
#ifndef HEADFIT_MODELS_LAD_EXPORT_H_
#define HEADFIT_MODELS_LAD_EXPORT_H_

#include <Eigen/Core>
#include <filesystem>
#include <string>

#include "models/lad_model.h"

namespace headfit {

// <linden_genepool version="1.0"><archetype name="NAME"> with one
// <param id=".." name=".." value=".."/> per group-0 param of the avatar
// definition (ascending id), value in weight units: the model's value for
// its parameters, value_default for the rest.
std::string LadArchetypeXml(const LadModel& model, const Eigen::VectorXd& alpha,
                            const std::string& name);
void WriteLadArchetype(const std::filesystem::path& path, const LadModel& model,
                       const Eigen::VectorXd& alpha, const std::string& name);

}  // namespace headfit

#endif  // HEADFIT_MODELS_LAD_EXPORT_H_
