#include "homing_sequence.hpp"

#include <fmt/format.h>

#include <algorithm>

#include "hexapod/kinematics/inverse.hpp"

namespace hexapod::dev {

namespace {
// Homing speeds as fractions of the leg speed limit: fast towards the switch,
// slow onto the index so that the edge is caught within one servo sample.
constexpr double kHomingApproachFraction = 1.0;
constexpr double kHomingIndexSpeed = 0.1;  // mm/s
// Above the index, the legs gather at this z before the synchronized move home.
constexpr double kHomingGatherFractionOfZMin = 0.95;
// Where the legs gather, above the index marks, before the synchronized move home.
kin::Pose homing_gather_pose(const config::HexapodConfig& config) {
  kin::Pose gather;
  gather.z = config.workspace.axes[2].min * kHomingGatherFractionOfZMin;
  return gather;
}
}  // namespace

const char* to_string(HomingStep s) {
  switch (s) {
    case HomingStep::none: return "none";
    case HomingStep::move_down: return "move_down";
    case HomingStep::to_reverse: return "to_reverse_limit";
    case HomingStep::find_index: return "find_index";
    case HomingStep::index_to_home: return "index_to_home";
    case HomingStep::move_home: return "move_home";
  }
  return "none";
}

HomingSequence::HomingSequence(const config::HexapodConfig& config, Drive& drive, BacklashTracker& backlash,
                               const kin::Vec3& pivot, double speed, double acceleration)
    : config_(config), drive_(drive), backlash_(backlash), pivot_(pivot), speed_(speed), acceleration_(acceleration) {}

DriveResult HomingSequence::begin() {
  drive_.set_positions_known(false);
  // Steps 1 and 2 as one motion: every leg shortens at the same speed, so the
  // platform goes down without tilting until the first leg reaches its switch;
  // the controller stops each leg at its own reverse limit.
  const LegVector speeds = LegVector::Constant(-speed_ * kHomingApproachFraction);
  backlash_.note_travel(speeds);
  return drive_.jog(speeds);
}

HomingNext HomingSequence::advance(const Estimate& e, bool home_plan_ended) {
  for (int i = 0; i < 6; ++i) {
    if (e.legs.forward_limit[static_cast<std::size_t>(i)])
      return fail(
          fmt::format("homing: leg {} forward limit switch active while moving down: broken wire or reversed "
                      "motor. Check leg {}",
                      i + 1, i + 1));
  }
  switch (step_) {
    case HomingStep::move_down:
    case HomingStep::to_reverse: return step_down(e);
    case HomingStep::find_index: return step_find_index(e);
    case HomingStep::index_to_home:
      if (e.legs.any_moving()) return {};
      if (!e.valid()) return fail("homing: forward kinematics failed after the index-to-home move");
      step_ = HomingStep::move_home;
      return {HomingNext::Kind::plan_home, {}};
    case HomingStep::move_home:
      if (!home_plan_ended || e.legs.any_moving()) return {};
      // Hand over to the ordinary settling so that home ends inside the static thresholds.
      step_ = HomingStep::none;
      return {HomingNext::Kind::settle, {}};
    case HomingStep::none: break;
  }
  return {};
}

HomingNext HomingSequence::step_down(const Estimate& e) {
  const LegReadings& legs = e.legs;
  if (step_ == HomingStep::move_down) {
    bool any_at_limit = false;
    for (bool at : legs.reverse_limit) any_at_limit = any_at_limit || at;
    if (any_at_limit) step_ = HomingStep::to_reverse;
  }
  if (legs.any_moving()) {
    // A leg that stopped without reaching its switch did not travel: stalled.
    for (std::size_t i = 0; i < 6; ++i)
      if (!legs.moving[i] && !legs.reverse_limit[i] && step_ == HomingStep::to_reverse &&
          legs.stop_code[i] != StopCode::running && legs.stop_code[i] != StopCode::reverse_limit)
        return fail(fmt::format("homing: leg {} stopped before its reverse limit switch", i + 1));
    return {};
  }
  for (std::size_t i = 0; i < 6; ++i)
    if (!legs.reverse_limit[i])
      return fail(
          fmt::format("homing: leg {} stopped without reaching its reverse limit switch (stop code {}): "
                      "stalled leg or broken switch. Check leg {}, then Init",
                      i + 1, static_cast<int>(legs.stop_code[i]), i + 1));
  step_ = HomingStep::find_index;
  std::array<bool, 6> all{};
  all.fill(true);
  const DriveResult r = drive_.find_index(all, kHomingIndexSpeed);
  if (!r.ok()) return fail("homing: find index refused: " + r.message);
  backlash_.note_travel(LegVector::Constant(kHomingIndexSpeed));
  return {};
}

HomingNext HomingSequence::step_find_index(const Estimate& e) {
  if (e.legs.any_moving()) return {};
  for (std::size_t i = 0; i < 6; ++i)
    if (e.legs.stop_code[i] != StopCode::find_edge_done && e.legs.stop_code[i] != StopCode::homing_done)
      return fail(fmt::format("homing: leg {} did not find its index mark (stop code {}): check its encoder", i + 1,
                              static_cast<int>(e.legs.stop_code[i])));
  // The index marks are calibrated positions: from here the legs are known. The
  // controller zeroed each encoder at its index (FI), so a leg now reads its
  // distance from the mark (the return may end a backlash short of it).
  DriveResult r = drive_.define_position(config_.legs.index_position + e.legs.encoder);
  if (r.ok()) r = drive_.set_positions_known(true);
  if (!r.ok()) return fail("homing: defining the index positions failed: " + r.message);
  step_ = HomingStep::index_to_home;
  const LegVector gather_legs = kin::leg_deltas(config_.geometry, homing_gather_pose(config_), pivot_);
  r = drive_.move_legs(gather_legs, speed_, acceleration_);
  if (!r.ok()) return fail("homing: index-to-home move refused: " + r.message);
  backlash_.note_travel(gather_legs - config_.legs.index_position);
  return {};
}

std::optional<std::string> HomingSequence::progress(const Estimate& e, std::optional<HomePlanClock> home_plan,
                                                    int corrections) {
  // A new step always shows; within a step, a few updates a second are what a person
  // reads (and what Status change events should carry), not one per estimate.
  constexpr double kProgressPeriod = 0.25;  // s of drive time
  // Moving down and reaching the switches is one motion, shown as one step.
  const HomingStep shown = step_ == HomingStep::to_reverse ? HomingStep::move_down : step_;
  const bool new_step = shown != reported_;
  if (new_step) step_start_legs_ = e.legs.encoder;
  if (!new_step && e.legs.time - last_progress_ < kProgressPeriod) return std::nullopt;
  reported_ = shown;
  last_progress_ = e.legs.time;
  return progress_text(e, home_plan, corrections);
}

std::string HomingSequence::progress_text(const Estimate& e, std::optional<HomePlanClock> home_plan,
                                          int corrections) const {
  const auto& legs = config_.legs;
  const LegVector travelled = (e.legs.encoder - step_start_legs_).cwiseAbs();
  // Upper bounds of what each later step takes: its longest leg travel at its speed.
  const LegVector switch_to_index = legs.index_position - legs.reverse_limit_switch;
  const kin::Pose gather = homing_gather_pose(config_);
  const LegVector gather_legs = kin::leg_deltas(config_.geometry, gather, pivot_);
  const double index_s = switch_to_index.cwiseAbs().maxCoeff() / kHomingIndexSpeed;
  const double gather_s = (gather_legs - legs.index_position).cwiseAbs().maxCoeff() / speed_;
  const double home_s =
      (kin::leg_deltas(config_.geometry, kin::Pose{}, pivot_) - gather_legs).cwiseAbs().maxCoeff() / speed_;
  auto legs_where = [&](auto&& done) {
    std::string list;
    int n = 0;
    for (int i = 0; i < 6; ++i)
      if (done(static_cast<std::size_t>(i))) {
        list += (list.empty() ? "" : " ") + std::to_string(i + 1);
        ++n;
      }
    return fmt::format("{} of 6{}", n, n ? " (legs " + list + ")" : "");
  };
  switch (step_) {
    case HomingStep::move_down:
    case HomingStep::to_reverse: {
      const LegVector span = legs.forward_limit_switch - legs.reverse_limit_switch;
      const double down_s = (span - travelled).cwiseMax(0.0).maxCoeff() / speed_;
      const auto at_switch = legs_where([&](std::size_t i) { return e.legs.reverse_limit[i] && !e.legs.moving[i]; });
      return fmt::format(
          "homing 1/4: legs down to their reverse limit switches: {} there, {:.3f} mm travelled; at "
          "most {:.0f} s left",
          at_switch, travelled.maxCoeff(), down_s + index_s + gather_s + home_s);
    }
    case HomingStep::find_index: {
      const LegVector left = (switch_to_index.cwiseAbs() - travelled).cwiseMax(0.0);
      const auto found = legs_where([&](std::size_t i) { return !e.legs.moving[i]; });
      return fmt::format("homing 2/4: legs up to their encoder index marks at {} mm/s: {} found; at most {:.0f} s left",
                         kHomingIndexSpeed, found, left.maxCoeff() / kHomingIndexSpeed + gather_s + home_s);
    }
    case HomingStep::index_to_home: {
      const LegVector left = ((gather_legs - legs.index_position).cwiseAbs() - travelled).cwiseMax(0.0);
      const auto there = legs_where([&](std::size_t i) { return !e.legs.moving[i]; });
      return fmt::format("homing 3/4: legs from the index marks to z = {:.1f} mm: {} there; about {:.0f} s left",
                         gather.z, there, left.maxCoeff() / speed_ + home_s);
    }
    case HomingStep::move_home: {
      const double total = home_plan ? home_plan->duration : home_s;
      const double t = home_plan ? std::clamp(home_plan->elapsed, 0.0, total) : 0.0;
      return fmt::format("homing 4/4: synchronized move to the home pose: {:.0f} %; about {:.0f} s left",
                         total > 0 ? 100 * t / total : 100.0, total - t);
    }
    case HomingStep::none: break;
  }
  return fmt::format("homing: settling at the home pose ({} corrections)", corrections);
}

}  // namespace hexapod::dev
