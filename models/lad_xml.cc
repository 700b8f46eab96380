#include "models/lad_xml.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <limits>
#include <pugixml.hpp>
#include <sstream>

#include "core/error.h"
#include "core/file_util.h"

namespace headfit {
namespace {

class XmlContext {
 public:
  XmlContext(const std::string& text, std::string source)
      : text_(text), source_(std::move(source)) {}

  int LineOf(ptrdiff_t offset) const {
    if (offset < 0) return 0;
    const auto end = text_.begin() + std::min<ptrdiff_t>(offset, text_.size());
    return 1 + static_cast<int>(std::count(text_.begin(), end, '\n'));
  }
  std::string Where(const pugi::xml_node& node) const {
    return source_ + ":" + std::to_string(LineOf(node.offset_debug()));
  }

  std::optional<double> Number(const pugi::xml_node& node, const char* name) const {
    const pugi::xml_attribute attr = node.attribute(name);
    if (!attr) return std::nullopt;
    const std::string value = attr.value();
    char* end = nullptr;
    const double parsed = std::strtod(value.c_str(), &end);
    if (value.empty() || end != value.c_str() + value.size() || !std::isfinite(parsed)) {
      throw InputError(Where(node) + ": attribute " + name + "=\"" + value +
                       "\" is not a finite number");
    }
    return parsed;
  }

  int Integer(const pugi::xml_node& node, const char* name, int fallback) const {
    const std::optional<double> value = Number(node, name);
    if (!value) return fallback;
    // Range first: converting a double outside int's range is undefined.
    if (*value != std::floor(*value) || *value < std::numeric_limits<int>::min() ||
        *value > std::numeric_limits<int>::max()) {
      throw InputError(Where(node) + ": attribute " + std::string(name) + "=\"" +
                       node.attribute(name).value() + "\" must be an integer in int range");
    }
    return static_cast<int>(*value);
  }

  Eigen::Vector3d Vector(const pugi::xml_node& node, const char* name) const {
    const pugi::xml_attribute attr = node.attribute(name);
    Eigen::Vector3d v = Eigen::Vector3d::Zero();
    if (!attr) return v;
    std::istringstream in(attr.value());
    for (int c = 0; c < 3; ++c) {
      std::string token;
      if (!(in >> token)) {
        throw InputError(Where(node) + ": attribute " + std::string(name) + " needs three numbers");
      }
      char* end = nullptr;
      v[c] = std::strtod(token.c_str(), &end);
      if (end != token.c_str() + token.size() || !std::isfinite(v[c])) {
        throw InputError(Where(node) + ": attribute " + std::string(name) + " has a bad number '" +
                         token + "'");
      }
    }
    return v;
  }

