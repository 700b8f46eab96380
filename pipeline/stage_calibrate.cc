#include "core/error.h"
#include "pipeline/stage.h"

namespace headfit {

void RunCalibrateStage(StageContext& context) {
  throw NotImplementedError("stage '" + context.stage + "' is not implemented yet");
}

}  // namespace headfit
