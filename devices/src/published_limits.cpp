#include "published_limits.hpp"

#include "device_parts.hpp"

namespace hexapod::dev {

bool PublishedLimits::refresh(const DeviceParts& d) {
  if (d.status.moving() || !d.place.known()) return false;
  // Compared in place (each worker cycle at rest); copied only when it changed.
  if (d.place.pose().vector() == basis_.set_point && d.place.frames_epoch() == basis_.frames_epoch &&
      d.settings.user_limits.json() == basis_.user_limits)
    return false;
  basis_ = Basis{d.place.pose().vector(), d.place.frames_epoch(), d.settings.user_limits.json()};
  const Json reach = reach_intervals(d.reach());  // {} when the set point itself is not reachable
  std::array<Interval, 6> next{};
  for (int a = 0; a < 6; ++a) {
    const auto name = std::string(kin::kAxisNames[a]);
    if (!reach.contains(name)) continue;
    // The set value always lies inside: a client's read never fails because a limit moved.
    const double value = d.readout.axis(a, d.place.axes_of(d.place.pose()).vector()[a]);
    next[a] = std::make_pair(std::min(reach[name][0].get<double>(), value), std::max(reach[name][1].get<double>(), value));
  }
  if (next == intervals_) return false;
  intervals_ = next;
  return true;
}

void PublishedLimits::apply(std::vector<AttributeInfo>& infos) const {
  for (AttributeInfo& info : infos) {
    for (int a = 0; a < 6; ++a) {
      if (info.name != kin::kAxisNames[a]) continue;
      info.machine_min_value = info.min_value;
      info.machine_max_value = info.max_value;
      if (!intervals_[a]) continue;
      info.min_value = intervals_[a]->first;
      info.max_value = intervals_[a]->second;
    }
  }
}

}  // namespace hexapod::dev
