// The calibrate stage's placement file, WORK/calibrate/alignment.json
// ("headfit-alignment/1"): where C (model frame) lies in the photos' world.
// One value struct, one reader and one writer, so that calibrate, the report
// and the quality figures agree on it.
//
// In headfit_pipeline: only pipeline stages write and read it, and its
// reader checks the similarity with render/camera.h's checker (a library
// headfit_calibrate does not link).
#ifndef HEADFIT_PIPELINE_CALIBRATE_FILES_H_
#define HEADFIT_PIPELINE_CALIBRATE_FILES_H_

#include <Eigen/Core>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "calibration/rigid_alignment.h"
#include "core/file_format.h"

namespace headfit {

extern const FileFormat kAlignmentFormat;  // headfit-alignment/1

struct AlignmentFile {
  Similarity world_from_model;        // world = s * R * model + t
  std::string model_units;            // the model frame's units ("m", "dm", ...)
  std::string world_units;            // "mm" when the scale is metric, else "arbitrary"
  std::vector<std::string> warnings;  // calibrate's, for the report
  nlohmann::json diagnostics;         // calibrate's record (CalibrationResult::diagnostics)

  bool operator==(const AlignmentFile& other) const;
};

// InputError naming the file and field for a wrong tag, a newer version, a
// missing field or a world_from_model that is no similarity (or whose
// "matrix" disagrees with its scale, rotation and translation).
AlignmentFile ReadAlignmentFile(const std::filesystem::path& path);
void WriteAlignmentFile(const std::filesystem::path& path, const AlignmentFile& file);

}  // namespace headfit

#endif  // HEADFIT_PIPELINE_CALIBRATE_FILES_H_
