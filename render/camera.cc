#include "render/camera.h"

#include <Eigen/Geometry>
#include <cmath>

#include "core/error.h"

namespace headfit {

Eigen::Vector3d PinholeCamera::Center() const {
  const Eigen::Matrix3d rotation = camera_from_world.topLeftCorner<3, 3>();
  return -rotation.transpose() * camera_from_world.topRightCorner<3, 1>();
}

PinholeCamera PinholeCamera::Supersampled(int factor) const {
  PinholeCamera result = *this;
  result.width = width * factor;
  result.height = height * factor;
  result.fx = fx * factor;
  result.fy = fy * factor;
  // Pixel centres at integers: u' = s * (u + 0.5) - 0.5.
  result.cx = factor * (cx + 0.5) - 0.5;
  result.cy = factor * (cy + 0.5) - 0.5;
  return result;
}

nlohmann::json MatrixToJson(const Eigen::Matrix4d& matrix) {
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < 4; ++r) {
    rows.push_back({matrix(r, 0), matrix(r, 1), matrix(r, 2), matrix(r, 3)});
  }
  return rows;
}

namespace {

// 4 rows of 4 finite numbers; the messages name `source` and `key`.
Eigen::Matrix4d ReadMatrixRows(const nlohmann::json& json, const std::string& source,
                               const std::string& key) {
  Eigen::Matrix4d matrix;
  if (!json.is_array() || json.size() != 4) {
    throw InputError(source + ": " + key + " must be a list of 4 rows");
  }
  for (int r = 0; r < 4; ++r) {
    const auto& row = json[r];
    if (!row.is_array() || row.size() != 4) {
      throw InputError(source + ": " + key + " row " + std::to_string(r) + " must have 4 numbers");
    }
    for (int c = 0; c < 4; ++c) {
      if (!row[c].is_number()) {
        throw InputError(source + ": " + key + " has a non-number");
      }
      matrix(r, c) = row[c].get<double>();
    }
  }
  if (!matrix.allFinite()) throw InputError(source + ": " + key + " is not finite");
  return matrix;
}

}  // namespace

