#include "limit_switches.hpp"

#include <fmt/format.h>

namespace hexapod::dev::switches {

namespace {
// A leg resting this far inside its stroke with an active switch has a broken wire.
constexpr double kSwitchWireMargin = 0.5;  // mm
}  // namespace

std::optional<std::string> refusal(const LegReadings& legs, const std::array<int, 6>& directions) {
  for (std::size_t i = 0; i < 6; ++i) {
    if (legs.reverse_limit[i] && directions[i] < 0)
      return fmt::format(
          "leg {} is on its reverse limit switch: this move would drive it further down; only moves "
          "that lengthen leg {} are allowed",
          i + 1, i + 1);
    if (legs.forward_limit[i] && directions[i] > 0)
      return fmt::format(
          "leg {} is on its forward limit switch: this move would drive it further up; only moves "
          "that shorten leg {} are allowed",
          i + 1, i + 1);
  }
  return std::nullopt;
}

std::optional<std::string> hit(const LegReadings& legs, const std::array<int, 6>& directions,
                               const std::array<bool, 6>& active_at_start) {
  for (std::size_t i = 0; i < 6; ++i) {
    const bool at_start = active_at_start[i];
    if (legs.reverse_limit[i] && (!at_start || directions[i] < 0))
      return fmt::format("leg {} reverse limit switch hit: all legs stopped; moves that lengthen leg {} are allowed",
                         i + 1, i + 1);
    if (legs.forward_limit[i] && (!at_start || directions[i] > 0))
      return fmt::format("leg {} forward limit switch hit: all legs stopped; moves that shorten leg {} are allowed",
                         i + 1, i + 1);
  }
  return std::nullopt;
}

std::array<bool, 6> active(const LegReadings& legs) {
  std::array<bool, 6> on_switch{};
  for (std::size_t i = 0; i < 6; ++i) on_switch[i] = legs.reverse_limit[i] || legs.forward_limit[i];
  return on_switch;
}

std::optional<std::string> fault(const config::LegDrive& config, const LegReadings& legs, bool positions_known) {
  for (int i = 0; i < 6; ++i) {
    const auto k = static_cast<std::size_t>(i);
    if (legs.reverse_limit[k] && legs.forward_limit[k])
      return fmt::format(
          "leg {}: both limit switches read active at once: a broken wire or connector (switches are "
          "normally closed). Check the cabling of leg {}",
          i + 1, i + 1);
    if (!positions_known || legs.any_moving()) continue;
    const double pos = legs.encoder[i];
    if (legs.reverse_limit[k] && pos > config.reverse_limit_switch[i] + kSwitchWireMargin)
      return fmt::format(
          "leg {}: reverse limit switch reads active at {:.4f} mm, {:.3f} mm away from the switch: "
          "broken wire (normally closed). Check the cabling of leg {}",
          i + 1, pos, pos - config.reverse_limit_switch[i], i + 1);
    if (legs.forward_limit[k] && pos < config.forward_limit_switch[i] - kSwitchWireMargin)
      return fmt::format(
          "leg {}: forward limit switch reads active at {:.4f} mm, {:.3f} mm away from the switch: "
          "broken wire (normally closed). Check the cabling of leg {}",
          i + 1, pos, config.forward_limit_switch[i] - pos, i + 1);
  }
  return std::nullopt;
}

std::optional<std::pair<DevState, std::string>> alarm_at_rest(const LegReadings& legs, DevState state,
                                                              bool positions_known) {
  const std::array<bool, 6> on_switch = active(legs);
  bool any_switch = false;
  for (bool a : on_switch) any_switch = any_switch || a;
  if (any_switch && state != DevState::ALARM) {
    for (std::size_t i = 0; i < 6; ++i) {
      if (on_switch[i])
        return std::make_pair(DevState::ALARM, fmt::format("leg {} is on its {} limit switch: move away from it", i + 1,
                                                           legs.reverse_limit[i] ? "reverse" : "forward"));
    }
  }
  if (!any_switch && state == DevState::ALARM)
    return std::make_pair(positions_known ? DevState::ON : DevState::STANDBY,
                          std::string("limit switches clear: ready"));
  return std::nullopt;
}

}  // namespace hexapod::dev::switches
