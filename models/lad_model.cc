#include "models/lad_model.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <set>

#include "core/data_dir.h"
#include "core/error.h"
#include "core/log.h"
#include "models/landmarks_io.h"

namespace headfit {
namespace {

constexpr int kSexParamId = 80;

// Editor panels in the viewer's order, so parameters list like the editor.
int PanelRank(const std::string& edit_group) {
  static const char* kPanels[] = {"shape_head",    "shape_eyes", "shape_ears",  "shape_nose",
                                  "shape_mouth",   "shape_chin", "shape_torso", "shape_body",
                                  "hair_eyebrows", "hair_facial"};
  for (int i = 0; i < 10; ++i) {
    if (edit_group == kPanels[i]) return i;
  }
  return 10;
}

bool IsExpressionName(const std::string& name) {
  return name.rfind("Express_", 0) == 0 || name.rfind("Lipsync_", 0) == 0 ||
         name.rfind("Blink_", 0) == 0;
}

int FindMorph(const LlmMesh& mesh, const std::string& name) {
  for (size_t m = 0; m < mesh.morphs.size(); ++m) {
    if (mesh.morphs[m].name == name) return static_cast<int>(m);
  }
  // Spec section 4: "Foo_Driven" falls back to "Foo".
  const size_t driven = name.find("_Driven");
  if (driven != std::string::npos && driven > 0) return FindMorph(mesh, name.substr(0, driven));
  return -1;
}

int Find(std::vector<int>& parent, int i) {
  while (parent[static_cast<size_t>(i)] != i) i = parent[static_cast<size_t>(i)];
  return i;
}

struct DriverLink {
  const LadParam* driver = nullptr;
  LadDriven driven;
};

}  // namespace

std::filesystem::path LadLandmarksPath() { return FindDataFile("configs/lad_landmarks.json"); }

std::unique_ptr<HeadModel> LoadLadModel(const std::filesystem::path& xml_path,
                                        const ModelOptions& options) {
  return LadModel::Load(xml_path, options);
}

std::unique_ptr<LadModel> LadModel::Load(const std::filesystem::path& xml_path,
                                         const ModelOptions& options) {
  options.Check();
  auto model = std::make_unique<LadModel>();
  model->source_ = xml_path;
  model->definition_ = ReadLadXml(xml_path);
  const LadDefinition& def = model->definition_;
  const std::string where = xml_path.string();

  const LadMeshEntry* head_entry = nullptr;
  for (const LadMeshEntry& m : def.meshes) {
    if (m.type == "headMesh" && m.lod == 0 && m.reference.empty()) head_entry = &m;
  }
  if (!head_entry) throw InputError(where + ": no <mesh type=\"headMesh\" lod=\"0\">");
  const std::filesystem::path llm_path = xml_path.parent_path() / head_entry->file_name;
  if (!std::filesystem::exists(llm_path)) {
    throw InputError(where + ": head mesh " + llm_path.string() + " (beside the XML) is missing");
  }
  model->mesh_ = ReadLlm(llm_path);
  const LlmMesh& mesh = model->mesh_;

  // Head morph params, and which driver drives each (at most one, spec 6).
  std::vector<const LadParam*> head_morphs;
  std::set<int> head_ids;
  for (const LadParam& p : def.params) {
    if (p.kind == LadParam::Kind::kMorph && p.mesh_type == "headMesh" && p.mesh_lod == 0) {
      head_morphs.push_back(&p);
      head_ids.insert(p.id);
    }
  }
  std::map<int, DriverLink> driver_of;  // head morph id -> driver
  std::map<int, DriverLink> skeleton_driver_of;
  std::map<int, const LadParam*> skeleton_by_id;
  for (const LadParam& p : def.params) {
    if (p.kind == LadParam::Kind::kSkeleton) skeleton_by_id.emplace(p.id, &p);
  }
  std::vector<const LadParam*> sliders;
  for (const LadParam& p : def.params) {
    if (p.kind != LadParam::Kind::kDriver) continue;
    bool moves_head = false;
    bool scales_head = false;
    for (const LadDriven& d : p.driven) {
      if (head_ids.count(d.id)) {
        driver_of.emplace(d.id, DriverLink{&p, d});
        moves_head = true;
      }
      auto skeleton = skeleton_by_id.find(d.id);
      if (skeleton != skeleton_by_id.end()) {
        skeleton_driver_of.emplace(d.id, DriverLink{&p, d});
        for (const LadBone& bone : skeleton->second->bones) {
          if (bone.name == "mHead" && bone.scale.norm() > 0) scales_head = true;
        }
      }
    }
    if (p.group == 0 && (moves_head || scales_head)) sliders.push_back(&p);
  }
  for (const LadParam* p : head_morphs) {
    if (p->group == 0) sliders.push_back(p);
  }
  std::stable_sort(sliders.begin(), sliders.end(), [](const LadParam* a, const LadParam* b) {
    const int ra = PanelRank(a->edit_group);
    const int rb = PanelRank(b->edit_group);
    if (ra != rb) return ra < rb;
    if (a->edit_group_order != b->edit_group_order) {
      return a->edit_group_order < b->edit_group_order;
    }
    return a->load_order < b->load_order;
  });
  if (options.lad_include_expressions) {
    for (const LadParam* p : head_morphs) {
      if (p->group == 1 && !driver_of.count(p->id) && IsExpressionName(p->name)) {
        sliders.push_back(p);
      }
    }
  }

  std::map<int, int> param_index;  // LAD id -> k
  const bool male_default = options.lad_sex == "male";
  for (const LadParam* p : sliders) {
    if (!(p->value_max > p->value_min)) {
      throw InputError(where + ": param " + std::to_string(p->id) + " has an empty range");
    }
    ParamInfo info;
    info.name = p->name;
    info.id = std::to_string(p->id);
    info.label = p->label;
    info.min = p->value_min;
    info.max = p->value_max;
    info.neutral = p->value_default;
    // A slider of the other sex moves nothing (spec 7): not fitted.
    if (!p->SexMatches(male_default)) info.fitted = false;
    if (p->id == kSexParamId) {
      info.neutral = male_default ? p->value_max : p->value_min;
      info.fitted = false;
    }
    param_index[p->id] = static_cast<int>(model->params_.size());
    model->params_.push_back(info);
  }
  const auto sex_it = param_index.find(kSexParamId);
  const int sex_param = sex_it == param_index.end() ? -1 : sex_it->second;
  double sex_threshold = 0.5;
  if (sex_param >= 0) sex_threshold = model->params_[sex_param].ToAlpha(0.5);

  // Terms: one per head morph param whose weight varies; constants baked.
  Vertices base = mesh.positions;
  std::vector<SparseDelta> deltas;
  std::map<int, int> delta_of_morph;
  std::vector<MorphTerm> terms;
  for (const LadParam* p : head_morphs) {
    const int morph = FindMorph(mesh, p->name);
    if (morph < 0) {
      throw InputError(where + ": head param " + std::to_string(p->id) + " \"" + p->name +
                       "\" has no morph of that name in " + llm_path.string());
    }
    HeadMorph entry{p->id, p->name, -1, 0.0};
    const double dlo = p->value_min;
    const double dhi = p->value_max;
    WeightFunction fn;
    bool varies = false;
    auto own = param_index.find(p->id);
    auto link = driver_of.find(p->id);
    if (own != param_index.end()) {
      const double lo = p->value_min;
      const double span = p->value_max - p->value_min;
      fn.value = [lo, span](double a) { return lo + a * span; };
      varies = true;
    } else if (link != driver_of.end()) {
      const LadParam* d = link->second.driver;
      const LadDriven driven = link->second.driven;
      const double lo = d->value_min;
      const double hi = d->value_max;
      auto driver_k = param_index.find(d->id);
      if (driver_k != param_index.end()) {
        fn.value = [lo, hi, driven, dlo, dhi](double a) {
          return LadDriverMap(lo + a * (hi - lo), lo, hi, driven, dlo, dhi);
        };
        for (double b : {driven.min1.value_or(lo), driven.max1.value_or(hi),
                         driven.max2.value_or(hi), driven.min2.value_or(hi)}) {
          fn.kinks.push_back((b - lo) / (hi - lo));
        }
        std::sort(fn.kinks.begin(), fn.kinks.end());
        varies = true;
        entry.term = static_cast<int>(terms.size());
        MorphTerm term;
        term.param = driver_k->second;
        term.weight = fn;
        terms.push_back(term);
      } else {
        const double x = d->id == kSexParamId ? (male_default ? 1.0 : 0.0) : d->value_default;
        entry.constant = LadDriverMap(x, lo, hi, driven, dlo, dhi);
      }
    } else {
      entry.constant = p->value_default;
    }
    if (varies && own != param_index.end()) {
      entry.term = static_cast<int>(terms.size());
      MorphTerm term;
      term.param = own->second;
      term.weight = fn;
      terms.push_back(term);
    }
    if (p->sex != "both") {
      if (entry.term >= 0 && sex_param >= 0) {
        MorphTerm& term = terms[static_cast<size_t>(entry.term)];
        term.gate.param = sex_param;
        term.gate.threshold = sex_threshold;
        term.gate.above = p->sex == "male";
        term.gate.fallback = p->value_default;
      } else if (!p->SexMatches(male_default)) {
        entry.constant = p->value_default;
      }
    }
    if (entry.term >= 0) {
      auto cached = delta_of_morph.find(morph);
      if (cached == delta_of_morph.end()) {
        SparseDelta delta;
        delta.name = mesh.morphs[static_cast<size_t>(morph)].name;
        delta.indices = mesh.morphs[static_cast<size_t>(morph)].indices;
        delta.offsets = mesh.morphs[static_cast<size_t>(morph)].delta_position;
        deltas.push_back(std::move(delta));
        cached = delta_of_morph.emplace(morph, static_cast<int>(deltas.size()) - 1).first;
      }
      terms[static_cast<size_t>(entry.term)].delta = cached->second;
    } else if (entry.constant != 0.0) {
      const LlmMorph& m = mesh.morphs[static_cast<size_t>(morph)];
      for (size_t j = 0; j < m.indices.size(); ++j) {
        base.row(m.indices[j]) += entry.constant * m.delta_position[j].transpose();
      }
    }
    model->head_morphs_.push_back(entry);
  }
  const int num_params = static_cast<int>(model->params_.size());
  model->morphs_ = LinearMorphs(std::move(base), std::move(deltas), std::move(terms), num_params);

  // Head Size (step 5): the slider that scales mHead, and the neck scale at
  // the neutral shape (neck sliders are not parameters here).
  model->bone_scale_ = options.lad_head_size_bone_scale;
  for (const auto& [skeleton_id, link] : skeleton_driver_of) {
    const LadParam* skeleton = skeleton_by_id.at(skeleton_id);
    for (const LadBone& bone : skeleton->bones) {
      if (bone.name != "mHead" || bone.scale.norm() == 0) continue;
      auto k = param_index.find(link.driver->id);
      if (k == param_index.end()) continue;
      model->head_size_param_ = k->second;
      model->head_size_driven_ = link.driven;
      model->head_size_lo_ = link.driver->value_min;
      model->head_size_hi_ = link.driver->value_max;
      model->scale_lo_ = skeleton->value_min;
      model->scale_hi_ = skeleton->value_max;
      model->params_[static_cast<size_t>(k->second)].fitted = model->bone_scale_;
    }
  }
  for (const auto& [id, skeleton] : skeleton_by_id) {
    for (const LadBone& bone : skeleton->bones) {
      if (bone.name != "mNeck") continue;
      double weight = skeleton->value_default;
      auto link = skeleton_driver_of.find(id);
      if (link != skeleton_driver_of.end()) {
        const LadParam* d = link->second.driver;
        const double x = d->id == kSexParamId ? (male_default ? 1.0 : 0.0) : d->value_default;
        weight = LadDriverMap(x, d->value_min, d->value_max, link->second.driven,
                              skeleton->value_min, skeleton->value_max);
      }
      if (skeleton->SexMatches(male_default)) model->neck_scale_ += weight * bone.scale;
    }
  }

  model->frame_.units = "m";
  model->frame_.meters_per_unit = 1.0;
  model->frame_.up = Eigen::Vector3d::UnitZ();
  model->frame_.forward = Eigen::Vector3d::UnitX();

  const int n = static_cast<int>(mesh.positions.rows());
  std::vector<int> parent(static_cast<size_t>(n));
  std::iota(parent.begin(), parent.end(), 0);
  for (const auto& [src, dst] : mesh.remaps) {
    const int a = Find(parent, src);
    const int b = Find(parent, dst);
    parent[static_cast<size_t>(std::max(a, b))] = std::min(a, b);
  }
  model->weld_.resize(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) model->weld_[static_cast<size_t>(i)] = Find(parent, i);

  // The head layer set's two image layers (avatar_lad.xml, <layer_set
  // body_region="head">: "base" = head_skingrain.tga under the skin colour,
  // "headcolor" = head_color.tga over it), when they sit beside the XML.
  // The base UVs are used: the texture stays glued to the base surface (the
  // morphs' uv deltas, which the reader skips, would slide it slightly).
  const std::filesystem::path folder = xml_path.parent_path();
  const std::filesystem::path color = folder / kLadHeadColorTexture;
  const std::filesystem::path detail = folder / kLadHeadDetailTexture;
  const bool has_color = std::filesystem::is_regular_file(color);
  const bool has_detail = std::filesystem::is_regular_file(detail);
  if (has_color || has_detail) {
    model->texture_.uvs = mesh.uvs;
    if (has_color) model->texture_.color = color;
    if (has_detail) model->texture_.detail = detail;
    model->has_texture_ = true;
  }

  model->LoadEyes(xml_path, male_default);

  // A missing map is not fatal: a model without landmarks gets them bound by
  // detection at its first run.
  std::filesystem::path landmarks;
  try {
    landmarks = LadLandmarksPath();
  } catch (const InputError& e) {
    LogWarning(std::string("LAD landmark map: ") + e.what() + "; no landmarks");
  }
  if (!landmarks.empty()) {
    model->landmarks_ = ReadLandmarkMap(landmarks, n, static_cast<int>(mesh.faces.rows()));
  }
  return model;
}

double LadModel::WeightSource::At(const Eigen::VectorXd& alpha) const {
  if (param < 0) return constant;
  const double raw = lo + alpha[param] * (hi - lo);
  return driven ? LadDriverMap(raw, lo, hi, link, dlo, dhi) : raw;
}

LadModel::WeightSource LadModel::MakeWeightSource(const LadParam& param, bool male) const {
  WeightSource source;
  source.constant = param.value_default;
  if (!param.SexMatches(male)) return source;  // spec 7: the default
  auto slider = [&](int id) {
    for (int k = 0; k < NumParams(); ++k) {
      if (LadId(k) == id) return k;
    }
    return -1;
  };
  const int own = slider(param.id);
  if (own >= 0) {
    source.param = own;
    source.lo = param.value_min;
    source.hi = param.value_max;
    return source;
  }
  for (const LadParam& driver : definition_.params) {
    if (driver.kind != LadParam::Kind::kDriver) continue;
    for (const LadDriven& driven : driver.driven) {
      if (driven.id != param.id) continue;
      const int k = slider(driver.id);
      if (k >= 0) {
        source.param = k;
        source.driven = true;
        source.link = driven;
        source.lo = driver.value_min;
        source.hi = driver.value_max;
        source.dlo = param.value_min;
        source.dhi = param.value_max;
      } else {
        const double x = driver.id == kSexParamId ? (male ? 1.0 : 0.0) : driver.value_default;
        source.constant = LadDriverMap(x, driver.value_min, driver.value_max, driven,
                                       param.value_min, param.value_max);
      }
      return source;  // at most one driver per param (spec 6)
    }
  }
  return source;
}

void LadModel::LoadEyes(const std::filesystem::path& xml_path, bool male) {
  struct Side {
    const char* mesh_type;
    const char* joint;
    const char* name;
    Eigen::Vector3d pivot;
  };
  const Side sides[2] = {{"eyeBallLeftMesh", "mEyeLeft", "eyeball_left", kLadEyeLeftPivot},
                         {"eyeBallRightMesh", "mEyeRight", "eyeball_right", kLadEyeRightPivot}};
  const std::string where = xml_path.string();
  std::map<std::filesystem::path, LlmMesh> files;  // both sides share one
  std::vector<EyeRig> eyes;
  for (const Side& side : sides) {
    const LadMeshEntry* entry = nullptr;
    for (const LadMeshEntry& m : definition_.meshes) {
      if (m.type == side.mesh_type && m.lod == 0 && m.reference.empty()) entry = &m;
    }
    if (!entry) {
      LogInfo("LAD: " + where + " has no <mesh type=\"" + side.mesh_type +
              "\" lod=\"0\">; synthetic photos show no eyeballs");
      return;
    }
    const std::filesystem::path file = xml_path.parent_path() / entry->file_name;
    auto loaded = files.find(file);
    if (loaded == files.end()) {
      if (!std::filesystem::exists(file)) {
        LogInfo("LAD: eye mesh " + file.string() +
                " not found beside the XML; synthetic photos show no eyeballs");
        return;
      }
      LlmMesh mesh = ReadLlm(file);
      if (mesh.positions.rows() == 0 || mesh.faces.rows() == 0) {
        throw InputError(file.string() + ": the eye mesh has no triangles");
      }
      // Spec 2.5: an unskinned mesh's header is its node's transform under
      // the joint (identity in the shipped file); bake it into the local
      // coordinates: v -> position + R (scale . v), R = Rz Ry Rx.
      const Eigen::Vector3d deg = mesh.header_rotation_deg * (M_PI / 180.0);
      const Eigen::Matrix3d r = (Eigen::AngleAxisd(deg.z(), Eigen::Vector3d::UnitZ()) *
                                 Eigen::AngleAxisd(deg.y(), Eigen::Vector3d::UnitY()) *
                                 Eigen::AngleAxisd(deg.x(), Eigen::Vector3d::UnitX()))
                                    .toRotationMatrix();
      const Eigen::Matrix3d linear = r * mesh.header_scale.asDiagonal();
      mesh.positions =
          (mesh.positions * linear.transpose()).rowwise() + mesh.header_position.transpose();
      for (LlmMorph& morph : mesh.morphs) {
        for (Eigen::Vector3d& d : morph.delta_position) d = linear * d;
      }
      loaded = files.emplace(file, std::move(mesh)).first;
    }
    EyeRig eye;
    eye.name = side.name;
    eye.pivot = side.pivot;
    eye.mesh = loaded->second;
    for (const LadParam& p : definition_.params) {
      if (p.kind == LadParam::Kind::kMorph && p.mesh_type == side.mesh_type && p.mesh_lod == 0) {
        const int morph = FindMorph(eye.mesh, p.name);
        if (morph < 0) {
          throw InputError(where + ": eye param " + std::to_string(p.id) + " \"" + p.name +
                           "\" has no morph of that name in " + file.string());
        }
        eye.morphs.emplace_back(MakeWeightSource(p, male), morph);
      }
      if (p.kind != LadParam::Kind::kSkeleton) continue;
      for (const LadBone& bone : p.bones) {
        if (bone.name == side.joint) {
          eye.bone.push_back({MakeWeightSource(p, male), bone.scale, bone.offset});
        }
      }
    }
    eyes.push_back(std::move(eye));
  }
  for (const LadParam& p : definition_.params) {
    if (p.kind != LadParam::Kind::kSkeleton) continue;
    for (const LadBone& bone : p.bones) {
      if (bone.name == "mHead" && bone.scale.norm() > 0) {
        head_bone_.push_back({MakeWeightSource(p, male), bone.scale, Eigen::Vector3d::Zero()});
      }
    }
  }
  eyes_ = std::move(eyes);
}

// The viewer places an eyeball at its joint: world = c + S_eye . v, with v
// the eye mesh after its morphs (Eyeball_Size), S_eye the eye joint's own
// scale (1 + sum e_p scale_p: Head Size 655, Eye Size 30689) and
// c = P_head + S_head . (P_eye - P_head + sum e_p offset_p): the eye-bone
// offsets (Eye Spacing, Face Shear, Head Length, Eye Depth, Eye Size) in
// mHead's frame, stretched by mHead's scale (spec 8). With the Head Size
// bone scale off, Evaluate() is the viewer's head with the mHead scale
// about P_head divided out, so the eyes get the same similarity removed:
// c = P_head + offset, S = S_eye / S_head. Not modelled: the neck's shift
// of the whole head (ignored for the head mesh too), the small pos/pivot
// difference of the skeleton file (spec 2.6), eye rotation (gaze is +X),
// the unreferenced eyeball_meshParallel morph and the LOD file.
std::vector<RenderPart> LadModel::RenderParts(const Eigen::VectorXd& alpha) const {
  if (alpha.size() != NumParams()) {
    throw InputError("model " + Name() + ": expected " + std::to_string(NumParams()) +
                     " parameters, got " + std::to_string(alpha.size()));
  }
  for (Eigen::Index k = 0; k < alpha.size(); ++k) {
    if (!std::isfinite(alpha[k]) || alpha[k] < 0.0 || alpha[k] > 1.0) {
      throw InputError("model " + Name() + ": parameter '" + params_[k].name +
                       "' = " + std::to_string(alpha[k]) + " is outside [0, 1]");
    }
  }
  Eigen::Vector3d head_scale = Eigen::Vector3d::Ones();
  for (const BoneTerm& term : head_bone_) head_scale += term.weight.At(alpha) * term.scale;
  std::vector<RenderPart> parts;
  for (const EyeRig& eye : eyes_) {
    Vertices shaped = eye.mesh.positions;
    for (const auto& [weight, m] : eye.morphs) {
      const double e = weight.At(alpha);
      if (e == 0.0) continue;
      const LlmMorph& morph = eye.mesh.morphs[static_cast<size_t>(m)];
      for (size_t j = 0; j < morph.indices.size(); ++j) {
        shaped.row(morph.indices[j]) += e * morph.delta_position[j].transpose();
      }
    }
    Eigen::Vector3d offset = eye.pivot - kLadHeadPivot;
    Eigen::Vector3d scale = Eigen::Vector3d::Ones();
    for (const BoneTerm& term : eye.bone) {
      const double e = term.weight.At(alpha);
      offset += e * term.offset;
      scale += e * term.scale;
    }
    Eigen::Vector3d centre = kLadHeadPivot + offset;
    if (bone_scale_) {
      centre = kLadHeadPivot + head_scale.cwiseProduct(offset);
    } else {
      scale = scale.cwiseQuotient(head_scale);
    }
    RenderPart part;
    part.kind = "eyeball";
    part.name = eye.name;
    part.vertices = (shaped * scale.asDiagonal()).rowwise() + centre.transpose();
    part.faces = eye.mesh.faces;
    part.local = eye.mesh.positions;
    parts.push_back(std::move(part));
  }
  return parts;
}

double LadModel::HeadScale(const Eigen::VectorXd& alpha, double* slope) const {
  const double lo = head_size_lo_;
  const double hi = head_size_hi_;
  WeightFunction fn;
  const LadDriven driven = head_size_driven_;
  const double dlo = scale_lo_;
  const double dhi = scale_hi_;
  fn.value = [=](double a) { return LadDriverMap(lo + a * (hi - lo), lo, hi, driven, dlo, dhi); };
  for (double b : {driven.min1.value_or(lo), driven.max1.value_or(hi), driven.max2.value_or(hi),
                   driven.min2.value_or(hi)}) {
    fn.kinks.push_back((b - lo) / (hi - lo));
  }
  const double a = alpha[head_size_param_];
  if (slope) *slope = fn.Slope(a);
  return 1.0 + fn.value(a);
}

Vertices LadModel::DoEvaluate(const Eigen::VectorXd& alpha) const {
  Vertices t = morphs_.Evaluate(alpha);
  if (!bone_scale_ || head_size_param_ < 0 || mesh_.weights.size() == 0) return t;
  const double k = HeadScale(alpha, nullptr);
  for (Eigen::Index i = 0; i < t.rows(); ++i) {
    // Palette [mChest, mNeck, mHead]: blend of entries floor(w), floor(w)+1.
    const double w = mesh_.weights[i];
    const double f_head = std::clamp(w - 1.0, 0.0, 1.0);
    const Eigen::Vector3d v = t.row(i).transpose();
    const Eigen::Vector3d neck = neck_scale_.cwiseProduct(v - kLadNeckPivot) + kLadNeckPivot;
    const Eigen::Vector3d head = k * (v - kLadHeadPivot) + kLadHeadPivot;
    t.row(i) = ((1.0 - f_head) * neck + f_head * head).transpose();
  }
  return t;
}

Eigen::SparseMatrix<double> LadModel::Jacobian(const Eigen::VectorXd& alpha) const {
  Eigen::SparseMatrix<double> j = morphs_.Jacobian(alpha);
  if (!bone_scale_ || head_size_param_ < 0 || mesh_.weights.size() == 0) return j;
  double dk = 0.0;
  const double k = HeadScale(alpha, &dk);
  const Vertices t = morphs_.Evaluate(alpha);
  std::vector<Eigen::Triplet<double>> triplets;
  for (int col = 0; col < j.outerSize(); ++col) {
    for (Eigen::SparseMatrix<double>::InnerIterator it(j, col); it; ++it) {
      const int i = static_cast<int>(it.row() / 3);
      const int c = static_cast<int>(it.row() % 3);
      const double f_head = std::clamp(mesh_.weights[i] - 1.0, 0.0, 1.0);
      triplets.emplace_back(it.row(), col,
                            ((1.0 - f_head) * neck_scale_[c] + f_head * k) * it.value());
    }
  }
  if (dk != 0.0) {
    for (Eigen::Index i = 0; i < t.rows(); ++i) {
      const double f_head = std::clamp(mesh_.weights[i] - 1.0, 0.0, 1.0);
      if (f_head == 0.0) continue;
      for (int c = 0; c < 3; ++c) {
        triplets.emplace_back(3 * i + c, head_size_param_,
                              f_head * (t(i, c) - kLadHeadPivot[c]) * dk);
      }
    }
  }
  Eigen::SparseMatrix<double> out(j.rows(), j.cols());
  out.setFromTriplets(triplets.begin(), triplets.end());
  return out;
}

std::vector<LadModel::MorphWeight> LadModel::HeadMorphWeights(const Eigen::VectorXd& alpha) const {
  const std::vector<double> weights = morphs_.TermWeights(alpha);
  std::vector<MorphWeight> out;
  for (const HeadMorph& m : head_morphs_) {
    out.push_back({m.id, m.name, m.term >= 0 ? weights[static_cast<size_t>(m.term)] : m.constant});
  }
  return out;
}

}  // namespace headfit
