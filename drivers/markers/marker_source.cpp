#include "drivers/markers/marker_source.hpp"

namespace toonstage::drivers {

const char* to_string(MarkerTrigger t) {
  switch (t) {
    case MarkerTrigger::kFreeRun: return "free-run";
    case MarkerTrigger::kExternal: return "external";
    case MarkerTrigger::kMaster: return "master";
  }
  return "unknown";
}

}  // namespace toonstage::drivers
