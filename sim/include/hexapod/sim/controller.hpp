#pragma once
// A model of the Galil DMC-4080 motion controller driving the stepper plant: axes
// A-F drive legs 1-6, G and H exist without a leg, M and N are virtual axes (no
// motor, no encoder) usable as an ECAM master (axes.hpp). The cam table's maths is
// cam_memory.hpp, the PVT buffer's pvt_buffer.hpp.
//
// Its definitions: controller.cpp (construction, sensors, the servo sample, setup,
// outputs, readback), controller_motion.cpp (profiles, searches, independent motion),
// controller_cam.cpp (ECAM and PVT).
//
// This is the C++ face of the emulator: the DMC command interpreter (galil_emulator.hpp)
// and the daemon's in-process simulator drive both call it. Every method answers a
// Status carrying the error code a DMC-4080 would report (`TC1`); nothing throws.
//
// Units are the controller's: positions of A-H in motor microsteps (the reference,
// `TD`), encoder positions in counts (`TP`), speeds in steps/s, accelerations in
// steps/s^2, time in servo samples (1024 per second). Virtual axes count in the same
// units as the reference positions of their slaves.
//
// Not thread safe: one owner calls it (wrap it in a mutex to share it).
#include <array>
#include <cstdint>
#include <deque>
#include <optional>
#include <string_view>
#include <vector>

#include "hexapod/protocol/galil_errors.hpp"
#include "hexapod/protocol/galil_record.hpp"
#include "hexapod/sim/axes.hpp"
#include "hexapod/sim/cam_memory.hpp"
#include "hexapod/sim/plant.hpp"
#include "hexapod/sim/pvt_buffer.hpp"

