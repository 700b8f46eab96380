// The LAD reference head (avatar_lad.xml + avatar_head.llm) as Xi.
//
// Parameters: the user-editable head sliders (group-0 params that move a
// head-mesh morph directly or through a driver, plus Head Size), ordered by
// editor panel like the viewer; the sex switch `male` (80) is a fixed,
// non-fitted choice set by ModelOptions::lad_sex. Optionally the expression
// morphs. Evaluation is the spec's morph-only rule in the mesh frame
// (section 10 steps 1-4); step 5 (Head Size as a bone scale) is an option.
// All 1132 vertices are kept in file order.
#ifndef HEADFIT_MODELS_LAD_MODEL_H_
#define HEADFIT_MODELS_LAD_MODEL_H_

#include <filesystem>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "models/lad_xml.h"
#include "models/linear_morphs.h"
#include "models/llm_reader.h"
#include "models/model.h"

namespace headfit {

class LadModel : public HeadModel {
 public:
  static std::unique_ptr<LadModel> Load(const std::filesystem::path& xml_path,
                                        const ModelOptions& options);

  std::string Kind() const override { return "lad"; }
  std::string Name() const override { return "lad"; }
  std::filesystem::path Source() const override { return source_; }
  const std::vector<ParamInfo>& Params() const override { return params_; }
  int NumVertices() const override { return static_cast<int>(mesh_.positions.rows()); }
  const Faces& GetFaces() const override { return mesh_.faces; }
  bool HasJacobian() const override { return true; }
  Eigen::SparseMatrix<double> Jacobian(const Eigen::VectorXd& alpha) const override;
  const LandmarkMap& Landmarks() const override { return landmarks_; }
  const Eigen::VectorXd& Importance() const override { return importance_; }
  const ModelFrame& Frame() const override { return frame_; }
  std::vector<int> WeldMap() const override { return weld_; }
  // head_color.tga / head_skingrain.tga beside the XML with the .llm UVs;
  // nullptr when neither file is there.
  const TextureInfo* Texture() const override { return has_texture_ ? &texture_ : nullptr; }

  // The two eyeballs (avatar_eye.llm beside the XML, when it is there),
  // placed at the eye joints for alpha in the frame of Evaluate(alpha); see
  // the .cc for what of the eye bones is modelled.
  std::vector<RenderPart> RenderParts(const Eigen::VectorXd& alpha) const override;
  bool has_eyes() const { return !eyes_.empty(); }

  // The raw .llm mesh (base positions B, morph data, remaps).
  const LlmMesh& llm() const { return mesh_; }
  const LadDefinition& definition() const { return definition_; }
  // Effective weight e_p of every head-mesh morph param at alpha (spec
  // section 10 step 3), as (param id, morph name, weight).
  struct MorphWeight {
    int id;
    std::string name;
    double weight;
  };
  std::vector<MorphWeight> HeadMorphWeights(const Eigen::VectorXd& alpha) const;
  // The group-0 LAD param id of parameter k (ParamInfo::id as an int).
  int LadId(int k) const { return std::stoi(params_[static_cast<size_t>(k)].id); }

 protected:
  Vertices DoEvaluate(const Eigen::VectorXd& alpha) const override;

 private:
  // The effective weight e_p of one LAD param at alpha (spec section 7):
  // its own slider, the driver map of its driver's slider, or a constant
  // (default, or its driver's default) when neither is a parameter.
  struct WeightSource {
    int param = -1;       // slider k that sets it (own or driver); -1: constant
    bool driven = false;  // through the driver map below
    LadDriven link;
    double lo = 0, hi = 1;    // the slider's raw range
    double dlo = 0, dhi = 1;  // the driven param's range
    double constant = 0;
    double At(const Eigen::VectorXd& alpha) const;
  };
  WeightSource MakeWeightSource(const LadParam& param, bool male) const;
  // A bone's scale / offset contribution: e_p * (scale, offset).
  struct BoneTerm {
    WeightSource weight;
    Eigen::Vector3d scale = Eigen::Vector3d::Zero();
    Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  };
  struct EyeRig {
    std::string name;  // "eyeball_left" / "eyeball_right"
    Eigen::Vector3d pivot = Eigen::Vector3d::Zero();
    LlmMesh mesh;
    std::vector<std::pair<WeightSource, int>> morphs;  // (weight, morph index)
    std::vector<BoneTerm> bone;                        // mEyeLeft / mEyeRight
  };
  void LoadEyes(const std::filesystem::path& xml_path, bool male);

  // Step 5: Head Size as a bone scale (only when the option is on).
  double HeadScale(const Eigen::VectorXd& alpha, double* slope) const;

  std::filesystem::path source_;
  LadDefinition definition_;
  LlmMesh mesh_;
  std::vector<ParamInfo> params_;
  LinearMorphs morphs_;
  // One entry per head morph param, in XML order: its term index in
  // morphs_ (-1 when its weight is a constant, baked into morphs_.base()).
  struct HeadMorph {
    int id;
    std::string name;
    int term;
    double constant;
  };
  std::vector<HeadMorph> head_morphs_;
  bool bone_scale_ = false;
  int head_size_param_ = -1;
  LadDriven head_size_driven_;
  double head_size_lo_ = 0, head_size_hi_ = 1, scale_lo_ = 0, scale_hi_ = 0;
  Eigen::Vector3d neck_scale_ = Eigen::Vector3d::Ones();
  LandmarkMap landmarks_;
  Eigen::VectorXd importance_;
  ModelFrame frame_;
  std::vector<int> weld_;
  TextureInfo texture_;
  bool has_texture_ = false;
  std::vector<EyeRig> eyes_;         // empty: no eye file
  std::vector<BoneTerm> head_bone_;  // skeleton params scaling mHead
};

std::unique_ptr<HeadModel> LoadLadModel(const std::filesystem::path& xml_path,
                                        const ModelOptions& options);

// The shipped landmark map of the LAD head (configs/lad_landmarks.json).
std::filesystem::path LadLandmarksPath();

// The head layer set's texture files (looked for beside avatar_lad.xml).
inline constexpr char kLadHeadColorTexture[] = "head_color.tga";
inline constexpr char kLadHeadDetailTexture[] = "head_skingrain.tga";

// Bind pivots of the mHead and mNeck joints (metres, spec 2.6).
inline const Eigen::Vector3d kLadHeadPivot(-0.024875, 0.0, 1.682703);
inline const Eigen::Vector3d kLadNeckPivot(-0.024875, 0.0, 1.607073);
// Bind pivots of the eye joints (children of mHead; spec 2.6).
inline const Eigen::Vector3d kLadEyeLeftPivot(0.073586, 0.036, 1.761703);
inline const Eigen::Vector3d kLadEyeRightPivot(0.073591, -0.036, 1.761703);

}  // namespace headfit

#endif  // HEADFIT_MODELS_LAD_MODEL_H_
