// Black-box protocol (also in models/README.md):
//
// model.json: {"type": "command", "name": ..., "command": [argv...],
//   "output": "mesh.obj", "params": [{"name", "min", "max", "neutral"}, ...],
//   optional "vertices", "faces" (expected counts), "units", "up", "forward",
//   "landmarks", "importance", "timeout_s"}.
// For each evaluation headfit makes a fresh, empty temporary folder, writes
// params.json = {"params": {name: raw value}, "alpha": {name: alpha}} there
// and runs the program with that folder as its working directory. In the
// arguments, "{params}" and "{output}" become the absolute paths of
// params.json and of the mesh to write (named by "output", default
// mesh.obj; any format ReadMesh reads), and "{model_dir}" the model folder;
// the same paths are in $HEADFIT_PARAMS and $HEADFIT_OUTPUT. argv[0] with a
// '/' is relative to the model folder; a bare name is searched in
// $HEADFIT_COMMAND_PATH, then beside the running executable, then in $PATH.
// The program must exit with status 0 within the timeout (it is killed,
// with its process group, otherwise) and write a mesh with the same vertex
// count and faces every time (the first run, at the neutral parameters,
// during loading, fixes them).
#include "models/command_model.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <set>
#include <sstream>
#include <thread>

#include "core/data_dir.h"
#include "core/error.h"
#include "core/interrupt.h"
#include "models/landmarks_io.h"
#include "models/morph_model.h"

namespace headfit {
namespace {

std::atomic<int> run_counter{0};

std::string Replace(std::string text, const std::string& from, const std::string& to) {
  for (size_t at = text.find(from); at != std::string::npos; at = text.find(from, at + to.size())) {
    text.replace(at, from.size(), to);
  }
  return text;
}

// Resolves argv[0] as documented above; returns it unchanged when only
// $PATH can tell (execvp searches it).
std::string ResolveProgram(const std::string& program, const std::filesystem::path& folder) {
  if (program.find('/') != std::string::npos) {
    const std::filesystem::path p(program);
    return (p.is_absolute() ? p : std::filesystem::absolute(folder / p)).string();
  }
  std::vector<std::filesystem::path> dirs;
  if (const char* extra = std::getenv("HEADFIT_COMMAND_PATH")) {
    std::stringstream list(extra);
    std::string dir;
    while (std::getline(list, dir, ':')) {
      if (!dir.empty()) dirs.emplace_back(dir);
    }
  }
  dirs.push_back(ExecutableDir());
  for (const auto& dir : dirs) {
    const std::filesystem::path candidate = dir / program;
    if (!dir.empty() && access(candidate.c_str(), X_OK) == 0) {
      return std::filesystem::absolute(candidate).string();  // the child changes folder
    }
  }
  return program;
}

std::string Tail(const std::filesystem::path& path, size_t max_chars) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return "";
  std::string text = ReadFileToString(path);
  if (text.size() > max_chars) text = "..." + text.substr(text.size() - max_chars);
  // One line: the message ends up in a one-line error on the console.
  for (char& c : text) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  while (!text.empty() && text.back() == ' ') text.pop_back();
  return text;
}

}  // namespace

