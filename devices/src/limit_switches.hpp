#pragma once
// The supervisor's reading of the legs' limit switches (normally closed: a switch
// reads active when it opens or its wire breaks), as pure functions: what refuses a
// move's start, what stops a running move, what a switch at rest means.
#include <array>
#include <optional>
#include <string>
#include <utility>

#include "hexapod/config/hexapod_config.hpp"
#include "hexapod/devices/device.hpp"
#include "hexapod/devices/drive.hpp"

namespace hexapod::dev::switches {

// `directions`, per leg: +1 the move lengthens it, -1 shortens it, 0 leaves it
// (plan::directions).
// Why a move whose legs go `directions` may not start from `legs`: a leg on a switch
// that it would drive further into. Moving away from an active switch is allowed.
std::optional<std::string> refusal(const LegReadings& legs, const std::array<int, 6>& directions);
// A switch hit during a move: one not active at the start, or one active then that the
// move drives further into (`active_at_start`: per leg, either switch was active).
std::optional<std::string> hit(const LegReadings& legs, const std::array<int, 6>& directions,
                               const std::array<bool, 6>& active_at_start);
// Per leg: either switch active.
std::array<bool, 6> active(const LegReadings& legs);
// A switch fault that stays until repaired: both switches of a leg active, or (legs at
// rest and positions known) one active far from its place, a broken wire.
std::optional<std::string> fault(const config::LegDrive& config, const LegReadings& legs, bool positions_known);
// At rest: a leg on a switch puts the device in ALARM; once every switch is clear an
// ALARM ends (ON, or STANDBY when the positions are not known). Nothing otherwise.
std::optional<std::pair<DevState, std::string>> alarm_at_rest(const LegReadings& legs, DevState state,
                                                              bool positions_known);

}  // namespace hexapod::dev::switches
