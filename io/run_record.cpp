#include "io/run_record.hpp"

namespace gg {

const char *runEndName(RunEnd e) {
  switch (e) {
    case RunEnd::Completed: return "completed";
    case RunEnd::StoppedOnCap: return "stopped on the sweep cap";
    case RunEnd::StoppedOnPressureFailure: return "stopped on a pressure-solve failure";
    case RunEnd::StopRequested: return "stopped on request";
    case RunEnd::StoppedOnNonFinite: return "stopped on a non-finite state";
  }
  return "?";
}

}  // namespace gg
