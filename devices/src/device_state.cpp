#include "device_state.hpp"

#include <spdlog/spdlog.h>

namespace hexapod::dev {

void DeviceState::set(DevState s, std::string text) {
  if (s != state_ || text != status_) spdlog::info("{}: {} - {}", name_, to_string(s), text);
  state_ = s;
  status_ = std::move(text);
  if (s == DevState::MOVING && on_moving_) on_moving_();  // supervised from the next supervision period on
}

void DeviceState::raise_fault(const std::string& cause, bool link) {
  history_.push_back({wall_clock_now(), cause, link});
  while (history_.size() > kFaultHistory) history_.pop_front();
  if (!link) needs_init_ = true;
  if (state_ == DevState::FAULT) {
    spdlog::error("{}: further fault while in FAULT ({}): {}", name_, first_fault_, cause);
    return;
  }
  first_fault_ = cause;
  set(DevState::FAULT, cause);
}

void DeviceState::leave_fault() {
  needs_init_ = false;
  first_fault_.clear();
}

Json DeviceState::faults_json() const {
  Json out = Json::array();
  for (const auto& f : history_)
    out.push_back({{"time", f.time}, {"cause", f.cause}, {"kind", f.link ? "link" : "hexapod"}});
  return out;
}

// The table: per gate, the states it refuses and why. A state not named is allowed.
std::optional<Error> DeviceState::refusal(Gate gate, const std::string& what) const {
  auto no = [](std::string why) { return Error{reason::kNotAllowed, std::move(why)}; };
  const std::string fault = "device is in FAULT: " + status_ + ". Fix the cause, then send Init";
  switch (gate) {
    case Gate::configure:
      if (moving()) return no(what + " cannot change during a move: Stop or wait for it");
      return std::nullopt;
    case Gate::at_rest:
      if (moving()) return no("a move is in progress: Stop it first");
      if (state_ == DevState::INIT) return no("device is initialising: wait until it is ON");
      return std::nullopt;
    case Gate::motors_on:
      if (moving()) return no("already on and moving");
      if (in_fault()) return no("device is in FAULT: " + status_ + ". Send Init");
      if (state_ == DevState::INIT) return no("device is initialising: wait until it is ON");
      return std::nullopt;
    case Gate::motion:
      switch (state_) {
        case DevState::MOVING: return no("a move is in progress (" + status_ + "): Stop, Abort or wait for it");
        case DevState::FAULT: return no(fault);
        case DevState::OFF: return no("motors are off: send On first");
        case DevState::INIT: return no("device is initialising: wait until it is ON");
        default: return std::nullopt;
      }
    case Gate::place:
      if (in_fault()) return no(fault);
      if (state_ == DevState::INIT) return no("device is initialising: wait until it is ON");
      return std::nullopt;
  }
  return std::nullopt;
}

}  // namespace hexapod::dev
