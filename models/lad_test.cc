// The LAD loader against the spec (../shared/docs/lad_format.md): test
// vectors of section 10.1, an independent evaluation, the Jacobian, the
// weld map, the landmark map and the archetype export.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <optional>
#include <random>
#include <set>

#include "core/error.h"
#include "core/file_util.h"
#include "core/testing.h"
#include "models/lad_export.h"
#include "models/lad_model.h"
#include "models/landmarks_io.h"
#include "models/llm_reader.h"

namespace headfit {
namespace {

constexpr double kSpecTol = 1e-6;  // the spec's "agree within about 1e-6"

std::filesystem::path LadXml() { return testing::SharedDataDir() / "lad" / "avatar_lad.xml"; }

std::unique_ptr<LadModel> Load(const ModelOptions& options = {}) {
  return LadModel::Load(LadXml(), options);
}

int Param(const LadModel& model, int id) {
  const int k = model.FindParam(std::to_string(id));
  EXPECT_GE(k, 0) << "no param with id " << id;
  return k;
}

struct Expected {
  int nonzero_weights;
  int moved;
  double max_move;
  Eigen::Vector3d sum, v454, v62, v700;
};

void CheckCase(const LadModel& model, const Eigen::VectorXd& alpha, const Expected& e,
               const std::string& name) {
  SCOPED_TRACE(name);
  const Vertices t = model.Evaluate(alpha);
  const Vertices& b = model.llm().positions;
  int nonzero = 0;
  for (const auto& w : model.HeadMorphWeights(alpha)) nonzero += w.weight != 0.0 ? 1 : 0;
  EXPECT_EQ(nonzero, e.nonzero_weights);
  int moved = 0;
  double max_move = 0;
  for (int i = 0; i < t.rows(); ++i) {
    const double d = (t.row(i) - b.row(i)).norm();
    moved += d > 0 ? 1 : 0;
    max_move = std::max(max_move, d);
  }
  EXPECT_EQ(moved, e.moved);
  EXPECT_NEAR(max_move, e.max_move, kSpecTol);
  const Eigen::Vector3d sum = t.colwise().sum().transpose();
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(sum[c], e.sum[c], kSpecTol) << "sum " << c;
    EXPECT_NEAR(t(454, c), e.v454[c], kSpecTol) << "vertex 454 " << c;
    EXPECT_NEAR(t(62, c), e.v62[c], kSpecTol) << "vertex 62 " << c;
    EXPECT_NEAR(t(700, c), e.v700[c], kSpecTol) << "vertex 700 " << c;
  }
}

TEST(LadTest, LoadsTheHeadSlidersAndMesh) {
  HEADFIT_REQUIRE_SHARED("lad/avatar_lad.xml");
  const auto model = Load();
  EXPECT_EQ(model->Kind(), "lad");
  EXPECT_EQ(model->NumVertices(), 1132);
  EXPECT_EQ(model->GetFaces().rows(), 1844);
  EXPECT_EQ(model->NumParams(), 60);
  std::set<std::string> names;
  for (const auto& p : model->Params()) EXPECT_TRUE(names.insert(p.name).second) << p.name;
  const auto& sex = model->Params()[Param(*model, 80)];
  EXPECT_FALSE(sex.fitted);
  EXPECT_EQ(sex.neutral, 0.0);
  EXPECT_FALSE(model->Params()[Param(*model, 682)].fitted) << "Head Size moves no morph";
  EXPECT_EQ(model->Params()[Param(*model, 759)].neutral, 0.5);
  EXPECT_EQ(model->Frame().units, "m");
  EXPECT_EQ(model->Frame().up, Eigen::Vector3d::UnitZ());
  EXPECT_EQ(model->Frame().forward, Eigen::Vector3d::UnitX());
  // Weld map: 175 remaps -> 957 distinct positions (spec 2.3).
  const std::vector<int> weld = model->WeldMap();
  std::set<int> reps(weld.begin(), weld.end());
  EXPECT_EQ(reps.size(), 957u);
  for (size_t i = 0; i < weld.size(); ++i) {
    EXPECT_LT((model->llm().positions.row(i) - model->llm().positions.row(weld[i])).norm(), 1e-9);
  }
  ModelOptions with_expressions;
  with_expressions.lad_include_expressions = true;
  EXPECT_EQ(Load(with_expressions)->NumParams(), 60 + 24);
  ModelOptions male;
  male.lad_sex = "male";
  const auto male_model = Load(male);
  EXPECT_EQ(male_model->Params()[Param(*male_model, 80)].neutral, 1.0);
}

TEST(LadTest, ReproducesTheSpecTestVectors) {
  HEADFIT_REQUIRE_SHARED("lad/avatar_head.llm");
  const auto model = Load();
  const Vertices& b = model->llm().positions;
  const Eigen::Vector3d base_sum = b.colwise().sum().transpose();
  EXPECT_NEAR(base_sum.x(), 58.946918, kSpecTol);
  EXPECT_NEAR(base_sum.y(), 0.0, kSpecTol);
  EXPECT_NEAR(base_sum.z(), 1954.204791, kSpecTol);
  EXPECT_NEAR(b(0, 0), -0.069382, kSpecTol);
  EXPECT_NEAR(b(0, 2), 1.629469, kSpecTol);

  const Eigen::VectorXd neutral = model->NeutralAlpha();
  CheckCase(*model, neutral,
            {7,
             300,
             0.003522,
             {58.934097, 0, 1954.153310},
             {0.125697, 0, 1.728343},
             {0.080535, 0, 1.634588},
             {0.101771, 0.007573, 1.755760}},
            "A: defaults");
  EXPECT_NEAR(model->Evaluate(neutral)(0, 0), -0.069382, kSpecTol);

  // Cases B and C move Pop_Eye (664) to its slider ends. Its head-mesh
  // param, declared first, has the range [-1.3, 1.3]; the shared eyelash
  // copy declared later has [-2, 2]. Spec 5.2: the first declaration is the
  // slider (the copy only follows it, clamped to its own range); the spec's
  // corrected vectors (2026-12-21) agree, with no correction here.
  const Eigen::VectorXd zeros = Eigen::VectorXd::Zero(model->NumParams());
  EXPECT_EQ(model->Params()[Param(*model, 664)].min, -1.3);
  CheckCase(*model, zeros,
            {55,
             1106,
             0.057585,
             {47.499737, -5.091152, 1958.630434},
             {0.075003, -0.021246, 1.716047},
             {0.097192, 0, 1.653362},
             {0.063807, -0.004256, 1.752091}},
            "B: all zero");

  Eigen::VectorXd ones = Eigen::VectorXd::Ones(model->NumParams());
  ones[Param(*model, 80)] = 0.0;
  CheckCase(*model, ones,
            {59,
             1132,
             0.111537,
             {70.703414, 5.090141, 1951.037177},
             {0.205638, 0.021246, 1.738080},
             {0.053428, 0, 1.608892},
             {0.154383, 0.021582, 1.760135}},
            "C: all one, female");
  EXPECT_NEAR(model->Evaluate(ones)(0, 0), -0.086005, kSpecTol);

  Eigen::VectorXd nose = neutral;
  nose[Param(*model, 2)] = 1.0;
  CheckCase(*model, nose,
            {8,
             426,
             0.032715,
             {61.938162, 0, 1954.177110},
             {0.158412, 0, 1.728343},
             {0.080535, 0, 1.634588},
             {0.112901, 0.009793, 1.755760}},
            "D: nose size");

  Eigen::VectorXd male = neutral;
  male[Param(*model, 80)] = 1.0;
  male[Param(*model, 752)] = 0.0;
  CheckCase(*model, male,
            {8,
             578,
             0.016799,
             {59.465881, 0, 1953.806486},
             {0.131128, 0, 1.726959},
             {0.081925, 0, 1.630761},
             {0.110299, 0.007573, 1.755760}},
            "E: male");
  EXPECT_NEAR(model->Evaluate(male)(0, 0), -0.079207, kSpecTol);
}

// Section 6 map, written again here from the spec text (not the model's).
double SpecMap(double x, double lo, double hi, const LadDriven& d, double dlo, double dhi) {
  const double min1 = d.min1 ? *d.min1 : lo;
  const double max1 = d.max1 ? *d.max1 : hi;
  const double max2 = d.max2 ? *d.max2 : hi;
  const double min2 = d.min2 ? *d.min2 : hi;
  double r = dlo;
  if (x <= min1) {
    r = (min1 == max1 && min1 <= lo) ? dhi : dlo;
  } else if (x <= max1) {
    r = dlo + (x - min1) / (max1 - min1) * (dhi - dlo);
  } else if (x <= max2) {
    r = dhi;
  } else if (x <= min2) {
    r = dhi + (x - max2) / (min2 - max2) * (dlo - dhi);
  } else {
    r = max2 >= hi ? dhi : dlo;
  }
  return std::min(std::max(r, dlo), dhi);
}

TEST(LadTest, AgreesWithAnIndependentEvaluationAtRandomAlpha) {
  HEADFIT_REQUIRE_SHARED("lad/avatar_head.llm");
  const auto model = Load();
  const LadDefinition& def = model->definition();
  const LlmMesh llm = ReadLlm(testing::SharedDataDir() / "lad" / "avatar_head.llm");
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int trial = 0; trial < 4; ++trial) {
    Eigen::VectorXd alpha(model->NumParams());
    for (int k = 0; k < alpha.size(); ++k) alpha[k] = u(rng);
    // Slider weights by id.
    std::map<int, double> w;
    for (int k = 0; k < alpha.size(); ++k) {
      w[std::stoi(model->Params()[k].id)] = model->Params()[k].ToRaw(alpha[k]);
    }
    const bool male = w.at(80) > 0.5;
    Vertices t = llm.positions;
    for (const LadParam& p : def.params) {
      if (p.kind != LadParam::Kind::kMorph || p.mesh_type != "headMesh" || p.mesh_lod != 0) {
        continue;
      }
      double e = p.value_default;
      if (w.count(p.id)) {
        e = w.at(p.id);
      } else {
        for (const LadParam& d : def.params) {
          if (d.kind != LadParam::Kind::kDriver) continue;
          for (const LadDriven& link : d.driven) {
            if (link.id == p.id && w.count(d.id)) {
              e = SpecMap(w.at(d.id), d.value_min, d.value_max, link, p.value_min, p.value_max);
            }
          }
        }
      }
      if (!(p.sex == "both" || p.sex == (male ? "male" : "female"))) e = p.value_default;
      std::string name = p.name;
      const LlmMorph* morph = nullptr;
      for (const LlmMorph& m : llm.morphs) {
        if (m.name == name) morph = &m;
      }
      if (!morph && name.find("_Driven") != std::string::npos) {
        name = name.substr(0, name.find("_Driven"));
        for (const LlmMorph& m : llm.morphs) {
          if (m.name == name) morph = &m;
        }
      }
      ASSERT_NE(morph, nullptr) << p.name;
      for (size_t j = 0; j < morph->indices.size(); ++j) {
        t.row(morph->indices[j]) += e * morph->delta_position[j].transpose();
      }
    }
    const Vertices mine = model->Evaluate(alpha);
    EXPECT_LT((mine - t).cwiseAbs().maxCoeff(), 1e-12) << "trial " << trial;
  }
}