namespace hexapod::sim {

// ---- Results -----------------------------------------------------------------

using protocol::GalilError;

struct [[nodiscard]] Status {
  GalilError error = GalilError::none;
  constexpr bool ok() const { return error == GalilError::none; }
  int code() const { return protocol::galil_error_code(error); }
  std::string_view text() const { return protocol::galil_error_text(error); }
  constexpr bool operator==(const Status&) const = default;
};
inline constexpr Status kOk{};

// Stop codes as `SC` reports them.
enum class StopCode : int {
  running = 0,           // independent motion (or ECAM slave) in progress
  at_position = 1,       // decelerating or stopped at the commanded position
  forward_limit = 2,     // stopped by the forward limit switch
  reverse_limit = 3,     // stopped by the reverse limit switch
  stopped_by_st = 4,     // ST
  aborted = 7,           // AB (assumed: galil_assumptions.hpp)
  off_on_error = 8,      // OE: error above ER turned the motor off
  find_edge_done = 9,    // FE
  homing_done = 10,      // HM, and FI (assumed)
  pvt_running = 30,      // (assumed)
  pvt_done = 31,         // PVT ended at its end marker (assumed)
  pvt_buffer_empty = 32, // PVT ran out of segments before the end marker (assumed)
};

// What an axis is doing.
enum class MotionMode {
  idle,
  position,    // PA/PR profile
  jog,         // JG
  find_index,  // FI: jog until the index, stop, return to it
  home,        // HM: home switch edge, back slowly to it
  find_edge,   // FE: home switch edge
  cam_slave,   // following the ECAM master
  pvt,         // executing PV segments
};

// One axis as the controller shows it (TD, TP, TE, TV, TS, SC, _BG...).
struct AxisStatus {
  std::int64_t reference_steps = 0;  // TD / RP: commanded step count
  std::int64_t encoder_counts = 0;   // TP: encoder (virtual axes: the reference)
  std::int64_t position_error = 0;   // TE: reference in counts minus encoder, counts
  double velocity = 0.0;             // reference velocity now, steps/s
  double tv = 0.0;                   // TV: the reference velocity averaged over the last 256 samples (0.25 s), steps/s
  std::int64_t target_steps = 0;     // _PA: the last absolute target
  StopCode stop_code = StopCode::at_position;
  MotionMode mode = MotionMode::idle;
  bool moving = false;               // _BG: profile running (or engaged as ECAM slave)
  bool motor_off = false;            // _MO
  bool forward_limit_active = false; // as read through CN (a broken wire reads active)
  bool reverse_limit_active = false;
  bool home_input = true;            // _HM: 1 = home input inactive (assumed polarity)
  bool cam_engaged = false;
  std::int64_t pvt_segments_executed = 0;  // _BT
  int pvt_segments_buffered = 0;
  std::uint16_t status_word = 0;     // data record status bits
  std::uint8_t switch_byte = 0;      // data record switch byte
  std::uint8_t ts_byte = 0;          // TS reply
};

// Per-axis settings (the DMC's setup commands), for reading back.
struct AxisSettings {
  double motor_type = 2.0;         // MT: 1/-1 servo (no steps emitted), 2/-2 stepper, 2.5/-2.5 reversed stepper
  double speed = 25000;            // SP, steps/s
  double acceleration = 256000;    // AC, steps/s^2
  double deceleration = 256000;    // DC, steps/s^2
  double switch_deceleration = 256000;  // SD, steps/s^2 (limit switch stops)
  double jog_speed = 25000;        // JG, signed steps/s
  double home_speed = 256;         // HV, steps/s (HM phase 2, FI return)
  double smoothing = 2.0;          // KS (accepted, no effect: galil_assumptions.hpp)
  double microsteps = 20;          // YA, microsteps per full step
  double full_steps_per_rev = 200; // YB
  double counts_per_rev = 200;     // YC, encoder counts per motor revolution
  int limit_disable = 0;           // LD: 0 both enabled, 1 forward off, 2 reverse off, 3 both off
  bool off_on_error = false;       // OE
  std::int64_t error_limit = 16384;  // ER, counts
  std::int64_t user_variable = 0;    // ZA: the axis' user variable in the data record
  double counts_per_step() const { return counts_per_rev / (microsteps * full_steps_per_rev); }
};

// ---- ECAM --------------------------------------------------------------------

// A whole cam, for load_cam(): what EA, EM, EP, ET and EB1 would set.
struct CamTable {
  int master = kAxisM;                      // EA
  std::int64_t master_cycle = 2;            // EM of the master: its modulus, 2 .. 8,388,607 (<= 256 x interval)
  std::array<std::int64_t, kRealAxes> slave_change_per_cycle{};  // EM of the slaves: |change| per cycle, steps
  std::int64_t interval = 1;                // EP m: master counts between table points (1-32767)
  std::int64_t start = 0;                   // EP n: master position of table point 0
  AxisMask slaves = kLegAxes;               // which columns of `points` are written
  std::vector<std::array<std::int64_t, kRealAxes>> points;  // ET[i]: slave positions, steps (<= 257)
};

// ---- Digital outputs ----------------------------------------------------------

// One change of a digital output, at the servo sample in which the command that made
// it ran (a test bench's logic analyser on the output connector).
struct OutputEdge {
  int output = 0;            // 1-16
  bool high = false;         // the level after the edge
  std::int64_t sample = 0;   // controller time, servo samples (TIME)
};

// ---- Options --------------------------------------------------------------

struct ControllerOptions {
  // false: the controller powers up with the M3 setup burned into it (MT2 on A-F,
  // CN1 for the normally-closed switches, YA/YB/YC from the configuration).
  // true: Galil's factory defaults (MT1 servo, CN-1): nothing moves until configured.
  bool factory_defaults = false;
};

// ---- The controller -----------------------------------------------------------

class Controller {
 public:
  explicit Controller(Plant plant, ControllerOptions options = {});

  // Servo sample period (1/1024 s: `TM1000`, 976 us actual) and samples per second.
  static constexpr double kSamplesPerSecond = 1024.0;
  static constexpr double kSamplePeriod = 1.0 / kSamplesPerSecond;

  // ---- Time ----
  void tick();                          // one servo sample: profiles, steps, plant, sensors
  void advance_samples(std::int64_t samples);
  void advance(double seconds);         // whole samples; the remainder carries to the next call
  std::int64_t sample_count() const { return samples_; }
  double time() const { return static_cast<double>(samples_) * kSamplePeriod; }  // s

