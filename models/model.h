// The parametric head model Xi: K parameters in [0,1] in, a head mesh out.
//
// Implementations: a morph-target model (headfit-model/1 folder), the LAD
// reference head (avatar_lad.xml + avatar_head.llm), and a black-box command
// whose inside is unknown. Every consumer (calibration, fitting, synth) uses
// only this interface.
#ifndef HEADFIT_MODELS_MODEL_H_
#define HEADFIT_MODELS_MODEL_H_

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <atomic>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "core/mesh.h"
#include "core/options.h"

namespace headfit {

// One parameter. Raw value (the model's own units) = min + alpha * (max - min).
struct ParamInfo {
  std::string name;   // unique key in params.json (LAD: the XML name)
  std::string id;     // the model's own id (LAD: numeric id), else = name
  std::string label;  // for people; = name when the model has none
  double min = 0.0;
  double max = 1.0;
  double neutral = 0.0;  // raw value at the base model O
  bool fitted = true;    // false for fixed choices (e.g. LAD's sex switch)

  double ToRaw(double alpha) const { return min + alpha * (max - min); }
  double ToAlpha(double raw) const { return max > min ? (raw - min) / (max - min) : 0.0; }
  double NeutralAlpha() const { return ToAlpha(neutral); }
};

// Where an iBUG landmark (1-based index 1..68) sits on the mesh: a vertex, or
// a point on a face given by barycentric weights.
struct LandmarkBinding {
  int ibug_index = 0;
  int vertex = -1;  // >= 0 for a vertex binding
  int face = -1;    // >= 0 for a barycentric binding
  Eigen::Vector3d barycentric{1.0, 0.0, 0.0};
};

struct LandmarkMap {
  std::vector<LandmarkBinding> bindings;  // usually 68, some may be missing

  // Position of a binding on a mesh with these vertices and faces.
  Eigen::Vector3d Position(const LandmarkBinding& binding, const Vertices& vertices,
                           const Faces& faces) const;
};

// Orientation and units of the model frame, so cameras and reports can be
// placed: `up` points to the top of the head, `forward` where the face looks.
struct ModelFrame {
  std::string units = "mm";
  double meters_per_unit = 0.001;
  Eigen::Vector3d up{0.0, 1.0, 0.0};
  Eigen::Vector3d forward{0.0, 0.0, 1.0};
};

// A surface texture the model ships with (optional; only LAD has one).
// The renderer maps it through the UVs instead of painting the procedural
// skin base; features (eyes, brows, lips, hair) are still layered on top.
struct TextureInfo {
  // Per vertex (NumVertices() x 2). (0, 0) is the bottom-left corner of the
  // images, (1, 1) the top-right (OpenGL convention, as LAD's .llm).
  Eigen::Matrix<double, Eigen::Dynamic, 2> uvs;
  // Colour layer (TGA), composited over the skin by its alpha (opaque when
  // it has none). Empty: no colour layer.
  std::filesystem::path color;
  // Greyscale detail layer (TGA) that multiplies the skin colour, e.g. skin
  // grain. Empty: no detail layer.
  std::filesystem::path detail;
};

// A render-only part of a model (LAD's eyeballs): drawn by `synth` with its
// own appearance in the same frame as Evaluate(alpha), but not part of
// T(alpha): no vertices of the fitted mesh, no landmarks, never fitted.
struct RenderPart {
  // What it is, so the renderer can pick an appearance: "eyeball".
  std::string kind;
  // Which one, for logs and tests: "eyeball_left", "eyeball_right".
  std::string name;
  Vertices vertices;  // placed, in the model frame
  Faces faces;
  // Per vertex, the part's own coordinates that its appearance is defined
  // in (eyeball: the eye-joint frame, centre at 0, cornea along +X).
  Vertices local;
};

class HeadModel {
 public:
  virtual ~HeadModel() = default;

  // "morph", "lad" or "command".
  virtual std::string Kind() const = 0;
  // A short name for reports (folder name, "lad", ...).
  virtual std::string Name() const = 0;
  // Where the model was loaded from (recorded in workspaces).
  virtual std::filesystem::path Source() const = 0;

  virtual const std::vector<ParamInfo>& Params() const = 0;
  int NumParams() const { return static_cast<int>(Params().size()); }
  // Index of a parameter by name or id; -1 if none.
  int FindParam(const std::string& name_or_id) const;
  // alpha of O = Xi(neutral).
  Eigen::VectorXd NeutralAlpha() const;

  virtual int NumVertices() const = 0;
  virtual const Faces& GetFaces() const = 0;

  // Vertices of T(alpha). alpha must have NumParams() entries in [0,1]
  // (InputError otherwise). Thread-safe. Counts the evaluation.
  Vertices Evaluate(const Eigen::VectorXd& alpha) const;
  Mesh EvaluateMesh(const Eigen::VectorXd& alpha) const;

