#include "models/lad_export.h"

#include <cstdio>
#include <map>

#include "core/error.h"
#include "core/file_util.h"
#include "core/markup.h"

namespace headfit {

std::string LadArchetypeXml(const LadModel& model, const Eigen::VectorXd& alpha,
                            const std::string& name) {
  if (alpha.size() != model.NumParams()) {
    throw InputError("LAD export: expected " + std::to_string(model.NumParams()) +
                     " parameters, got " + std::to_string(alpha.size()));
  }
  std::map<int, std::pair<std::string, double>> values;  // id -> (name, weight)
  for (const LadParam& p : model.definition().params) {
    if (p.group != 0 || values.count(p.id)) continue;
    values[p.id] = {p.name, p.value_default};
  }
  for (int k = 0; k < model.NumParams(); ++k) {
    const ParamInfo& info = model.Params()[static_cast<size_t>(k)];
    const int id = model.LadId(k);
    values[id] = {info.name, info.ToRaw(alpha[k])};
  }
  std::string xml = "<?xml version=\"1.0\" encoding=\"US-ASCII\" standalone=\"yes\"?>\n";
  xml += "<linden_genepool version=\"1.0\">\n";
  xml += "  <archetype name=\"" + EscapeMarkup(name) + "\">\n";
  char buffer[64];
  for (const auto& [id, entry] : values) {
    double value = entry.second;
    if (value == 0.0) value = 0.0;
    std::snprintf(buffer, sizeof(buffer), "%.6g", value);
    xml += "    <param id=\"" + std::to_string(id) + "\" name=\"" + EscapeMarkup(entry.first) +
           "\" value=\"" + buffer + "\"/>\n";
  }
  xml += "  </archetype>\n</linden_genepool>\n";
  return xml;
}

void WriteLadArchetype(const std::filesystem::path& path, const LadModel& model,
                       const Eigen::VectorXd& alpha, const std::string& name) {
  WriteFileAtomic(path, LadArchetypeXml(model, alpha, name));
}

}  // namespace headfit