void CheckJacobian(const HeadModel& model, const Eigen::VectorXd& alpha, double tol) {
  const Eigen::SparseMatrix<double> j = model.Jacobian(alpha);
  ASSERT_EQ(j.rows(), 3 * model.NumVertices());
  ASSERT_EQ(j.cols(), model.NumParams());
  constexpr double kStep = 1e-7;
  const Vertices at = model.Evaluate(alpha);
  for (int k = 0; k < model.NumParams(); ++k) {
    Eigen::VectorXd plus = alpha;
    plus[k] = std::min(1.0, alpha[k] + kStep);
    const double h = plus[k] - alpha[k];
    const Vertices d = (model.Evaluate(plus) - at) / h;
    const Eigen::VectorXd column = Eigen::VectorXd(j.col(k));
    double err = 0;
    for (int i = 0; i < d.rows(); ++i) {
      for (int c = 0; c < 3; ++c) err = std::max(err, std::abs(d(i, c) - column[3 * i + c]));
    }
    EXPECT_LT(err, tol) << model.Params()[k].name;
  }
}

TEST(LadTest, JacobianMatchesFiniteDifferences) {
  HEADFIT_REQUIRE_SHARED("lad/avatar_head.llm");
  const auto model = Load();
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0.0, 0.999);
  Eigen::VectorXd alpha(model->NumParams());
  for (int k = 0; k < alpha.size(); ++k) alpha[k] = u(rng);
  CheckJacobian(*model, alpha, 1e-6);
  // At the split drivers' kink (0.5) the right-hand piece is used.
  Eigen::VectorXd kink = model->NeutralAlpha();
  CheckJacobian(*model, kink, 1e-6);
  ModelOptions scaled;
  scaled.lad_head_size_bone_scale = true;
  const auto bone = Load(scaled);
  EXPECT_TRUE(bone->Params()[Param(*bone, 682)].fitted);
  CheckJacobian(*bone, alpha, 1e-6);
}