  // True when the model knows its derivatives (morph models, LAD).
  virtual bool HasJacobian() const { return false; }
  // dT/dalpha on the linear piece that contains alpha, as a sparse
  // (3 * NumVertices()) x NumParams() matrix; row 3*i+c is coordinate c of
  // vertex i. At a kink the piece on the right is used (the left at alpha=1).
  // Throws NotImplementedError when HasJacobian() is false.
  virtual Eigen::SparseMatrix<double> Jacobian(const Eigen::VectorXd& alpha) const;

  virtual const LandmarkMap& Landmarks() const = 0;
  // nu_i per vertex; empty means "no importance data" (uniform).
  virtual const Eigen::VectorXd& Importance() const = 0;
  virtual const ModelFrame& Frame() const = 0;

  // weld[i] = the representative of vertex i's group of coincident seam
  // copies (LAD remaps); identity when the model has no seams. Used so that a
  // seam point is not counted several times in losses.
  virtual std::vector<int> WeldMap() const;

  // The model's own surface texture, or nullptr (the default) when it has
  // none, as for morph models and black boxes.
  virtual const TextureInfo* Texture() const { return nullptr; }

  // Render-only parts placed for alpha (as Evaluate(alpha); InputError for a
  // bad alpha); none by default. Not counted as evaluations.
  virtual std::vector<RenderPart> RenderParts(const Eigen::VectorXd& /*alpha*/) const { return {}; }

  // How many times Evaluate() ran (black-box cost accounting).
  int64_t EvaluationCount() const { return evaluation_count_.load(); }
  void ResetEvaluationCount() const { evaluation_count_ = 0; }

 protected:
  virtual Vertices DoEvaluate(const Eigen::VectorXd& alpha) const = 0;

 private:
  mutable std::atomic<int64_t> evaluation_count_{0};
};

// A model that answers every question as `inner` does (which must outlive
// it); a decorator derives from it and overrides what it changes, such as
// the vertices (fitting's MetricModel).
class ForwardingModel : public HeadModel {
 public:
  explicit ForwardingModel(const HeadModel& inner) : inner_(inner) {}

  std::string Kind() const override { return inner_.Kind(); }
  std::string Name() const override { return inner_.Name(); }
  std::filesystem::path Source() const override { return inner_.Source(); }
  const std::vector<ParamInfo>& Params() const override { return inner_.Params(); }
  int NumVertices() const override { return inner_.NumVertices(); }
  const Faces& GetFaces() const override { return inner_.GetFaces(); }
  bool HasJacobian() const override { return inner_.HasJacobian(); }
  Eigen::SparseMatrix<double> Jacobian(const Eigen::VectorXd& alpha) const override {
    return inner_.Jacobian(alpha);
  }
  const LandmarkMap& Landmarks() const override { return inner_.Landmarks(); }
  const Eigen::VectorXd& Importance() const override { return inner_.Importance(); }
  const ModelFrame& Frame() const override { return inner_.Frame(); }
  std::vector<int> WeldMap() const override { return inner_.WeldMap(); }
  const TextureInfo* Texture() const override { return inner_.Texture(); }
  std::vector<RenderPart> RenderParts(const Eigen::VectorXd& alpha) const override {
    return inner_.RenderParts(alpha);
  }

 protected:
  const HeadModel& inner() const { return inner_; }
  Vertices DoEvaluate(const Eigen::VectorXd& alpha) const override {
    return inner_.Evaluate(alpha);
  }

 private:
  const HeadModel& inner_;
};

// Options that change which model is built from the files (config "model.*").
struct ModelOptions {
  // LAD: include Head Size as a bone scale (spec section 10 step 5).
  bool lad_head_size_bone_scale = false;
  // LAD: also expose expression params (Express_*, Lipsync, Blink) as params.
  bool lad_include_expressions = false;
  // LAD: the avatar sex, a fixed non-fitted choice ("female" or "male").
  std::string lad_sex = "female";
  // Black box: seconds before a generator run is killed.
  double command_timeout_s = 60.0;
  // A landmarks file (headfit-landmarks/1) that replaces the model's own
  // binding, e.g. one written by `headfit model landmarks`; empty: the model's.
  std::filesystem::path landmarks;

  static const OptionSchema<ModelOptions>& Schema();  // section "model"
  void Check() const;
};

// MODEL is a model folder (with model.json), a model.json file, or a LAD
// avatar_lad.xml (mesh files found beside it). Throws InputError naming the
// file and problem.
std::unique_ptr<HeadModel> LoadModel(const std::filesystem::path& path,
                                     const ModelOptions& options = {});

// `model` with another landmark binding; everything else is the model's.
std::unique_ptr<HeadModel> WithLandmarks(std::unique_ptr<HeadModel> model, LandmarkMap landmarks);

}  // namespace headfit

#endif  // HEADFIT_MODELS_MODEL_H_
