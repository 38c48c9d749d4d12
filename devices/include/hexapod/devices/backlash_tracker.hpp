#pragma once
// Where each leg's motor sits within the lash of its lead screw, followed from every
// motor travel the supervisor commands (plans, corrections, homing), and the static
// correction that crosses what is left of the lash before the nut moves. The planner
// takes the lash up from this state (motion::BacklashState). Called, as the supervisor
// is, with the device's mutex held.
#include <array>
#include <limits>

#include "hexapod/config/hexapod_config.hpp"

namespace hexapod::motion {
struct MovePlan;
}

namespace hexapod::dev {

using kin::LegVector;

class BacklashTracker {
 public:
  // `legs` (its lash and step size) must outlive the tracker.
  explicit BacklashTracker(const config::LegDrive& legs) : legs_(legs) {}

  // After a motor travel of `travel` (mm per leg, signed).
  void note_travel(const LegVector& travel);
  // After a planned move: its motor travel, take-up included, ends in its last direction.
  void note_plan(const motion::MovePlan& plan);

  // Whether every leg's place in its lash is known (a direction or a band position):
  // until then (after start-up) a plan cannot take the lash up before it moves.
  bool known() const;
  // +1 / -1 / 0 per leg: the side of the lash the motor last leant on (0: unknown).
  const std::array<int, 6>& last_direction() const { return last_direction_; }
  // mm per leg: the motor's place within its lash (0 .. backlash), NaN until known.
  const LegVector& band() const { return band_; }

  // The leg command of a static correction from `encoder` to `target` (mm): a leg
  // that must move (by half an encoder count or more) is sent on by what is left of its
  // lash in the direction it moves, or the nut would not move at all.
  LegVector correction(const LegVector& target, const LegVector& encoder) const;

 private:
  const config::LegDrive& legs_;
  std::array<int, 6> last_direction_{};
  LegVector band_ = LegVector::Constant(std::numeric_limits<double>::quiet_NaN());
};

}  // namespace hexapod::dev