TEST(LadTest, HeadSizeBoneScaleDrawsTheDefaultHeadAt925Percent) {
  HEADFIT_REQUIRE_SHARED("lad/avatar_head.llm");
  ModelOptions scaled;
  scaled.lad_head_size_bone_scale = true;
  const auto bone = Load(scaled);
  const auto plain = Load();
  const Eigen::VectorXd neutral = plain->NeutralAlpha();
  const Vertices a = plain->Evaluate(neutral);
  const Vertices b = bone->Evaluate(neutral);
  ASSERT_NEAR(plain->llm().weights[454], 2.0, 1e-6);  // the nose tip is fully mHead
  const Eigen::Vector3d expected = kLadHeadPivot + 0.925 * (a.row(454).transpose() - kLadHeadPivot);
  EXPECT_LT((b.row(454).transpose() - expected).norm(), 1e-9);
}

TEST(LadTest, LandmarkMapIsSymmetricAndAttached) {
  HEADFIT_REQUIRE_SHARED("lad/avatar_head.llm");
  const auto model = Load();
  const LandmarkMap& map = model->Landmarks();
  ASSERT_EQ(map.bindings.size(), 68u);
  const Vertices& b = model->llm().positions;
  constexpr double kMirrorTol = 1e-4;  // metres
  for (const auto& l : map.bindings) {
    const auto& m = map.bindings[static_cast<size_t>(IbugMirror(l.ibug_index) - 1)];
    ASSERT_EQ(m.ibug_index, IbugMirror(l.ibug_index));
    const Eigen::Vector3d p = map.Position(l, b, model->GetFaces());
    const Eigen::Vector3d q = map.Position(m, b, model->GetFaces());
    EXPECT_NEAR(p.x(), q.x(), kMirrorTol) << l.ibug_index;
    EXPECT_NEAR(p.y(), -q.y(), kMirrorTol) << l.ibug_index;
    EXPECT_NEAR(p.z(), q.z(), kMirrorTol) << l.ibug_index;
  }
  // The spec's nose tip and chin; the subject's right (iBUG 1, 37) at -y.
  EXPECT_EQ(map.bindings[30].vertex, 454);
  EXPECT_EQ(map.bindings[8].vertex, 62);
  EXPECT_LT(map.Position(map.bindings[0], b, model->GetFaces()).y(), -0.05);
  EXPECT_LT(map.Position(map.bindings[36], b, model->GetFaces()).y(), -0.02);
}

