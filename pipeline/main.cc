// headfit: photos of a head -> the parameter vector of a parametric head model.
//
// The command line is a table of subcommands, as in COLMAP. Every error
// becomes one line on stderr and a non-zero exit code:
//   1 invalid input or failed stage, 2 bad usage, 3 not implemented yet.
#include <cstring>
#include <iostream>
#include <string>
#include <vector>

#include "core/error.h"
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
    {"reconstruct", "COLMAP cameras and points, 3D landmarks, metric scale",
     &RunReconstruct},
    {"calibrate", "deform the base model O into the calibrated model C", &RunCalibrate},
    {"fit", "find the parameters alpha that best explain C", &RunFit},
    {"report", "an HTML report with images of every stage", &RunReport},
    {"model", "inspect or evaluate a parametric head model (info, eval)",
     &headfit::RunModelCommand},
    {"synth", "render synthetic photos of a model with ground truth",
     &headfit::RunSynthCommand},
    {"eval", "compare a workspace with the ground truth of synthetic photos",
     &headfit::RunEvalCommand},
};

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

int main(int argc, char** argv) {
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
    try {
      return command.run(args);
    } catch (const headfit::NotImplementedError& e) {
      std::cerr << "headfit " << name << ": not implemented yet: " << e.what() << "\n";
      return 3;
    } catch (const headfit::InputError& e) {
      std::cerr << "headfit " << name << ": error: " << e.what() << "\n";
      return 1;
    } catch (const headfit::StageError& e) {
      std::cerr << "headfit " << name << ": failed: " << e.what() << "\n";
      return 1;
    } catch (const std::exception& e) {
      std::cerr << "headfit " << name << ": internal error: " << e.what() << "\n";
      return 1;
    }
  }
  std::cerr << "headfit: unknown command '" << name << "'\n\n";
  PrintUsage(std::cerr);
  return 2;
}