std::unique_ptr<CommandModel> CommandModel::Load(const std::filesystem::path& model_json,
                                                 const Json& json, const ModelOptions& options) {
  const std::string where = model_json.string();
  auto model = std::make_unique<CommandModel>();
  model->source_ = model_json;
  model->folder_ = std::filesystem::absolute(model_json.parent_path());
  for (const char* key : {"name", "output", "units", "up", "forward", "landmarks", "importance"}) {
    if (json.contains(key) && !json[key].is_string()) {
      throw InputError(where + ": \"" + key + "\" must be a string");
    }
  }
  model->name_ = json.value("name", model->folder_.filename().string());
  model->timeout_s_ = options.command_timeout_s;
  if (json.contains("timeout_s")) {
    if (!json["timeout_s"].is_number() || !(json["timeout_s"].get<double>() > 0)) {
      throw InputError(where + ": \"timeout_s\" must be a positive number");
    }
    model->timeout_s_ = json["timeout_s"].get<double>();
  }
  if (!json.contains("command") || !json["command"].is_array() || json["command"].empty()) {
    throw InputError(where + ": \"command\" must be a non-empty array of strings");
  }
  for (const Json& arg : json["command"]) {
    if (!arg.is_string()) throw InputError(where + ": \"command\" entries must be strings");
    model->command_.push_back(arg.get<std::string>());
  }
  model->command_[0] = ResolveProgram(model->command_[0], model->folder_);
  model->output_name_ = json.value("output", std::string("mesh.obj"));
  if (model->output_name_.empty() || model->output_name_.find('/') != std::string::npos) {
    throw InputError(where + ": \"output\" must be a plain file name");
  }
  model->frame_.units = json.value("units", std::string("mm"));
  model->frame_.meters_per_unit = MetersPerUnit(model->frame_.units, where);
  model->frame_.up = ParseAxis(json.value("up", std::string("+y")), where + ": \"up\"");
  model->frame_.forward =
      ParseAxis(json.value("forward", std::string("+z")), where + ": \"forward\"");

  if (!json.contains("params") || !json["params"].is_array() || json["params"].empty()) {
    throw InputError(where + ": \"params\" must be a non-empty array");
  }
  std::set<std::string> names;
  for (const Json& p : json["params"]) {
    const std::string at = where + ": params[" + std::to_string(model->params_.size()) + "]";
    if (!p.is_object() || !p.contains("name") || !p["name"].is_string()) {
      throw InputError(at + ": needs a string \"name\"");
    }
    ParamInfo info;
    info.name = p["name"].get<std::string>();
    if (!names.insert(info.name).second) throw InputError(at + ": duplicate name " + info.name);
    for (const char* key : {"id", "label"}) {
      if (p.contains(key) && !p[key].is_string()) {
        throw InputError(at + ": \"" + key + "\" must be a string");
      }
    }
    info.id = p.value("id", info.name);
    info.label = p.value("label", info.name);
    for (const char* key : {"min", "max"}) {
      if (!p.contains(key) || !p[key].is_number()) {
        throw InputError(at + ": \"" + key + "\" must be a number");
      }
    }
    info.min = p["min"].get<double>();
    info.max = p["max"].get<double>();
    info.neutral =
        p.contains("neutral") && p["neutral"].is_number() ? p["neutral"].get<double>() : info.min;
    // The span too must be finite, or alpha = (v - min) / (max - min) is NaN.
    if (!(info.max > info.min) || !std::isfinite(info.max - info.min)) {
      throw InputError(at + ": needs finite min < max");
    }
    if (info.neutral < info.min || info.neutral > info.max) {
      throw InputError(at + ": neutral is outside [min, max]");
    }
    model->params_.push_back(info);
  }

  // The first run (at the neutral) fixes the vertex count and the faces.
  const Mesh first = model->Run(model->NeutralAlpha());
  model->num_vertices_ = first.num_vertices();
  model->faces_ = first.faces;
  if (json.contains("vertices") && json["vertices"] != model->num_vertices_) {
    throw InputError(where + ": \"vertices\" says " + json["vertices"].dump() +
                     " but the program wrote " + std::to_string(model->num_vertices_));
  }
  if (json.contains("faces") && json["faces"] != first.num_faces()) {
    throw InputError(where + ": \"faces\" says " + json["faces"].dump() +
                     " but the program wrote " + std::to_string(first.num_faces()));
  }
  if (json.contains("landmarks")) {
    model->landmarks_ = ReadLandmarkMap(model->folder_ / json["landmarks"].get<std::string>(),
                                        model->num_vertices_, first.num_faces());
  }
  if (json.contains("importance")) {
    model->importance_ = ReadImportance(model->folder_ / json["importance"].get<std::string>(),
                                        model->num_vertices_);
  }
  return model;
}

