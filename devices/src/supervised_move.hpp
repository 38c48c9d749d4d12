#pragma once
// The move the supervisor runs now (MoveSupervisor::active_): what was asked, the plan
// that runs, how the closed loop has gone so far, and, for a homing, its sequence.
// Made by a start, dropped when the move ends; called with the device's mutex held.
#include <array>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "homing_sequence.hpp"
#include "plan_adapter.hpp"

namespace hexapod::dev {

struct SupervisedMove {
  plan::PlanPtr plan;
  kin::Pose target;
  kin::Vec3 pivot = kin::Vec3::Zero();
  double speed = 0;                                                // mm/s, leg limit
  double acceleration = 0;                                         // mm/s^2, leg limit
  double command_time = std::numeric_limits<double>::quiet_NaN();  // drive time when the move was commanded
  double start_time = std::numeric_limits<double>::quiet_NaN();    // drive time when the present plan started
  double settle_start = std::numeric_limits<double>::quiet_NaN();  // drive time when settling began
  // The plan time the drive last gave while a Stop or a retarget braked the plan: where
  // the braking ended, once the drive's sequence has ended with the legs and says no more.
  double braked_plan_time = std::numeric_limits<double>::quiet_NaN();
  int corrections = 0;
  int recoveries = 0;
  int retargets = 0;  // new targets given while it ran
  bool stop_is_abort = false;
  // The straight line the user asked for: every retry must start on it (within the
  // dynamic thresholds), or the platform is not where any plan expects it.
  kin::Pose line_from;
  bool line_known = false;
  std::string violation;   // the dynamic check that failed last, for the fault text
  int violating_leg = -1;  // 0-based, the leg with the largest error then
  std::array<bool, 6> switch_active_at_start{};
  // Largest deviations from the reference during the move, in units of the axis
  // resolution (as the thesis' table 4.1), and of the legs in mm.
  std::array<double, 6> max_dynamic_error{};
  double max_leg_error = 0;
  std::array<double, 6> final_error{};
  // A path planned by the caller (start_path): no re-planning; a curve is not checked
  // against a straight line.
  bool prepared = false;
  bool prepared_curve = false;
  std::vector<double> via_times;                  // s, plan time of each via point
  std::vector<std::array<double, 6>> via_errors;  // |estimate - reference| there, in axis resolutions
  std::size_t vias_passed = 0;
  // A homing: its sequence, present from Home to the end of the settling at home.
  std::optional<HomingSequence> homing;
};

}  // namespace hexapod::dev
