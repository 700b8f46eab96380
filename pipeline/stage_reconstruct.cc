#include "core/error.h"
#include "pipeline/stage.h"

namespace headfit {

void RunReconstructStage(StageContext& context) {
  throw NotImplementedError("stage '" + context.stage + "' is not implemented yet");
}

}  // namespace headfit
