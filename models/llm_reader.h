// Reader for LAD's binary mesh format "Linden Binary Mesh 1.0" (.llm), per
// ../shared/docs/lad_format.md section 2. Only full (non-LOD) meshes.
#ifndef HEADFIT_MODELS_LLM_READER_H_
#define HEADFIT_MODELS_LLM_READER_H_

#include <Eigen/Core>
#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include "core/mesh.h"

namespace headfit {

struct LlmMorph {
  std::string name;
  std::vector<int> indices;
  std::vector<Eigen::Vector3d> delta_position;  // metres, mesh frame
};

struct LlmMesh {
  bool has_weights = false;
  Eigen::Vector3d header_position = Eigen::Vector3d::Zero();
  Eigen::Vector3d header_rotation_deg = Eigen::Vector3d::Zero();
  Eigen::Vector3d header_scale = Eigen::Vector3d::Ones();
  Vertices positions;  // N x 3 (float values widened)
  Vertices normals;
  Eigen::Matrix<double, Eigen::Dynamic, 2> uvs;
  Eigen::VectorXd weights;  // N (empty without weights)
  Faces faces;              // F x 3
  std::vector<std::string> joint_names;
  std::vector<LlmMorph> morphs;
  std::vector<std::array<int, 2>> remaps;  // (src duplicate, dst)
};

// Throws InputError naming the file and the byte offset on truncation, bad
// magic, out-of-range indices or non-finite values.
LlmMesh ReadLlm(const std::filesystem::path& path);
// Same, from bytes already in memory (`source` names them in errors).
LlmMesh ParseLlm(const std::string& bytes, const std::string& source);

}  // namespace headfit

#endif  // HEADFIT_MODELS_LLM_READER_H_
