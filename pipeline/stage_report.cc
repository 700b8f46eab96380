#include "core/error.h"
#include "pipeline/stage.h"

namespace headfit {

void RunReportStage(StageContext& context) {
  throw NotImplementedError("stage '" + context.stage + "' is not implemented yet");
}

}  // namespace headfit
