// The parts of avatar_lad.xml that concern the head (spec section 5): every
// <param> with its attributes and its morph / driver / skeleton payload, and
// the mesh entries.
#ifndef HEADFIT_MODELS_LAD_XML_H_
#define HEADFIT_MODELS_LAD_XML_H_

#include <Eigen/Core>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace headfit {

struct LadDriven {
  int id = -1;
  std::optional<double> min1, max1, max2, min2;
};

struct LadBone {
  std::string name;
  Eigen::Vector3d scale = Eigen::Vector3d::Zero();
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
};

struct LadParam {
  int id = -1;
  int group = 0;
  std::string name;
  std::string label;
  double value_min = 0.0;
  double value_max = 1.0;
  double value_default = 0.0;
  std::string sex = "both";
  std::string wearable;
  std::string edit_group;
  double edit_group_order = 0.0;
  int load_order = 0;
  enum class Kind { kMorph, kDriver, kSkeleton, kOther } kind = Kind::kOther;
  // Morph params: the <mesh> they belong to.
  std::string mesh_type;
  int mesh_lod = 0;
  std::vector<LadDriven> driven;  // driver params
  std::vector<LadBone> bones;     // skeleton params

  bool SexMatches(bool male) const {
    return sex == "both" || (male ? sex == "male" : sex == "female");
  }
};

struct LadMeshEntry {
  std::string type;
  int lod = 0;
  std::string file_name;
  std::string reference;
};

struct LadDefinition {
  std::filesystem::path source;
  std::vector<LadParam> params;  // file order
  std::vector<LadMeshEntry> meshes;

  // The first param with this id on a mesh of `mesh_type` (lod 0), or any
  // param with this id when mesh_type is empty; nullptr if none.
  const LadParam* Find(int id, const std::string& mesh_type = "") const;
};

// Throws InputError naming the file and line for malformed XML, numbers or
// missing required attributes.
LadDefinition ReadLadXml(const std::filesystem::path& path);
// Same, from text already in memory (`source` names it in errors).
LadDefinition ParseLadXml(const std::string& text, const std::filesystem::path& source);

// The driver map of spec section 6: driver weight x -> driven weight
// (clamped to the driven range). `lo`/`hi` is the driver's range.
double LadDriverMap(double x, double lo, double hi, const LadDriven& d, double dlo, double dhi);

}  // namespace headfit

#endif  // HEADFIT_MODELS_LAD_XML_H_
