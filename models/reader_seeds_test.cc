// The fuzz seeds of the model readers (fuzz/corpus/<reader>/), replayed in the
// unit tests so that every regression input found by fuzzing stays rejected
// cleanly even when nobody runs the fuzzers, and the hand-made valid seeds
// stay valid (they are the fuzzers' starting points).
#include <gtest/gtest.h>

#include <fstream>
#include <string>

#include "core/error.h"
#include "core/file_util.h"
#include "core/testing.h"
#include "models/lad_xml.h"
#include "models/llm_reader.h"
#include "models/morph_model.h"

namespace headfit {
namespace {

std::filesystem::path Seed(const std::string& relative) {
  return testing::SourceDir() / "fuzz" / "corpus" / relative;
}

// The InputError message of `load`, or "" if it did not throw one.
template <typename Load>
std::string ErrorOf(Load load) {
  try {
    load();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(ReaderSeedsTest, ValidLlmSeedsParseAsWritten) {
  const LlmMesh triangle = ReadLlm(Seed("llm/triangle.llm"));
  EXPECT_EQ(triangle.positions.rows(), 3);
  EXPECT_EQ(triangle.faces.rows(), 1);
  EXPECT_FALSE(triangle.has_weights);
  EXPECT_TRUE(triangle.morphs.empty());

  const LlmMesh full = ReadLlm(Seed("llm/full.llm"));
  EXPECT_EQ(full.positions.rows(), 5);
  EXPECT_EQ(full.faces.rows(), 2);
  ASSERT_EQ(full.weights.size(), 5);
  EXPECT_DOUBLE_EQ(full.weights[1], 1.5);
  EXPECT_EQ(full.joint_names, (std::vector<std::string>{"mHead", "mNeck"}));
  ASSERT_EQ(full.morphs.size(), 2u);
  EXPECT_EQ(full.morphs[0].name, "Big_Nose");
  EXPECT_EQ(full.morphs[0].indices, (std::vector<int>{1, 4}));
  EXPECT_NEAR(full.morphs[0].delta_position[1].x(), 0.01, 1e-7);
  ASSERT_EQ(full.remaps.size(), 1u);
  EXPECT_EQ(full.remaps[0], (std::array<int, 2>{4, 1}));

  const LlmMesh cut = ReadLlm(Seed("llm/no_end_marker.llm"));
  ASSERT_EQ(cut.morphs.size(), 1u);
  EXPECT_TRUE(cut.remaps.empty());
}

TEST(ReaderSeedsTest, LlmWithoutVerticesIsRejected) {
  EXPECT_NE(ErrorOf([] { ReadLlm(Seed("llm/regression-zero-vertices")); }).find("numVertices is 0"),
            std::string::npos);
}

TEST(ReaderSeedsTest, ValidLadXmlSeedsParse) {
  const LadDefinition def = ReadLadXml(Seed("lad_xml/head.xml"));
  ASSERT_EQ(def.params.size(), 5u);
  EXPECT_EQ(def.params[0].kind, LadParam::Kind::kSkeleton);
  ASSERT_EQ(def.params[0].bones.size(), 2u);
  const LadParam* nose = def.Find(2, "headMesh");
  ASSERT_NE(nose, nullptr);
  EXPECT_DOUBLE_EQ(nose->value_default, 2.5);  // 7 clamped into the range
  EXPECT_EQ(def.Find(193)->driven.size(), 2u);
  EXPECT_EQ(def.meshes.size(), 2u);
  EXPECT_EQ(ReadLadXml(Seed("lad_xml/minimal.xml")).params.size(), 1u);
}

TEST(ReaderSeedsTest, LadXmlIntegerOutOfIntRangeIsRejected) {
  const std::string error =
      ErrorOf([] { ReadLadXml(Seed("lad_xml/regression-int-attribute-overflow")); });
  EXPECT_NE(error.find("must be an integer in int range"), std::string::npos) << error;
  EXPECT_NE(error.find("regression-int-attribute-overflow:"), std::string::npos) << error;
}

TEST(ReaderSeedsTest, LadXmlRangeThatOverflowsIsRejected) {
  const std::string error =
      ErrorOf([] { ReadLadXml(Seed("lad_xml/regression-range-overflow.xml")); });
  EXPECT_NE(error.find("overflows"), std::string::npos) << error;
}

TEST(ReaderSeedsTest, TargetSeedsParse) {
  const SparseDelta basic = ReadTargetFile(Seed("target/basic.target"), 6762);
  EXPECT_EQ(basic.indices, (std::vector<int>{0, 17, 6761}));
  EXPECT_DOUBLE_EQ(basic.offsets[2].z(), 3.0);
  EXPECT_NE(ErrorOf([] { ReadTargetFile(Seed("target/basic.target"), 6761); }).find("out of range"),
            std::string::npos);
}

TEST(ReaderSeedsTest, ModelJsonRangeThatOverflowsIsRejected) {
  // The seed's folder as the fuzzer builds it: a tetrahedron and one target.
  const auto dir = testing::MakeTempDir("reader_seeds_model_json");
  std::ofstream(dir / "base.obj")
      << "v 0 0 0\nv 10 0 0\nv 0 10 0\nv 0 0 10\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
  std::filesystem::create_directories(dir / "targets");
  std::ofstream(dir / "targets" / "a.target") << "0 1 0 0\n";
  std::ofstream(dir / "targets" / "b.target") << "1 0 2 0\n";
  const Json good = ReadJsonFile(Seed("model_json/minimal.json"));
  EXPECT_EQ(MorphModel::Load(dir / "model.json", good)->NumParams(), 1);
  const Json bad = ReadJsonFile(Seed("model_json/regression-range-overflow.json"));
  const std::string error = ErrorOf([&] { MorphModel::Load(dir / "model.json", bad); });
  EXPECT_NE(error.find("max - min overflows"), std::string::npos) << error;
}

}  // namespace
}  // namespace headfit
