// headfit: photos of a head -> the parameter vector of a parametric head model.
//
// The command line is a table of subcommands, as in COLMAP. Every error
// becomes one line on stderr and a non-zero exit code:
//   1 invalid input or failed stage, 2 bad usage, 3 not implemented yet,
//   128 + signal when interrupted by SIGINT/SIGTERM (core/interrupt.h).
#include <cstring>
#if defined(__GLIBC__)
#include <malloc.h>
#endif
#include <exception>
#include <iostream>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/interrupt.h"
#include "pipeline/commands.h"

namespace {

using headfit::Args;

struct Command {
  const char* name;
  const char* summary;
  int (*run)(const Args&);
};

int RunIngest(const Args& a) { return headfit::RunStageCommand("ingest", a); }
int RunLandmarks(const Args& a) { return headfit::RunStageCommand("landmarks", a); }
int RunReconstruct(const Args& a) { return headfit::RunStageCommand("reconstruct", a); }
int RunCalibrate(const Args& a) { return headfit::RunStageCommand("calibrate", a); }
int RunFit(const Args& a) { return headfit::RunStageCommand("fit", a); }
int RunReport(const Args& a) { return headfit::RunStageCommand("report", a); }

const Command kCommands[] = {
    {"run", "photos -> parameters: every stage in order, skipping up-to-date ones",
     &headfit::RunRunCommand},
    {"ingest", "read and check the photos, EXIF focal lengths", &RunIngest},
    {"landmarks", "68 facial landmarks per photo", &RunLandmarks},
    {"reconstruct", "COLMAP cameras and points, 3D landmarks, metric scale", &RunReconstruct},
    {"calibrate", "deform the base model O into the calibrated model C", &RunCalibrate},
    {"fit", "find the parameters alpha that best explain C", &RunFit},
    {"report", "an HTML report with images of every stage", &RunReport},
    {"model",
     "inspect, evaluate or bind landmarks to a parametric head model (info, eval, landmarks)",
     &headfit::RunModelCommand},
    {"synth", "render synthetic photos of a model with ground truth", &headfit::RunSynthCommand},
    {"eval", "compare a workspace with the ground truth of synthetic photos",
     &headfit::RunEvalCommand},
    {"options", "every option with its default, valid values and meaning (--yaml: the defaults)",
     &headfit::RunOptionsCommand},
};

// Error messages are one line on stderr, even when a tool's output or a
// nested error brought line breaks into them.
std::string OneLine(const std::string& message) {
  std::string line, piece;
  const auto flush = [&]() {
    const size_t begin = piece.find_first_not_of(" \t");
    if (begin != std::string::npos) {
      if (!line.empty()) line += line.back() == ':' ? " " : "; ";
      line += piece.substr(begin);
    }
    piece.clear();
  };
  for (char c : message) {
    if (c == '\n' || c == '\r') {
      flush();
    } else {
      piece += c;
    }
  }
  flush();
  return line;
}

// How an error is reported: "headfit COMMAND: <label>: <message>" and the
// exit code. The first kind the exception is of wins; anything else is an
// internal error.
struct ErrorKind {
  bool (*matches)(const std::exception&);
  const char* label;
  int exit_code;
};

template <typename Error>
bool IsA(const std::exception& e) {
  return dynamic_cast<const Error*>(&e) != nullptr;
}

const ErrorKind kErrorKinds[] = {
    {&IsA<headfit::NotImplementedError>, "not implemented yet", 3},
    {&IsA<headfit::InputError>, "error", 1},
    {&IsA<headfit::StageError>, "failed", 1},
};
const ErrorKind kInternalError = {nullptr, "internal error", 1};

int RunCommand(const Command& command, const Args& args) {
  try {
    const int code = command.run(args);
    headfit::WaitIfInterrupted();
    return code;
  } catch (const std::exception& e) {
    headfit::WaitIfInterrupted();
    const ErrorKind* kind = &kInternalError;
    for (const ErrorKind& candidate : kErrorKinds) {
      if (candidate.matches(e)) {
        kind = &candidate;
        break;
      }
    }
    std::cerr << "headfit " << command.name << ": " << kind->label << ": " << OneLine(e.what())
              << "\n";
    return kind->exit_code;
  }
}

void PrintUsage(std::ostream& out) {
  out << "headfit " << HEADFIT_VERSION
      << " - fit a parametric head model to photos of a head\n\n"
         "Usage: headfit COMMAND [ARGS...]   (headfit COMMAND --help for details)\n\n"
         "Commands:\n";
  for (const Command& command : kCommands) {
    out << "  " << command.name << std::string(13 - std::strlen(command.name), ' ')
        << command.summary << "\n";
  }
}

}  // namespace

// The stages allocate and free many large buffers (photos, masks, z-buffers,
// PNG rows). glibc serves every block above its mmap threshold (128 KiB until
// a mapped block is freed) with a fresh mmap whose pages fault in zeroed, and
// trims freed heap above 128 KiB: a one-stage process never warms up, and the
// kernel's page faults were a fifth of `headfit report`. Blocks up to 32 MiB
// from the heap, kept up to 256 MiB free: report 1.11 -> 0.76 s, ingest
// 0.45 -> 0.31 s, peak RSS +2 MiB (bench/e2e.sh, stage by stage).
namespace {
void TuneAllocator() {
#if defined(__GLIBC__)
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
#endif
}
}  // namespace

int main(int argc, char** argv) {
  TuneAllocator();
  if (argc < 2) {
    PrintUsage(std::cerr);
    return 2;
  }
  const std::string name = argv[1];
  if (name == "-h" || name == "--help" || name == "help") {
    PrintUsage(std::cout);
    return 0;
  }
  if (name == "--version" || name == "version") {
    std::cout << "headfit " << HEADFIT_VERSION << "\n";
    return 0;
  }
  const Args args(argv + 2, argv + argc);
  for (const Command& command : kCommands) {
    if (name != command.name) continue;
    // Ctrl-C / SIGTERM: stop children, remove temporary files, one line.
    headfit::InstallInterruptHandlers("headfit " + name);
    return RunCommand(command, args);
  }
  std::cerr << "headfit: unknown command '" << name << "'\n\n";
  PrintUsage(std::cerr);
  return 2;
}
