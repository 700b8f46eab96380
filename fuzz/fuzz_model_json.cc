// Fuzzes model.json of a headfit-model/1 folder (MorphModel::Load): any input
// either loads a model that evaluates, or throws InputError. The folder holds
// a fixed tiny base mesh, targets, landmarks and importance written at start
// (in $TMPDIR/headfit-fuzz-model-<uid>/).
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "core/error.h"
#include "core/file_util.h"
#include "models/morph_model.h"

namespace {

namespace fs = std::filesystem;

void Write(const fs::path& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

// The folder with the files the seeds name. One fixed folder per user,
// rewritten at start: libFuzzer ends with _Exit, so a per-run folder would
// never be removed.
const fs::path& ModelFolder() {
  static const fs::path folder = [] {
    const fs::path dir =
        fs::temp_directory_path() / ("headfit-fuzz-model-" + std::to_string(getuid()));
    fs::create_directories(dir / "targets");
    Write(dir / "base.obj",
          "v 0 0 0\nv 10 0 0\nv 0 10 0\nv 0 0 10\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n");
    Write(dir / "targets" / "a.target", "# moves two vertices\n0 1 0 0\n3 0 0.5 -0.5\n");
    Write(dir / "targets" / "b.target", "1 0 2 0\n");
    Write(dir / "landmarks.json", R"({"landmarks": [{"ibug": 1, "vertex": 0},)"
                                  R"( {"ibug": 9, "face": 2, "barycentric": [0.2, 0.3, 0.5]}]})");
    Write(dir / "importance.txt", "1\n0.5\n0\n2\n");
    return dir;
  }();
  return folder;
}

// Keeps the fuzzer inside its folder: no absolute paths or "../x" names.
bool NamesOnlyFilesInFolder(const headfit::Json& json) {
  if (json.is_string())
    return json.get<std::string>().find("..") == std::string::npos &&
           json.get<std::string>().find('/') != 0;
  if (json.is_structured()) {
    for (const headfit::Json& item : json) {
      if (!NamesOnlyFilesInFolder(item)) return false;
    }
  }
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const headfit::Json json = headfit::Json::parse(data, data + size, nullptr,
                                                  /*allow_exceptions=*/false);
  if (json.is_discarded() || !NamesOnlyFilesInFolder(json)) return 0;
  std::unique_ptr<headfit::MorphModel> model;
  try {
    model = headfit::MorphModel::Load(ModelFolder() / "model.json", json);
  } catch (const headfit::InputError&) {
    return 0;
  }
  // A loaded model must evaluate at its neutral point and at both ends
  // (finite but huge values may overflow there; that is not checked).
  for (const double a : {0.0, 1.0}) {
    const Eigen::VectorXd alpha = Eigen::VectorXd::Constant(model->NumParams(), a);
    if (model->Evaluate(alpha).rows() != model->NumVertices()) std::abort();
  }
  const Eigen::VectorXd neutral = model->NeutralAlpha();
  if (!neutral.allFinite() || (neutral.array() < 0.0).any() || (neutral.array() > 1.0).any()) {
    std::abort();
  }
  model->Evaluate(neutral);
  model->Jacobian(neutral);
  return 0;
}