  // ---- Setup (MT, CN, LD, SP, AC, DC, SD, JG, HV, KS, YA/YB/YC, OE, ER) ----
  Status set_motor_type(int axis, double type);        // MT: +-1, +-1.5, +-2, +-2.5
  Status set_limit_polarity(int polarity);             // CN: -1 active when the input conducts, 1 when it is open
  int limit_polarity() const { return limit_polarity_; }
  Status set_limit_disable(int axis, int mode);        // LD 0-3
  Status set_speed(int axis, double steps_per_s);      // SP (0 .. 3e6)
  Status set_acceleration(int axis, double steps_per_s2);   // AC (1024 .. 1.07e9)
  Status set_deceleration(int axis, double steps_per_s2);   // DC
  Status set_switch_deceleration(int axis, double steps_per_s2);  // SD
  Status set_jog_speed(int axis, double steps_per_s);  // JG (signed); changes a running jog
  Status set_home_speed(int axis, double steps_per_s); // HV
  Status set_smoothing(int axis, double ks);           // KS 0.25-64
  Status set_microstep_resolution(int axis, double ya);   // YA
  Status set_full_steps_per_rev(int axis, double yb);     // YB
  Status set_counts_per_rev(int axis, double yc);         // YC
  Status set_off_on_error(int axis, bool enabled);     // OE
  Status set_error_limit(int axis, std::int64_t counts);  // ER
  Status set_user_variable(int axis, std::int64_t value); // ZA (a 32-bit integer)
  // TV averages the reference velocity over this many samples (Galil's TV: 0.25 s).
  static constexpr std::size_t kTvSamples = 256;
  const AxisSettings& settings(int axis) const { return axes_[idx(axis)].settings; }

  // ---- Motor power and positions ----
  Status servo_here(AxisMask axes);                    // SH: motors on
  Status motor_off(AxisMask axes);                     // MO: motors off (stops any motion at once)
  Status define_position(int axis, std::int64_t steps);    // DP: reference / step count
  Status define_encoder(int axis, std::int64_t counts);    // DE: encoder reading

  // ---- Independent motion ----
  Status position_absolute(int axis, std::int64_t steps);  // PA: target for the next BG
  Status position_relative(int axis, std::int64_t steps);  // PR: distance for the next BG
  Status jog(int axis, double steps_per_s) { return set_jog_speed(axis, steps_per_s); }
  Status begin(AxisMask axes);        // BG: start the pending PA/PR/JG/FI/HM/FE on these axes
  Status stop(AxisMask axes);         // ST: decelerate at DC (slaves disengage and decelerate)
  Status abort_motion();              // AB: every axis stops at once (stop code 7)
  Status home(int axis);              // HM: arm homing for the next BG
  Status find_index(int axis);        // FI: arm index search (at JG) for the next BG
  Status find_edge(int axis);         // FE: arm home-switch edge search for the next BG
  bool any_moving(AxisMask axes = kAllAxes) const;

