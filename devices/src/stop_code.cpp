#include "hexapod/devices/stop_code.hpp"

namespace hexapod::dev {

StopCode stop_code_of(int controller_code) {
  switch (controller_code) {
    case 0: return StopCode::running;
    case 1: return StopCode::at_position;
    case 2: return StopCode::forward_limit;
    case 3: return StopCode::reverse_limit;
    case 4: return StopCode::stopped;
    case 7: return StopCode::aborted;
    case 8: return StopCode::off_on_error;
    case 9: return StopCode::find_edge_done;
    case 10: return StopCode::homing_done;
    case 30: return StopCode::running;      // PVT running
    case 31: return StopCode::at_position;  // PVT done at its end marker
    case 32: return StopCode::stopped;      // PVT ran out of segments before its end marker
    default: return StopCode::stopped;
  }
}

}  // namespace hexapod::dev
