#include "core/error.h"
#include "pipeline/commands.h"

namespace headfit {

int RunSynthCommand(const Args&) {
  throw NotImplementedError("this command is not implemented yet");
}

}  // namespace headfit