  // ---- ECAM (EA, EM, EP, ET, EC, EW, EB, EG, EQ) ----
  // As Galil's command reference and user manual describe it: EB1 modularizes the
  // master's position to its EM (0 .. EM-1) while ECAM is enabled; a slave's EM is
  // the size of its change per master cycle; an engaging slave's position is
  // redefined into its cycle (0 .. EM-1); EG/EQ positions outside the master's range
  // engage/disengage at once.
  static constexpr std::int64_t kMinMasterCycle = 2;
  static constexpr std::int64_t kMaxMasterCycle = 8388607;
  static constexpr std::int64_t kMaxSlaveChange = 2147483647;
  Status cam_set_master(int axis);                          // EA
  Status cam_set_cycle(int axis, std::int64_t value);       // EM: master modulus or slave change per cycle
  Status cam_set_interval(std::int64_t interval, std::int64_t start);  // EP m,n
  Status cam_set_point(int index, int axis, std::int64_t steps);       // ET[index] for one slave
  Status cam_set_counter(int index);                        // EC: index used by cam_append_point
  int cam_counter() const { return cam_.counter; }
  Status cam_append_point(const std::array<std::optional<std::int64_t>, kRealAxes>& steps);  // ET=... at EC, EC+1
  Status cam_widen(int segment, std::int64_t width);        // EW: segment `segment` spans `width` master counts
  Status cam_enable(bool enabled);                          // EB1 / EB0
  Status cam_engage(int axis, std::int64_t master_position);     // EG: engage when the master reaches it
  Status cam_disengage(int axis, std::int64_t master_position);  // EQ: disengage when the master reaches it
  Status load_cam(const CamTable& table);                   // EA, EM, EP, ET[...], EB1 in one call
  bool cam_enabled() const { return cam_.enabled; }
  bool cam_running() const;                                 // a slave engaged or waiting to engage
  std::optional<int> cam_master() const { return cam_.master; }
  // Table value of `axis` at master position `master` (what an engaged slave follows).
  double cam_slave_target(int axis, double master) const;  // steps
  std::optional<std::int64_t> cam_point(int index, int axis) const;
  std::int64_t cam_cycle(int axis) const;  // EM of `axis`
  std::int64_t cam_interval() const { return cam_.interval; }  // EP m
  std::int64_t cam_start() const { return cam_.start; }        // EP n
  // EY: the master cycles completed while ECAM is enabled (Galil's ECAM cycle count);
  // settable while no slave is engaged or waiting (TC 100 otherwise: assumed).
  std::int64_t cam_cycles() const { return master_wraps_; }
  Status cam_set_cycles(std::int64_t cycles);
  // _EQa (Galil's EQ operand): 0 not engaged, 1 waiting to engage, 2 engaged,
  // 3 waiting to disengage.
  int cam_status(int axis) const;

  // ---- PVT (PV, BT) ----
  Status pvt_add(int axis, const PvtSegment& segment);  // PVa=dp,v,t (255 buffered)
  Status pvt_end(int axis);                             // PVa=0,0,0
  Status pvt_clear(int axis);                           // PVa=0,0,-1
  Status pvt_begin(AxisMask axes);                      // BT
  std::int64_t pvt_segments_executed(int axis) const;   // _BT
  int pvt_space(int axis) const;                        // _PV: free places of the 255-segment buffer

  // The sample at which the last BT began (the PVT's time 0: its first segment's first
  // sample is the next one); none before any BT.
  std::optional<std::int64_t> pvt_began_sample() const { return pvt_began_sample_; }

  // ---- Digital outputs (SB n, CB n, OP n; read as @OUT[n], _OP) ----
  // The DMC-4080's 16 general outputs (Galil's DMC-40x0 user manual, "Digital
  // outputs"; the extended I/O 17-48 is not emulated). All low at power-up.
  static constexpr int kDigitalOutputs = 16;
  static constexpr std::size_t kMaxOutputEdges = 65536;  // the oldest edges are dropped beyond it
  Status set_output(int output, bool high);  // SB n / CB n: output 1-16
  Status set_output_port(std::int64_t bits); // OP n: outputs 1-16 as bits 0-15 (0-65535)
  std::uint16_t output_port() const { return outputs_; }  // _OP
  bool output(int output) const;                          // @OUT[n]
  const std::deque<OutputEdge>& output_edges() const { return output_edges_; }
  std::uint64_t output_edges_dropped() const { return output_edges_dropped_; }

  // ---- Readback ----
  AxisStatus axis(int axis) const;
  std::int64_t relative_distance(int axis) const;  // the PR distance the next BG uses
  std::array<AxisStatus, kControllerAxes> axes() const;
  protocol::GalilDataRecord data_record() const;  // QR / DR, axes A-H

  // ---- The plant (truth and fault injection) ----
  Plant& plant() { return plant_; }
  const Plant& plant() const { return plant_; }
  LegFaults& leg_faults(int leg) { return plant_.faults(leg); }
  const kin::ForwardResult& true_pose() const { return plant_.true_pose(); }