TEST(LadTest, ExportsAGenepoolArchetype) {
  HEADFIT_REQUIRE_SHARED("lad/avatar_lad.xml");
  const auto model = Load();
  Eigen::VectorXd alpha = model->NeutralAlpha();
  alpha[Param(*model, 2)] = 1.0;
  const std::string xml = LadArchetypeXml(*model, alpha, "fit & test");
  EXPECT_NE(xml.find("<linden_genepool version=\"1.0\">"), std::string::npos);
  EXPECT_NE(xml.find("<archetype name=\"fit &amp; test\">"), std::string::npos);
  EXPECT_NE(xml.find("<param id=\"2\" name=\"Nose_Big_Out\" value=\"2.5\"/>"), std::string::npos);
  EXPECT_NE(xml.find("<param id=\"759\" name=\"Low_Septum_Nose\" value=\"0.5\"/>"),
            std::string::npos);
  // Group-0 params that are not head sliders keep their defaults.
  EXPECT_NE(xml.find("<param id=\"683\" name=\"Neck Thickness\" value=\"-0.15\"/>"),
            std::string::npos);
}

TEST(LadTest, RejectsCorruptLlmFilesNamingTheOffset) {
  HEADFIT_REQUIRE_SHARED("lad/avatar_head.llm");
  const std::string bytes = ReadFileToString(testing::SharedDataDir() / "lad" / "avatar_head.llm");
  try {
    ParseLlm(bytes.substr(0, 30000), "cut.llm");
    FAIL() << "a truncated file must be rejected";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("cut.llm: at byte offset 27233"), std::string::npos)
        << e.what();
  }
  std::string bad = bytes;
  bad[0] = 'X';
  EXPECT_THROW(ParseLlm(bad, "magic.llm"), InputError);
  std::string bad_face = bytes;
  const int16_t huge = 5000;
  std::memcpy(&bad_face[54403], &huge, 2);
  try {
    ParseLlm(bad_face, "face.llm");
    FAIL() << "a face index out of range must be rejected";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("face.llm: at byte offset 54405"), std::string::npos)
        << e.what();
  }
  const LlmMesh ok = ParseLlm(bytes, "ok.llm");
  EXPECT_EQ(ok.morphs.size(), 95u);
  EXPECT_EQ(ok.remaps.size(), 175u);
}

}  // namespace
}  // namespace headfit

