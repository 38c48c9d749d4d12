#include "hexapod/devices/backlash_tracker.hpp"

#include <algorithm>
#include <cmath>

#include "hexapod/motion/move_plan.hpp"

namespace hexapod::dev {

bool BacklashTracker::known() const {
  for (int i = 0; i < 6; ++i)
    if (last_direction_[static_cast<std::size_t>(i)] == 0 && !std::isfinite(band_[i])) return false;
  return true;
}

void BacklashTracker::note_travel(const LegVector& travel) {
  // A motor travel shorter than the lash leaves the motor inside the band: only a
  // known place in the band can be moved on; an unknown one stays unknown until a
  // travel crosses the whole band.
  const LegVector& lash = legs_.backlash;
  const double tiny = 1.0 / legs_.motor_steps_per_mm;
  for (int i = 0; i < 6; ++i) {
    if (std::abs(travel[i]) <= tiny) continue;
    if (std::isnan(band_[i])) {
      if (std::abs(travel[i]) < lash[i]) continue;
      band_[i] = travel[i] > 0 ? lash[i] : 0.0;
    } else {
      band_[i] = std::clamp(band_[i] + travel[i], 0.0, lash[i]);
    }
    if (band_[i] >= lash[i])
      last_direction_[static_cast<std::size_t>(i)] = 1;
    else if (band_[i] <= 0)
      last_direction_[static_cast<std::size_t>(i)] = -1;
  }
}

void BacklashTracker::note_plan(const motion::MovePlan& plan) {
  LegVector travel;
  for (int i = 0; i < 6; ++i) {
    const auto& leg = plan.legs[static_cast<std::size_t>(i)];
    const double steps = static_cast<double>(leg.end_steps - leg.start_steps) / legs_.motor_steps_per_mm;
    const double lash = legs_.backlash[i];
    travel[i] =
        std::abs(steps) >= lash && leg.end_direction != 0 ? leg.end_direction * std::max(std::abs(steps), lash) : steps;
  }
  note_travel(travel);
}

LegVector BacklashTracker::correction(const LegVector& target, const LegVector& encoder) const {
  LegVector command = target;
  for (int i = 0; i < 6; ++i) {
    const double d = target[i] - encoder[i];
    if (std::abs(d) < 0.5 / legs_.encoder_counts_per_mm) continue;
    const double lash = legs_.backlash[i];
    // Where the motor sits in its lash is not known yet (a move shorter than the
    // lash since start-up): crossing all of it makes sure that the nut moves. It
    // may overshoot by up to the lash, which the next correction, with the lash
    // then known, takes back; without it the motor would only wander in the lash.
    if (std::isnan(band_[i]))
      command[i] += d > 0 ? lash : -lash;
    else
      command[i] += d > 0 ? lash - band_[i] : -band_[i];
  }
  return command;
}

}  // namespace hexapod::dev
