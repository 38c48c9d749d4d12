#include "hexapod/sim/plant.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "hexapod/kinematics/inverse.hpp"

namespace hexapod::sim {

PlantStart PlantStart::from_pose(const config::HexapodConfig& config, const kin::Pose& pose, bool homed) {
  PlantStart start;
  start.leg_deltas = kin::leg_deltas(config.geometry, pose, config.pivot);
  start.homed = homed;
  return start;
}

Plant::Plant(const config::HexapodConfig& config, PlantOptions options, PlantStart start)
    : config_(config), options_(std::move(options)), random_(options_.seed) {
  for (int i = 0; i < kLegs; ++i) {
    LegState& leg = legs_[static_cast<std::size_t>(i)];
    const double backlash = config_.legs.backlash[i];
    const int side = start.backlash_side[static_cast<std::size_t>(i)] >= 0 ? 1 : -1;
    leg.nut = start.leg_deltas[i];
    leg.rotor_steps = static_cast<std::int64_t>(
        std::llround((leg.nut + side * backlash / 2.0) * steps_per_mm()));
    leg.delta = leg.nut + screw_error(i, leg.nut);
    leg.length = config_.geometry.length_at_zero[i] + leg.delta;
    // An incremental encoder reads 0 at power-up wherever the leg is.
    encoder_offset_[static_cast<std::size_t>(i)] = start.homed ? 0 : quantise(leg.delta);
    leg.encoder_counts = quantise(leg.delta) - encoder_offset_[static_cast<std::size_t>(i)];
    refresh_sensors(i);
  }
  pose_seed_ = kin::Pose{};
}

double Plant::screw_error(int i, double nut) const {
  const double amplitude = options_.screw_error_amplitude[i];
  if (amplitude == 0.0) return 0.0;
  const double period = options_.screw_error_period[i];
  return amplitude * std::sin(2.0 * std::numbers::pi * nut / period);
}

std::int64_t Plant::quantise(double delta) const {
  return static_cast<std::int64_t>(std::floor(delta * counts_per_mm() + 0.5));
}

void Plant::refresh_sensors(int i) {
  LegState& leg = legs_[static_cast<std::size_t>(i)];
  const LegFaults& fault = faults_[static_cast<std::size_t>(i)];
  // Normally closed: the switch opens once the leg is beyond it; a broken wire is
  // indistinguishable from an open switch.
  leg.reverse_switch_open =
      fault.reverse_switch_wire_broken || leg.delta <= config_.legs.reverse_limit_switch[i];
  leg.forward_switch_open =
      fault.forward_switch_wire_broken || leg.delta >= config_.legs.forward_limit_switch[i];
  leg.home_input_active = options_.has_home_switch && leg.delta < options_.home_switch[i];
}

void Plant::move_leg(int i, std::int64_t commanded, double dt) {
  const auto k = static_cast<std::size_t>(i);
  LegState& leg = legs_[k];
  LegFaults& fault = faults_[k];
  leg.commanded_steps_total += commanded;

  // Pull-out: a rotor cannot follow steps faster than its top speed, nor a step
  // rate that changes faster than its torque allows; the excess is lost.
  const double max_steps = config_.legs.max_speed * steps_per_mm() * options_.pull_out_speed_factor * dt + 1.0;
  const double max_change = config_.legs.max_acceleration * steps_per_mm() *
                                options_.pull_out_acceleration_factor * dt * dt +
                            options_.start_stop_rate * dt + 2.0;
  // Steps are only ever lost, never gained: a speed-up beyond the limits loses the
  // excess, a hard stop is followed (the rotor is light against the screw).
  const std::int64_t previous = previous_command_[k];
  previous_command_[k] = commanded;
  const std::int64_t commanded_size = commanded < 0 ? -commanded : commanded;
  const bool same_direction = (previous > 0 && commanded > 0) || (previous < 0 && commanded < 0);
  const std::int64_t previous_size = same_direction ? (previous < 0 ? -previous : previous) : 0;
  std::int64_t size = std::min(commanded_size, previous_size + static_cast<std::int64_t>(std::floor(max_change)));
  size = std::min(size, static_cast<std::int64_t>(std::floor(max_steps)));
  std::int64_t actual = commanded < 0 ? -size : size;

  if (fault.stalled) actual = 0;
  std::int64_t magnitude = actual < 0 ? -actual : actual;
  if (fault.missed_steps_pending > 0 && magnitude > 0) {
    const std::int64_t lost = std::min(magnitude, fault.missed_steps_pending);
    fault.missed_steps_pending -= lost;
    magnitude -= lost;
  }
  if (fault.slip_probability > 0.0 && magnitude > 0) {
    std::binomial_distribution<std::int64_t> slips(magnitude, std::clamp(fault.slip_probability, 0.0, 1.0));
    magnitude -= slips(random_);
  }
  actual = actual < 0 ? -magnitude : magnitude;
  leg.lost_steps_total += (commanded < 0 ? -commanded : commanded) - magnitude;
  leg.rotor_steps += actual;

  // Lead screw with backlash: the nut follows the rotor only once the dead band is
  // taken up, then trails it by half the band.
  const double rotor = static_cast<double>(leg.rotor_steps) / steps_per_mm();
  const double half_band = config_.legs.backlash[i] / 2.0;
  if (rotor - leg.nut > half_band) leg.nut = rotor - half_band;
  if (rotor - leg.nut < -half_band) leg.nut = rotor + half_band;

  const double before = leg.delta;
  leg.delta = leg.nut + screw_error(i, leg.nut);
  leg.length = config_.geometry.length_at_zero[i] + leg.delta;

  // Encoder: the readhead counts the true leg travel, unless it has stopped; a
  // stopped encoder resumes from where it froze, the travel in between lost.
  const std::int64_t scale = quantise(leg.delta);
  if (fault.encoder_stopped) {
    encoder_offset_[k] = scale - leg.encoder_counts;
  } else {
    leg.encoder_counts = scale - encoder_offset_[k];
  }
  const double index = config_.legs.index_position[i];
  leg.index_crossed = !fault.encoder_stopped && before != leg.delta &&
                      ((before < index && leg.delta >= index) || (before > index && leg.delta <= index));
  if (leg.index_crossed) leg.index_latch_counts = quantise(index) - encoder_offset_[k];
  refresh_sensors(i);
}

void Plant::tick(const std::array<std::int64_t, kLegs>& step_increments, double dt) {
  for (int i = 0; i < kLegs; ++i) move_leg(i, step_increments[static_cast<std::size_t>(i)], dt);
  time_ += dt;
  ++ticks_;
}

LegVector Plant::true_leg_deltas() const {
  LegVector deltas;
  for (int i = 0; i < kLegs; ++i) deltas[i] = legs_[static_cast<std::size_t>(i)].delta;
  return deltas;
}

LegVector Plant::true_leg_lengths() const {
  LegVector lengths;
  for (int i = 0; i < kLegs; ++i) lengths[i] = legs_[static_cast<std::size_t>(i)].length;
  return lengths;
}

const kin::ForwardResult& Plant::true_pose() const {
  if (pose_tick_ != ticks_) {
    pose_ = kin::forward(config_.geometry, true_leg_lengths(), pose_seed_, config_.pivot);
    if (!pose_.ok()) {
      // A far jump from the seed (a start pose, a test teleporting legs): retry from home.
      pose_ = kin::forward(config_.geometry, true_leg_lengths(), kin::Pose{}, config_.pivot);
    }
    if (pose_.ok()) pose_seed_ = pose_.pose;
    pose_tick_ = ticks_;
  }
  return pose_;
}

}  // namespace hexapod::sim
