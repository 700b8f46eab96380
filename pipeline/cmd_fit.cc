#include "core/error.h"
#include "pipeline/commands.h"

namespace headfit {

int RunStandaloneFitCommand(const Args&) {
  throw NotImplementedError("this command is not implemented yet");
}

}  // namespace headfit
