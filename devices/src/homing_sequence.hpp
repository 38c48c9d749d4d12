#pragma once
// The homing sequence: the one place that knows where homing stands. Steps 1 and 2 (all
// legs down together to their reverse limit switches), 3 (each leg up to its encoder
// index, where its position becomes known), 4a (to a gathering pose above the marks)
// and 4b (a planned, synchronized move to the home pose); then the supervisor's ordinary
// settling takes the platform into the static thresholds. The sequence commands the
// drive and says what the supervisor does next; the supervisor plans the move home,
// fails the sequence and keeps the phase (Phase::homing while the sequence has
// control). Lives in the supervisor's active move; called with the device's mutex held.
#include <limits>
#include <optional>
#include <string>

#include "hexapod/config/hexapod_config.hpp"
#include "hexapod/devices/backlash_tracker.hpp"
#include "hexapod/devices/drive.hpp"
#include "hexapod/devices/estimator.hpp"

namespace hexapod::dev {

enum class HomingStep {
  none,           // not in control: settling at home, or stopped
  move_down,      // 1. synchronized move downwards
  to_reverse,     // 2. each leg to its reverse limit switch
  find_index,     // 3. each leg to its encoder index
  index_to_home,  // 4a. each leg by its index-to-home offset
  move_home,      // 4b. synchronized move to the home pose
};
const char* to_string(HomingStep step);

// The move home's plan as it runs (s), for the progress of step 4b.
struct HomePlanClock {
  double elapsed = 0;   // s, plan time now
  double duration = 0;  // s, the plan's
};

// What the supervisor does after a look at the sequence.
struct HomingNext {
  enum class Kind {
    wait,       // the step goes on
    fail,       // FAULT, `failure` says why
    plan_home,  // steps 1 to 4a are done: plan and start the move home from here
    settle,     // the move home ended: the ordinary settling takes over
  };
  Kind kind = Kind::wait;
  std::string failure;
};

class HomingSequence {
 public:
  // `config`, `drive` and `backlash` must outlive the sequence. `speed` (mm/s) and
  // `acceleration` (mm/s^2): the legs' limits for the sequence.
  HomingSequence(const config::HexapodConfig& config, Drive& drive, BacklashTracker& backlash, const kin::Vec3& pivot,
                 double speed, double acceleration);

  // Steps 1 and 2 begin: the positions are unknown from here; the drive's refusal, if any.
  DriveResult begin();
  // One look at a new estimate. `home_plan_ended`: the move home has run its plan's time.
  HomingNext advance(const Estimate& e, bool home_plan_ended);
  // The sequence gives up control (Stop, Abort, or the move home ended).
  void end() { step_ = HomingStep::none; }
  HomingStep step() const { return step_; }
  // The status text for a person: step, per-leg progress, time left. A new step shows
  // at once, then a few times a second at most (`e`'s drive time), nothing between.
  // `home_plan`: the move home's clock once it runs; `corrections`: the settling's.
  std::optional<std::string> progress(const Estimate& e, std::optional<HomePlanClock> home_plan, int corrections);

 private:
  HomingNext step_down(const Estimate& e);        // 1 and 2
  HomingNext step_find_index(const Estimate& e);  // 3
  HomingNext fail(std::string why) const { return {HomingNext::Kind::fail, std::move(why)}; }
  std::string progress_text(const Estimate& e, std::optional<HomePlanClock> home_plan, int corrections) const;

  const config::HexapodConfig& config_;
  Drive& drive_;
  BacklashTracker& backlash_;
  kin::Vec3 pivot_;
  double speed_;         // mm/s
  double acceleration_;  // mm/s^2
  HomingStep step_ = HomingStep::move_down;
  HomingStep reported_ = HomingStep::none;                           // the step the status text last named
  LegVector step_start_legs_ = LegVector::Zero();                    // mm, encoders when the reported step began
  double last_progress_ = -std::numeric_limits<double>::infinity();  // drive time (s)
};

}  // namespace hexapod::dev
