// The `headfit` subcommands. Each takes the arguments after the command name
// and returns the process exit code; errors are thrown (InputError,
// StageError, NotImplementedError) and turned into one line by main().
#ifndef HEADFIT_PIPELINE_COMMANDS_H_
#define HEADFIT_PIPELINE_COMMANDS_H_

#include <string>
#include <vector>

namespace headfit {

using Args = std::vector<std::string>;

int RunRunCommand(const Args& args);                              // headfit run PHOTOS -o WORK
int RunStageCommand(const std::string& stage, const Args& args);  // headfit STAGE WORK
int RunModelCommand(const Args& args);                            // headfit model info|eval ...
int RunSynthCommand(const Args& args);                            // headfit synth ...
int RunEvalCommand(const Args& args);                             // headfit eval WORK --truth T
int RunOptionsCommand(const Args& args);                          // headfit options [SECTION]
// `headfit fit WORK_DIR` is a stage; `headfit fit --model M --calibrated C -o
// OUT` is the standalone form. RunStageCommand("fit") hands the latter here.
int RunStandaloneFitCommand(const Args& args);

}  // namespace headfit

#endif  // HEADFIT_PIPELINE_COMMANDS_H_