Mesh CommandModel::Run(const Eigen::VectorXd& alpha) const {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() /
      ("headfit-cmd-" + std::to_string(getpid()) + "-" + std::to_string(run_counter++));
  std::filesystem::remove_all(dir);
  RegisterTemporaryPath(dir);  // removed by the interrupt handler too
  std::filesystem::create_directories(dir);
  struct Cleanup {
    std::filesystem::path dir;
    ~Cleanup() {
      std::error_code ec;
      std::filesystem::remove_all(dir, ec);
      UnregisterTemporaryPath(dir);
    }
  } cleanup{dir};

  Json raw = Json::object();
  Json alphas = Json::object();
  for (size_t k = 0; k < params_.size(); ++k) {
    raw[params_[k].name] = params_[k].ToRaw(alpha[static_cast<Eigen::Index>(k)]);
    alphas[params_[k].name] = alpha[static_cast<Eigen::Index>(k)];
  }
  const std::filesystem::path params_path = dir / "params.json";
  const std::filesystem::path output_path = dir / output_name_;
  WriteJsonFile(params_path, Json{{"params", raw}, {"alpha", alphas}});

  std::vector<std::string> args;
  for (const std::string& arg : command_) {
    std::string a = Replace(arg, "{params}", params_path.string());
    a = Replace(a, "{output}", output_path.string());
    a = Replace(a, "{model_dir}", folder_.string());
    args.push_back(a);
  }
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  const std::string params_env = params_path.string();
  const std::string output_env = output_path.string();
  const std::string log_path = (dir / "program.log").string();
  // The environment is built before fork: between fork and exec a threaded
  // process may only make async-signal-safe calls.
  std::vector<std::string> env_strings = {"HEADFIT_PARAMS=" + params_env,
                                          "HEADFIT_OUTPUT=" + output_env};
  for (char** e = environ; *e; ++e) {
    const std::string entry(*e);
    if (entry.rfind("HEADFIT_PARAMS=", 0) != 0 && entry.rfind("HEADFIT_OUTPUT=", 0) != 0) {
      env_strings.push_back(entry);
    }
  }
  std::vector<char*> envp;
  for (std::string& e : env_strings) envp.push_back(e.data());
  envp.push_back(nullptr);

  const pid_t parent = getpid();
  InterruptBlocker blocker;  // until the child is registered
  const pid_t pid = fork();
  if (pid < 0) throw StageError("model " + name_ + ": fork failed");
  if (pid == 0) {
    // Child: own process group (so a timeout or an interrupt kills its
    // children too), killed if headfit dies, the temporary folder as working
    // directory, output to a log.
    PrepareChildProcess(parent);
    if (chdir(dir.c_str()) != 0) _exit(126);
    const int log = open(log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (log >= 0) {
      dup2(log, 1);
      dup2(log, 2);
      close(log);
    }
    execvpe(argv[0], argv.data(), envp.data());
    _exit(127);
  }
  const ScopedChildProcessGroup child_group(pid, &blocker);
  const auto start = std::chrono::steady_clock::now();
  int status = 0;
  while (true) {
    const pid_t done = waitpid(pid, &status, WNOHANG);
    if (done == pid) break;
    if (done < 0) throw StageError("model " + name_ + ": waitpid failed");
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (elapsed > timeout_s_) {
      kill(-pid, SIGKILL);
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
      char seconds[32];
      std::snprintf(seconds, sizeof(seconds), "%g", timeout_s_);
      throw StageError("model " + name_ + ": " + command_[0] + " did not finish within " + seconds +
                       " s and was killed (does it hang?); if it needs longer, " +
                       "raise \"timeout_s\" in " + source_.string() +
                       " or the option model.command_timeout_s");
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  WaitIfInterrupted();  // stopped by Ctrl-C / SIGTERM: not the program's fault
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::string why = WIFEXITED(status) ? "exit status " + std::to_string(WEXITSTATUS(status))
                                        : "signal " + std::to_string(WTERMSIG(status));
    if (WIFEXITED(status) && WEXITSTATUS(status) == 127) {
      why += " (program not found? check \"command\" in " + source_.string() + ")";
    }
    const std::string output = Tail(log_path, 400);
    throw StageError("model " + name_ + ": " + command_[0] + " failed with " + why +
                     (output.empty() ? std::string() : ": " + output));
  }
  if (!std::filesystem::exists(output_path)) {
    throw StageError("model " + name_ + ": " + command_[0] + " wrote no " + output_name_);
  }
  try {
    Mesh mesh = ReadMesh(output_path);
    ValidateMesh(mesh, output_path.string());
    return mesh;
  } catch (const InputError& e) {
    // The file is in a scratch folder that is about to go: name the program.
    throw StageError("model " + name_ + ": " + command_[0] + " wrote a bad mesh: " + e.what());
  }
}

Vertices CommandModel::DoEvaluate(const Eigen::VectorXd& alpha) const {
  Mesh mesh = Run(alpha);
  if (mesh.num_vertices() != num_vertices_) {
    throw StageError("model " + name_ + ": the program wrote " +
                     std::to_string(mesh.num_vertices()) + " vertices, the first run " +
                     std::to_string(num_vertices_) +
                     "; a black-box program must write the same vertices and faces for "
                     "every parameter set");
  }
  if (mesh.faces.rows() != faces_.rows() || mesh.faces != faces_) {
    throw StageError("model " + name_ +
                     ": the program's faces differ from the first run's; "
                     "a black-box program must write the same vertices and faces for every "
                     "parameter set");
  }
  return std::move(mesh.vertices);
}

}  // namespace headfit