namespace headfit {
namespace {

// The eyeballs' centre and (mean) radius: the eye mesh is a front cap whose
// rim (x = 0 in the eye frame) lies on a circle about the joint, so the
// centre is where the local origin lands: vertices = c + S . local'.
struct PlacedEye {
  Eigen::Vector3d centre;
  double radius;
};
PlacedEye Place(const RenderPart& part) {
  // Least squares for c and a uniform s in vertices = c + s * local.
  const Eigen::Index n = part.vertices.rows();
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(3 * n, 4);
  Eigen::VectorXd b(3 * n);
  for (Eigen::Index i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) {
      a(3 * i + c, c) = 1.0;
      a(3 * i + c, 3) = part.local(i, c);
      b[3 * i + c] = part.vertices(i, c);
    }
  }
  const Eigen::Vector4d x = a.colPivHouseholderQr().solve(b);
  return {x.head<3>(), x[3] * part.local.rowwise().norm().maxCoeff()};
}

TEST(LadEyesTest, EyeMeshMatchesTheSpec) {
  HEADFIT_REQUIRE_SHARED("lad/avatar_eye.llm");
  const LlmMesh eye = ReadLlm(testing::SharedDataDir() / "lad" / "avatar_eye.llm");
  EXPECT_EQ(eye.positions.rows(), 145);
  EXPECT_EQ(eye.faces.rows(), 272);
  EXPECT_FALSE(eye.has_weights);
  ASSERT_EQ(eye.morphs.size(), 2u);
  EXPECT_EQ(eye.morphs[0].name, "Eyeball_Size");
  // Spec 3: cornea along +X, x in [0, 0.0199], radius about 0.0212.
  EXPECT_NEAR(eye.positions.col(0).maxCoeff(), 0.0199, 1e-4);
  EXPECT_GT(eye.positions.col(0).minCoeff(), -1e-3);
  EXPECT_NEAR(eye.positions.rowwise().norm().maxCoeff(), 0.0212, 2e-4);
  // Eyeball_Size is a uniform scale: delta ~ 1.075 x position.
  const LlmMorph& size = eye.morphs[0];
  for (size_t j = 0; j < size.indices.size(); ++j) {
    const Eigen::Vector3d p = eye.positions.row(size.indices[j]).transpose();
    EXPECT_LT((size.delta_position[j] - 1.075 * p).norm(), 0.03 * p.norm() + 1e-5) << j;
  }
}

TEST(LadEyesTest, EyeballsSitAtTheEyeJointsInTheFrameOfEvaluate) {
  HEADFIT_REQUIRE_SHARED("lad/avatar_eye.llm");
  const auto model = Load();
  ASSERT_TRUE(model->has_eyes());
  EXPECT_EQ(model->NumVertices(), 1132) << "the eyes are not part of T(alpha)";
  EXPECT_EQ(model->GetFaces().rows(), 1844);
  const Eigen::VectorXd neutral = model->NeutralAlpha();
  const int64_t evaluations = model->EvaluationCount();
  const std::vector<RenderPart> parts = model->RenderParts(neutral);
  EXPECT_EQ(model->EvaluationCount(), evaluations);
  ASSERT_EQ(parts.size(), 2u);
  EXPECT_EQ(parts[0].name, "eyeball_left");
  EXPECT_EQ(parts[1].name, "eyeball_right");
  // Neutral: Eye Spacing 0 -> EyeBone_Spread 1/3 -> +-3 mm along y; the
  // other eye-bone params are 0; Head Size 0.5 -> Eyeball_Size -0.075
  // (x ~0.919). Without the bone scale the mHead scale 0.925 is divided out
  // of the eye joint's own scale too, so only the morph shrinks the eye.
  const Eigen::Vector3d spread(0.0, 0.009 / 3.0, 0.0);
  const Eigen::Vector3d expected[2] = {kLadEyeLeftPivot + spread, kLadEyeRightPivot - spread};
  const double morph_scale = 1.0 + 1.076 * -0.075;
  for (int side = 0; side < 2; ++side) {
    SCOPED_TRACE(parts[side].name);
    EXPECT_EQ(parts[side].kind, "eyeball");
    EXPECT_EQ(parts[side].vertices.rows(), 145);
    EXPECT_EQ(parts[side].faces.rows(), 272);
    const PlacedEye eye = Place(parts[side]);
    EXPECT_LT((eye.centre - expected[side]).norm(), 2e-5) << eye.centre.transpose();
    EXPECT_NEAR(eye.radius, 0.0212 * morph_scale, 3e-4);
    // Cornea forward (+X), in front of the centre.
    EXPECT_NEAR(parts[side].vertices.col(0).maxCoeff() - eye.centre.x(), 0.0199 * morph_scale,
                3e-4);
  }
  // Inside the head: every eyeball lies within the head's bounding box.
  const Vertices head = model->Evaluate(neutral);
  const Eigen::RowVector3d lo = head.colwise().minCoeff(), hi = head.colwise().maxCoeff();
  for (const RenderPart& part : parts) {
    EXPECT_TRUE((part.vertices.colwise().minCoeff().array() > lo.array()).all());
    EXPECT_TRUE((part.vertices.colwise().maxCoeff().array() < hi.array()).all());
  }

  // Eye Spacing moves the eyes apart (EyeBone_Spread 1 at alpha 1: +-9 mm).
  Eigen::VectorXd wide = neutral;
  wide[Param(*model, 196)] = 1.0;
  const std::vector<RenderPart> apart = model->RenderParts(wide);
  EXPECT_NEAR(Place(apart[0]).centre.y(), kLadEyeLeftPivot.y() + 0.009, 2e-5);
  EXPECT_NEAR(Place(apart[1]).centre.y(), kLadEyeRightPivot.y() - 0.009, 2e-5);
  // Eye Size scales the eyeballs (bone scale 30689 and Big Eyeball 687).
  Eigen::VectorXd big = neutral;
  big[Param(*model, 690)] = 1.0;
  EXPECT_GT(Place(model->RenderParts(big)[0]).radius, 1.2 * Place(parts[0]).radius);

  // With the Head Size bone scale, the eyes move and shrink with the head:
  // centre P_head + 0.925 (centre - P_head), radius x 0.925.
  ModelOptions scaled;
  scaled.lad_head_size_bone_scale = true;
  const auto bone = Load(scaled);
  const std::vector<RenderPart> scaled_parts = bone->RenderParts(bone->NeutralAlpha());
  for (int side = 0; side < 2; ++side) {
    const PlacedEye eye = Place(scaled_parts[side]);
    const Eigen::Vector3d want = kLadHeadPivot + 0.925 * (expected[side] - kLadHeadPivot);
    EXPECT_LT((eye.centre - want).norm(), 2e-5);
    EXPECT_NEAR(eye.radius, 0.925 * 0.0212 * morph_scale, 3e-4);
  }
  EXPECT_THROW(model->RenderParts(Eigen::VectorXd::Zero(3)), InputError);
}

// A LAD folder in a temp dir: links to the shared files, and `eye` written
// as the eye file (nullopt: no eye file).
std::filesystem::path LadFolderWithEye(const std::string& name,
                                       const std::optional<std::string>& eye) {
  const std::filesystem::path dir = testing::MakeTempDir(name);
  const std::filesystem::path shared = testing::SharedDataDir() / "lad";
  for (const char* file : {"avatar_lad.xml", "avatar_head.llm"}) {
    std::filesystem::create_symlink(shared / file, dir / file);
  }
  if (eye) WriteFileAtomic(dir / "avatar_eye.llm", *eye);
  return dir / "avatar_lad.xml";
}

TEST(LadEyesTest, MissingEyeFileMeansNoEyesAndADamagedOneIsAnInputError) {
  HEADFIT_REQUIRE_SHARED("lad/avatar_eye.llm");
  const auto without = LadModel::Load(LadFolderWithEye("lad_no_eye", std::nullopt), {});
  EXPECT_FALSE(without->has_eyes());
  EXPECT_TRUE(without->RenderParts(without->NeutralAlpha()).empty());
  EXPECT_EQ(without->NumVertices(), 1132);

  const std::string bytes = ReadFileToString(testing::SharedDataDir() / "lad" / "avatar_eye.llm");
  const std::filesystem::path damaged =
      LadFolderWithEye("lad_bad_eye", bytes.substr(0, bytes.size() / 3));
  try {
    LadModel::Load(damaged, {});
    FAIL() << "a truncated eye file must not load";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("avatar_eye.llm"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace headfit