Eigen::Matrix4d MatrixFromJson(const nlohmann::json& json, const std::string& source) {
  const Eigen::Matrix4d matrix = ReadMatrixRows(json, source, "camera_from_world");
  const Eigen::Matrix3d rotation = matrix.topLeftCorner<3, 3>();
  if ((rotation * rotation.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-6 ||
      rotation.determinant() < 0.0) {
    throw InputError(source + ": camera_from_world is not a rigid transform");
  }
  return matrix;
}

namespace {

// `matrix` if it is a similarity: finite, last row 0 0 0 1, the upper 3x3 a
// positive scale times a rotation; the messages name `source` and `key`.
Eigen::Matrix4d CheckSimilarity(const Eigen::Matrix4d& matrix, const std::string& source,
                                const std::string& key) {
  if (!matrix.allFinite()) throw InputError(source + ": " + key + " is not finite");
  if ((matrix.row(3) - Eigen::RowVector4d(0.0, 0.0, 0.0, 1.0)).cwiseAbs().maxCoeff() > 1e-9) {
    throw InputError(source + ": " + key + " must have the last row 0 0 0 1");
  }
  // s*R has (s*R)(s*R)^T = s^2 I: s^2 is a third of the trace, and what is
  // left after dividing it out must be a rotation (the same tolerance as
  // MatrixFromJson's rigid check, relative to the scale).
  const Eigen::Matrix3d linear = matrix.topLeftCorner<3, 3>();
  const Eigen::Matrix3d gram = linear * linear.transpose();
  const double scale_squared = gram.trace() / 3.0;
  if (!(scale_squared > 0.0) ||
      (gram / scale_squared - Eigen::Matrix3d::Identity()).norm() > 1e-6 ||
      !(linear.determinant() > 0.0)) {
    throw InputError(source + ": " + key +
                     " is not a similarity transform (a positive scale "
                     "times a rotation, then a translation)");
  }
  return matrix;
}

}  // namespace

Eigen::Matrix4d SimilarityFromJson(const nlohmann::json& json, const std::string& source,
                                   const std::string& key) {
  return CheckSimilarity(ReadMatrixRows(json, source, key), source, key);
}

Eigen::Matrix4d SimilarityFromObject(const nlohmann::json& json, const std::string& source,
                                     const std::string& key) {
  if (!json.is_object()) throw InputError(source + ": " + key + " must be an object");
  if (json.contains("matrix")) return SimilarityFromJson(json["matrix"], source, key + ".matrix");
  const auto bad = [&](const std::string& what) {
    return InputError(source + ": " + key + "." + what);
  };
  if (!json.contains("scale") || !json["scale"].is_number()) throw bad("scale must be a number");
  const nlohmann::json& rotation = json.value("rotation", nlohmann::json());
  const nlohmann::json& translation = json.value("translation", nlohmann::json());
  if (!rotation.is_array() || rotation.size() != 3) throw bad("rotation must be 3 rows");
  if (!translation.is_array() || translation.size() != 3) {
    throw bad("translation must have 3 numbers");
  }
  const double scale = json["scale"].get<double>();
  Eigen::Matrix4d matrix = Eigen::Matrix4d::Identity();
  for (int r = 0; r < 3; ++r) {
    if (!rotation[r].is_array() || rotation[r].size() != 3) {
      throw bad("rotation must be 3 x 3 numbers");
    }
    for (int c = 0; c < 3; ++c) {
      if (!rotation[r][c].is_number()) throw bad("rotation must be 3 x 3 numbers");
      matrix(r, c) = scale * rotation[r][c].get<double>();
    }
    if (!translation[r].is_number()) throw bad("translation must have 3 numbers");
    matrix(r, 3) = translation[r].get<double>();
  }
  return CheckSimilarity(matrix, source, key);
}

nlohmann::json PinholeCamera::ToJson() const {
  return {{"width", width},
          {"height", height},
          {"fx", fx},
          {"fy", fy},
          {"cx", cx},
          {"cy", cy},
          {"camera_from_world", MatrixToJson(camera_from_world)}};
}

PinholeCamera PinholeCamera::FromJson(const nlohmann::json& json, const std::string& source) {
  if (!json.is_object()) throw InputError(source + ": a camera must be an object");
  PinholeCamera camera;
  auto number = [&](const char* key, double& out) {
    if (!json.contains(key)) return false;
    if (!json[key].is_number()) throw InputError(source + ": '" + key + "' must be a number");
    out = json[key].get<double>();
    return true;
  };
  double value = 0.0;
  if (number("width", value)) camera.width = static_cast<int>(value);
  if (number("height", value)) camera.height = static_cast<int>(value);
  number("fx", camera.fx);
  number("fy", camera.fy);
  number("cx", camera.cx);
  number("cy", camera.cy);
  if (!json.contains("camera_from_world")) {
    throw InputError(source + ": camera without 'camera_from_world'");
  }
  camera.camera_from_world = MatrixFromJson(json["camera_from_world"], source);
  if (!(camera.fx > 0.0) || !(camera.fy > 0.0)) {
    throw InputError(source + ": fx and fy must be > 0");
  }
  return camera;
}

Eigen::Matrix4d LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                       const Eigen::Vector3d& up) {
  const Eigen::Vector3d z = (target - eye).normalized();
  // Image y points down, so the camera's y axis is minus the up direction
  // made orthogonal to the viewing direction.
  const Eigen::Vector3d y = -(up - up.dot(z) * z).normalized();
  const Eigen::Vector3d x = y.cross(z);
  Eigen::Matrix4d camera_from_world = Eigen::Matrix4d::Identity();
  camera_from_world.block<1, 3>(0, 0) = x.transpose();
  camera_from_world.block<1, 3>(1, 0) = y.transpose();
  camera_from_world.block<1, 3>(2, 0) = z.transpose();
  Eigen::Matrix3d rotation = camera_from_world.topLeftCorner<3, 3>();
  camera_from_world.topRightCorner<3, 1>() = -rotation * eye;
  return camera_from_world;
}

}  // namespace headfit
