#pragma once
// The one reading of a controller's stop code (SC, the data record's stop code byte)
// as a dev::StopCode, for both drives: galil-dmc.md and docs/galil.md give the codes
// (AB 7, PVT 30 running, 31 done at its end marker, 32 buffer ran empty).
#include "hexapod/devices/drive.hpp"

namespace hexapod::dev {

// Codes the documents do not list read as `stopped`: the axis is not running, and
// why is not known.
StopCode stop_code_of(int controller_code);

}  // namespace hexapod::dev