 private:
  const std::string& text_;
  std::string source_;
};

}  // namespace

const LadParam* LadDefinition::Find(int id, const std::string& mesh_type) const {
  for (const LadParam& p : params) {
    if (p.id != id) continue;
    if (mesh_type.empty() ||
        (p.kind == LadParam::Kind::kMorph && p.mesh_type == mesh_type && p.mesh_lod == 0)) {
      return &p;
    }
  }
  return nullptr;
}

LadDefinition ReadLadXml(const std::filesystem::path& path) {
  return ParseLadXml(ReadFileToString(path), path);
}

LadDefinition ParseLadXml(const std::string& text, const std::filesystem::path& path) {
  const XmlContext ctx(text, path.string());
  pugi::xml_document doc;
  const pugi::xml_parse_result parsed = doc.load_buffer(text.data(), text.size());
  if (!parsed) {
    throw InputError(path.string() + ":" + std::to_string(ctx.LineOf(parsed.offset)) +
                     ": XML error: " + parsed.description());
  }
  pugi::xml_node root = doc.child("linden_avatar");
  if (!root) throw InputError(path.string() + ": no <linden_avatar> root element");

  LadDefinition def;
  def.source = path;
  int load_order = 0;
  auto read_param = [&](const pugi::xml_node& node, const LadMeshEntry* mesh) {
    LadParam p;
    p.id = ctx.Integer(node, "id", -1);
    if (p.id < 0) return;  // the viewer drops params without an id
    p.group = ctx.Integer(node, "group", 0);
    if (p.group >= 4) p.group = 0;
    p.name = node.attribute("name").value();
    if (p.name.empty()) throw InputError(ctx.Where(node) + ": <param> without a name");
    p.label = node.attribute("label") ? node.attribute("label").value() : p.name;
    p.value_min = ctx.Number(node, "value_min").value_or(0.0);
    p.value_max = ctx.Number(node, "value_max").value_or(1.0);
    if (!std::isfinite(p.value_max - p.value_min)) {
      throw InputError(ctx.Where(node) + ": the range value_max - value_min overflows");
    }
    if (const auto d = ctx.Number(node, "value_default")) {
      p.value_default =
          std::clamp(*d, std::min(p.value_min, p.value_max), std::max(p.value_min, p.value_max));
    }
    p.sex = node.attribute("sex") ? node.attribute("sex").value() : "both";
    if (p.sex != "both" && p.sex != "male" && p.sex != "female") {
      throw InputError(ctx.Where(node) + ": sex=\"" + p.sex + "\" is not both/male/female");
    }
    p.wearable = node.attribute("wearable").value();
    p.edit_group = node.attribute("edit_group").value();
    p.load_order = load_order++;
    p.edit_group_order = ctx.Number(node, "edit_group_order").value_or(p.load_order);
    if (node.child("param_morph")) {
      p.kind = LadParam::Kind::kMorph;
      if (mesh) {
        p.mesh_type = mesh->type;
        p.mesh_lod = mesh->lod;
      }
    } else if (const pugi::xml_node driver = node.child("param_driver")) {
      p.kind = LadParam::Kind::kDriver;
      for (const pugi::xml_node& d : driver.children("driven")) {
        LadDriven driven;
        driven.id = ctx.Integer(d, "id", -1);
        if (driven.id < 0) throw InputError(ctx.Where(d) + ": <driven> without an id");
        driven.min1 = ctx.Number(d, "min1");
        driven.max1 = ctx.Number(d, "max1");
        driven.max2 = ctx.Number(d, "max2");
        driven.min2 = ctx.Number(d, "min2");
        p.driven.push_back(driven);
      }
    } else if (const pugi::xml_node skeleton = node.child("param_skeleton")) {
      p.kind = LadParam::Kind::kSkeleton;
      for (const pugi::xml_node& b : skeleton.children("bone")) {
        LadBone bone;
        bone.name = b.attribute("name").value();
        bone.scale = ctx.Vector(b, "scale");
        bone.offset = ctx.Vector(b, "offset");
        p.bones.push_back(bone);
      }
    }
    def.params.push_back(std::move(p));
  };

  // Params sit under <skeleton>, <mesh>, the texture sections and
  // <driver_parameters>; walk the whole tree once, in file order.
  struct Walker : pugi::xml_tree_walker {
    std::function<void(const pugi::xml_node&, const LadMeshEntry*)> on_param;
    std::function<void(const pugi::xml_node&)> on_mesh;
    bool for_each(pugi::xml_node& node) override {
      if (std::string(node.name()) == "mesh") on_mesh(node);
      if (std::string(node.name()) == "param") {
        const pugi::xml_node mesh = node.parent();
        current = std::string(mesh.name()) == "mesh" ? &last_mesh : nullptr;
        on_param(node, current);
      }
      return true;
    }
    LadMeshEntry last_mesh;
    const LadMeshEntry* current = nullptr;
  } walker;
  walker.on_param = read_param;
  walker.on_mesh = [&](const pugi::xml_node& node) {
    LadMeshEntry entry;
    entry.type = node.attribute("type").value();
    entry.lod = ctx.Integer(node, "lod", 0);
    entry.file_name = node.attribute("file_name").value();
    entry.reference = node.attribute("reference").value();
    def.meshes.push_back(entry);
    walker.last_mesh = entry;
  };
  root.traverse(walker);
  return def;
}

double LadDriverMap(double x, double lo, double hi, const LadDriven& d, double dlo, double dhi) {
  const double min1 = d.min1.value_or(lo);
  const double max1 = d.max1.value_or(hi);
  const double max2 = d.max2.value_or(hi);
  const double min2 = d.min2.value_or(hi);
  double result;
  if (x <= min1) {
    result = (min1 == max1 && min1 <= lo) ? dhi : dlo;
  } else if (x <= max1) {
    const double t = (x - min1) / (max1 - min1);
    result = dlo + t * (dhi - dlo);
  } else if (x <= max2) {
    result = dhi;
  } else if (x <= min2) {
    const double t = (x - max2) / (min2 - max2);
    result = dhi + t * (dlo - dhi);
  } else {
    result = max2 >= hi ? dhi : dlo;
  }
  return std::clamp(result, std::min(dlo, dhi), std::max(dlo, dhi));
}

}  // namespace headfit
