#include "hexapod/devices/drive.hpp"

namespace hexapod::dev {

const char* to_string(DriveStatus s) {
  switch (s) {
    case DriveStatus::ok: return "ok";
    case DriveStatus::not_connected: return "not connected";
    case DriveStatus::rejected: return "rejected";
    case DriveStatus::timeout: return "timeout";
    case DriveStatus::fault: return "fault";
    case DriveStatus::busy: return "busy";
  }
  return "unknown";
}

}  // namespace hexapod::dev
