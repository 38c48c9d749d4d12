#pragma once
// The M3 hexapod as a physical plant: six stepper-driven lead-screw legs with
// backlash, incremental encoders, index marks and normally-closed limit switches,
// and the platform pose that their true lengths give.
//
// The plant knows nothing of controllers: each tick it receives the number of
// microsteps the drive electronics emitted for every leg and moves the rotors, nuts
// and encoders accordingly. Time is a fixed-tick simulated clock; for a given seed
// and input every run is identical.
#include <array>
#include <cstdint>
#include <optional>
#include <random>

#include "hexapod/config/hexapod_config.hpp"
#include "hexapod/kinematics/forward.hpp"
#include "hexapod/kinematics/pose.hpp"

namespace hexapod::sim {

inline constexpr int kLegs = kin::kLegs;
using kin::LegVector;

// Options that a real hexapod fixes mechanically and the configuration does not give.
struct PlantOptions {
  std::uint64_t seed = 1;  // random source of slipping steps
  // A stepper pulled faster than this loses the excess steps.
  double pull_out_speed_factor = 1.0;  // x legs.max_speed (+1 step per tick of rounding)
  // A commanded acceleration above this loses steps (a stalled rotor cannot follow).
  double pull_out_acceleration_factor = 1.5;  // x legs.max_acceleration
  // Velocity change the rotor takes in one tick without ramping (start/stop rate).
  double start_stop_rate = 5000.0;  // microsteps/s
  // Periodic screw error added to the nut travel: amplitude * sin(2 pi nut / period).
  LegVector screw_error_amplitude = LegVector::Zero();  // mm
  LegVector screw_error_period = LegVector::Constant(1.0);  // mm of nut travel
  // Home input of each leg: active while the leg delta is below `home_switch`. The M3
  // has no home switch, so there is none unless asked for (HM then runs into a limit).
  bool has_home_switch = false;
  LegVector home_switch = LegVector::Zero();  // mm, leg delta
};

// Where the legs are when the simulation starts (power-up).
struct PlantStart {
  LegVector leg_deltas = LegVector::Zero();  // mm, true leg length minus length at zero
  // true: encoder counts read the leg delta (a controller that kept its homing);
  // false: counts start at 0 wherever the leg is, as an incremental encoder does.
  bool homed = false;
  // Side of the backlash band the nut rests on: +1 = the last motion was outward
  // (the rotor leads the nut by half the backlash), -1 = inward.
  std::array<int, kLegs> backlash_side{1, 1, 1, 1, 1, 1};

  // The start whose leg deltas are the inverse kinematics of `pose`.
  static PlantStart from_pose(const config::HexapodConfig& config, const kin::Pose& pose, bool homed);
};

// Faults a test can inject; they stay until cleared.
struct LegFaults {
  std::int64_t missed_steps_pending = 0;  // the next N commanded microsteps are lost
  double slip_probability = 0.0;          // each commanded microstep is lost with this probability
  bool stalled = false;                   // the rotor does not move at all
  bool reverse_switch_wire_broken = false;  // the reverse switch reads open (active)
  bool forward_switch_wire_broken = false;  // the forward switch reads open (active)
  bool encoder_stopped = false;             // the encoder stops counting (and sees no index)
};

// One leg as it is (truth) and as its sensors read it.
struct LegState {
  std::int64_t rotor_steps = 0;       // microsteps, rotor position from the leg's zero
  double nut = 0.0;                   // mm, nut position (leg delta without screw error)
  double delta = 0.0;                 // mm, true leg delta: length - length at zero
  double length = 0.0;                // mm, true leg length
  std::int64_t encoder_counts = 0;    // counts the encoder reads
  bool reverse_switch_open = false;   // electrically open: beyond the switch, or broken wire
  bool forward_switch_open = false;
  bool home_input_active = false;     // leg below the home switch position (if any)
  bool index_crossed = false;         // the index mark passed under the readhead this tick
  std::int64_t index_latch_counts = 0;  // encoder count at the index mark (valid if index_crossed)
  std::int64_t commanded_steps_total = 0;  // microsteps received since start
  std::int64_t lost_steps_total = 0;       // of those, lost to faults or pull-out
};

class Plant {
 public:
  explicit Plant(const config::HexapodConfig& config, PlantOptions options = {}, PlantStart start = {});

  // One tick of `dt` seconds during which leg i received step_increments[i]
  // microsteps (signed: positive lengthens the leg).
  void tick(const std::array<std::int64_t, kLegs>& step_increments, double dt);

  const LegState& leg(int i) const { return legs_[static_cast<std::size_t>(i)]; }
  LegVector true_leg_deltas() const;  // mm
  LegVector true_leg_lengths() const; // mm
  // Forward kinematics of the true leg lengths (about the configured pivot),
  // warm-started from the last pose found.
  const kin::ForwardResult& true_pose() const;

  double time() const { return time_; }       // s since start
  std::int64_t ticks() const { return ticks_; }

  LegFaults& faults(int i) { return faults_[static_cast<std::size_t>(i)]; }
  const LegFaults& faults(int i) const { return faults_[static_cast<std::size_t>(i)]; }
  void inject_missed_steps(int i, std::int64_t steps) { faults(i).missed_steps_pending += steps; }
  void clear_faults(int i) { faults(i) = LegFaults{}; refresh_sensors(i); }
  // Re-reads the switch inputs after a fault flag was changed directly.
  void refresh_sensors(int i);

  const config::HexapodConfig& config() const { return config_; }
  const PlantOptions& options() const { return options_; }
  double steps_per_mm() const { return config_.legs.motor_steps_per_mm; }
  double counts_per_mm() const { return config_.legs.encoder_counts_per_mm; }

 private:
  void move_leg(int i, std::int64_t commanded, double dt);
  double screw_error(int i, double nut) const;
  std::int64_t quantise(double delta) const;

  config::HexapodConfig config_;
  PlantOptions options_;
  std::array<LegState, kLegs> legs_{};
  std::array<LegFaults, kLegs> faults_{};
  std::array<std::int64_t, kLegs> encoder_offset_{};    // counts subtracted from the scale
  std::array<std::int64_t, kLegs> previous_command_{};  // microsteps commanded last tick
  std::mt19937_64 random_;
  double time_ = 0.0;
  std::int64_t ticks_ = 0;
  mutable kin::ForwardResult pose_;
  mutable kin::Pose pose_seed_;
  mutable std::int64_t pose_tick_ = -1;
};

}  // namespace hexapod::sim
