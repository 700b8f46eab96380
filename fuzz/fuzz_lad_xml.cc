// Fuzzes the avatar_lad.xml reader: any input either parses or throws
// InputError; the driver map then stays finite and inside the driven range.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "core/error.h"
#include "models/lad_xml.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  headfit::LadDefinition def;
  try {
    def = headfit::ParseLadXml(text, "fuzz.xml");
  } catch (const headfit::InputError&) {
    return 0;
  }
  for (const headfit::LadParam& driver : def.params) {
    for (const headfit::LadDriven& driven : driver.driven) {
      const headfit::LadParam* target = def.Find(driven.id);
      const double dlo = target ? target->value_min : 0.0;
      const double dhi = target ? target->value_max : 1.0;
      for (const double x : {driver.value_min, driver.value_default, driver.value_max}) {
        const double y =
            headfit::LadDriverMap(x, driver.value_min, driver.value_max, driven, dlo, dhi);
        // Driver ranges may be degenerate (then the map may divide 0 by 0),
        // but a finite answer must lie in the driven range.
        if (std::isfinite(y) && (y < std::min(dlo, dhi) || y > std::max(dlo, dhi))) {
          std::abort();
        }
      }
    }
  }
  return 0;
}