  const ControllerOptions& options() const { return options_; }

 private:
  struct Pending {
    enum class Kind { none, position, jog, find_index, home, find_edge } kind = Kind::none;
  };
  struct AxisModel {
    AxisSettings settings;
    double reference = 0.0;      // steps, continuous
    double velocity = 0.0;       // steps/s
    std::int64_t output_steps = 0;  // steps emitted so far (round(reference) at the last tick)
    std::int64_t encoder_offset = 0;  // TP = plant counts + offset
    std::int64_t target = 0;     // target of the running position move, steps
    std::int64_t absolute_target = 0;  // PA
    std::int64_t relative_distance = 0;  // PR
    enum class Next { relative, absolute, jog } next = Next::relative;  // what BG starts
    Pending::Kind armed = Pending::Kind::none;  // FI/HM/FE waiting for BG
    MotionMode mode = MotionMode::idle;
    bool stopping = false;       // decelerating to a stop (ST, limit, end of search)
    double stop_deceleration = 0;
    StopCode stop_code = StopCode::at_position;
    bool motor_off = false;
    // Searches
    int phase = 0;
    double return_target = 0.0;  // FI/HM: reference position to return to
    std::int64_t latched_encoder = 0;
    bool home_was_active = false;
    // ECAM
    bool cam_engaged = false;
    std::optional<std::int64_t> engage_at;
    std::optional<std::int64_t> disengage_at;
    std::int64_t engage_wraps = 0;  // master cycles completed when the slave engaged
    PvtBuffer pvt{kSamplePeriod};
    // TV's window: the last kTvSamples reference velocities and their sum.
    std::array<double, kTvSamples> tv_window{};
    double tv_sum = 0;
    std::size_t tv_next = 0;
  };
  static std::size_t idx(int axis) { return static_cast<std::size_t>(axis); }
  static bool valid_axis(int axis) { return axis >= 0 && axis < kControllerAxes; }
  bool emits_steps(int axis) const;
  bool forward_limit_active(int axis) const;
  bool reverse_limit_active(int axis) const;
  bool home_input_active(int axis) const;
  std::int64_t encoder(int axis) const;
  std::int64_t position_error(int axis) const;
  Status check_settable(int axis) const;
  Status arm_search(int axis, Pending::Kind search);  // HM, FI, FE
  Status check_can_begin(int axis) const;             // BG, BT
  void update_profile(int axis);
  bool approach_target(AxisModel& m, double target, double speed);  // true on arrival
  void approach_velocity(AxisModel& m, double velocity);
  void update_slave(int axis, double master_before, double master_now);
  void update_pvt(int axis);
  void start_stop(int axis, double deceleration, StopCode code);
  void finish(int axis, StopCode code);
  void finish_pvt(int axis, StopCode code);
  void after_plant(int axis);
  void define_zero_here(int axis, double reference_zero, std::int64_t encoder_zero);
  void turn_off_on_error(int axis);
  int direction_of_next_motion(int axis) const;
  double master_position() const;
  std::int64_t master_modulus() const;       // EM of the master while ECAM is enabled, else 0
  double unwrapped_master() const;           // master position plus the cycles it completed
  bool in_master_range(std::int64_t position) const;
  void wrap_master();
  void shift_position(int axis, std::int64_t steps);
  void engage_now(int axis);

  Plant plant_;
  ControllerOptions options_;
  std::array<AxisModel, kControllerAxes> axes_{};
  CamMemory cam_;
  int limit_polarity_ = 1;
  std::int64_t samples_ = 0;
  double advance_remainder_ = 0.0;
  std::int64_t master_wraps_ = 0;  // cycles the ECAM master completed (EB1 modularizes it)
  std::optional<std::int64_t> pvt_began_sample_;
  std::uint16_t outputs_ = 0;  // bit n-1: output n
  std::deque<OutputEdge> output_edges_;
  std::uint64_t output_edges_dropped_ = 0;
};

}  // namespace hexapod::sim
