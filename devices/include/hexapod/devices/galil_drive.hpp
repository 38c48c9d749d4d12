#pragma once
// The drive for a Galil DMC-4080 over Ethernet (a real controller, or galil-sim).
// Commands go on a TCP handle; readings come from the binary data record, streamed
// (DR) to a UDP handle of the drive's own, which also gets the program messages (CF),
// or polled with QR on the command handle where the controller's UDP cannot be
// reached (galil_record_stream.hpp). Moves run
// as the thesis ran them: backlash take-up (PR), then the leg cam table on the
// virtual master M (EA/EM/EP/ET/EB/EG, master PA/BG, EQ/EB0 at the end), or PVT.
// The stages of a move are sequenced (PlanSequencer, over GalilControllerPort) from
// read(), which the device calls at its estimate rate. A lost link is detected within one command timeout; read() then
// reconnects with back-off and re-synchronises (identity, homed flag) while the
// device stays in FAULT until Init. docs/galil.md lists every command sent.
#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <vector>

#include "hexapod/devices/drive.hpp"
#include "hexapod/devices/drive_spec.hpp"
#include "hexapod/devices/galil_claim.hpp"
#include "hexapod/devices/galil_connection.hpp"
#include "hexapod/devices/galil_controller_port.hpp"
#include "hexapod/devices/galil_record_stream.hpp"
#include "hexapod/devices/plan_sequencer.hpp"
#include "hexapod/motion/move_plan.hpp"

namespace hexapod::dev {

class GalilDrive final : public Drive {
 public:
  GalilDrive(const config::HexapodConfig& config, GalilDriveSpec spec);
  ~GalilDrive() override;

  std::string describe() const override;
  DriveResult configure(const config::HexapodConfig& config) override;
  DriveResult activate() override;
  DriveResult deactivate() override;
  DriveResult read(LegReadings& out) override;
  DriveResult execute(const motion::MovePlan& plan) override;
  DriveResult move_legs(const LegVector& target_deltas, double speed, double acceleration) override;
  DriveResult jog(const LegVector& speeds) override;
  DriveResult find_index(const std::array<bool, 6>& legs, double speed) override;
  DriveResult define_position(const LegVector& deltas) override;
  // Trigger pulses timed by the controller: a DMC program in thread 1 waits for the
  // PVT's BT and fires each pulse at its sample (galil_trigger_program.hpp). A PVT plan
  // only; every pulse inside its PVT part.
  DriveResult arm_triggers(const TriggerPlan& triggers) override;
  bool has_trigger_output() const override { return true; }
  DriveResult fired_triggers(std::vector<double>& edges) override;
  DriveResult stop() override;
  DriveResult abort() override;
  bool positions_known() const override;
  DriveResult set_positions_known(bool known) override;

  // Statistics for diagnostics and benchmarks.
  std::uint64_t records_read() const;
  std::uint64_t commands_sent() const;

 private:
  DriveResult send(const std::string& line, std::string* value = nullptr);  // value: the last reply's text
  GalilSend sender();  // send(), as a function for the port and send_timed
  // The next record into readings (lock held), waited for until `deadline` on the stream.
  DriveResult read_record(LegReadings& out, std::chrono::steady_clock::time_point deadline);
  DriveResult read_record_now(LegReadings& out);  // waited for one command timeout
  DriveResult fetch_record(std::vector<std::uint8_t>& bytes, std::chrono::steady_clock::time_point deadline);
  std::chrono::milliseconds configured_timeout() const;  // spec_.command_timeout_s
  std::chrono::milliseconds command_timeout() const;     // the configured one, shorter in a Stop's exchanges
  // The UDP handle (WH), CW2, CF and DR to it; without one, CW1 and QR. On each connection.
  DriveResult start_record_stream();
  void log_program_messages();  // the UDP handle's messages so far, one log line each
  std::uint16_t remembered_udp_port() const;  // from spec_.udp_port_file; 0: none
  void remember_udp_port(std::uint16_t port) const;
  DriveResult begin_motion(const std::string& axes);  // BG of `axes`, timed (records_after_)
  double stamp();                             // controller time now (s), -1 when unreadable
  // A value of TIME (servo samples) from the last 32 s on the records' clock (s), -1
  // when no record can be read. Reads a record first, to place it against one from
  // now. Assumes the record's 16-bit sample number is TIME's low 16 bits (docs/galil.md).
  double time_of_sample(double controller_time);
  // Connects (at once when `urgent`: a Stop does not wait out the back-off) and
  // re-synchronises; a connection that found motion left on the controller is
  // `settling_` until it stands. Made by read() (the worker), Init (configure) and a
  // Stop or Abort only.
  DriveResult ensure_connected(bool urgent = false);
  // A command's check of the link (`what`: the command): connected, or refused at once.
  // It makes no connection attempt of its own: it runs under the device's mutex, and the
  // worker's read() reconnects.
  DriveResult connected_for(const char* what);
  // A command's refusal when the drive's lock is held by a connection attempt (seconds
  // against a controller that does not answer), or by an exchange the controller has not
  // answered for long (DriveLock): it does not wait for them.
  DriveResult not_sent_while_busy(const char* what) const;
  void note_description();  // lock held: what describe() answers from now on
  // The motion left on the controller by a dropped link or a killed daemon, stopped as
  // the daemon's own Stop stops it: a cam by its master (the legs follow it down the
  // line), legs that run on their own each braked in one common time from the speeds
  // the controller reports, within the plan's (or the configured) deceleration. Sends
  // the stop and returns: nothing waits for the legs to stand (settle_leftover_motion).
  DriveResult stop_leftover_motion();
  // While settling_: whether the legs stand now; once they do, the cam ended, the setup
  // sent again and the motors on. One or two short exchanges a call, from read().
  DriveResult settle_leftover_motion();
  // The lock of the drive, taken by Stop and Abort within a short bound: a drive busy
  // with a controller that does not answer (a command or a connection waiting out its
  // timeout) gets the Stop as pending instead, sent before anything else once the
  // exchange ends (DriveLock's release).
  class DriveLock;
  struct ForCommand {};  // DriveLock's tag: a command under the device's mutex
  void honour_pending_stop();  // lock held
  DriveResult stop_now();      // lock held
  DriveResult abort_now();     // lock held
  DriveResult link_down_while_busy(const char* what) const;  // a Stop's or Abort's refusal then
  DriveResult identify();
  // The controller's homed flag (MG hxhomed): undefined after a power cycle, so a
  // refusal means "not homed since power-up", not a fault.
  DriveResult read_homed_flag();
  DriveResult send_setup();  // the axis setup of configure() (MT, CN, SP, AC, ...)
  DriveResult configure_now();  // one attempt of configure(), without waiting for leftover motion
  // The claim in the controller (galil_claim.hpp): taken on each connection right after
  // identify(), refreshed from read(); a lost or foreign claim closes the link.
  DriveResult claim_controller();
  DriveResult refresh_claim();
  DriveResult from(const GalilCommandResult& r, const std::string& what) const;
  // Triggers (lock held): start the armed program for `plan`; read the rising edges
  // fired so far; halt the program, the output low, the edges kept for fired_triggers.
  DriveResult start_triggers(const motion::MovePlan& plan);
  DriveResult upload_edges(std::vector<double>& edges);
  void disarm_triggers(bool halt_program);

  const config::HexapodConfig& config_;
  GalilDriveSpec spec_;
  mutable std::timed_mutex mutex_;
  // A connection attempt holds mutex_ (ensure_connected): a command gives up at once.
  std::atomic<bool> reconnecting_{false};
  std::atomic<std::int64_t> held_since_{0};  // steady_clock ticks since mutex_ was taken; 0: free
  // What describe() answers, as of the last release of mutex_: the device asks under its
  // own mutex, which must not wait for this drive's lock. description_mutex_ is never
  // held across anything else.
  mutable std::mutex description_mutex_;
  std::string description_;
  enum class PendingStop { none, stop, abort };
  std::atomic<PendingStop> pending_stop_{PendingStop::none};
  GalilConnection link_;
  GalilRecordStream stream_;   // DR records and program messages, when streaming_
  std::atomic<bool> streaming_{false};  // records from stream_; false: QR on link_ (read unlocked by read())
  bool warned_no_udp_ = false;  // the fall-back to QR was logged (once per fall-back)
  // The sample of the last BG (TIME's low 16 bits): streamed records sampled in or
  // before it are skipped, until one after it comes.
  std::optional<std::uint16_t> records_after_;
  std::string identity_;  // "DMC4080 Rev 1.3k"
  int axes_ = 8;          // from QZ
  // Read without the lock (positions_known()): the device asks it under its own mutex,
  // which must not wait for a reconnection that holds this drive's lock.
  std::atomic<bool> positions_known_{false};
  // The link dropped: re-synchronise before anything moves. Read unlocked by stop().
  std::atomic<bool> lost_{false};
  bool settling_ = false;  // connected, the leftover motion stopped and not yet standing
  std::chrono::steady_clock::time_point settle_deadline_{};
  double plan_leg_acceleration_ = 0;  // mm/s^2, of the last plan executed (0: none yet)
  // In a Stop's or Abort's exchanges (each with the short timeout); read unlocked by read().
  std::atomic<bool> stopping_{false};
  bool configured_ = false;  // configure() succeeded: a reconnection sends the setup again
  bool motors_on_ = false;   // activate() succeeded (and no deactivate since): a reconnection turns them on again
  std::chrono::steady_clock::time_point next_reconnect_{};
  std::chrono::milliseconds backoff_{200};
  std::uint64_t records_ = 0;
  std::uint16_t last_sample_ = 0;  // data record sample counter at the last read
  std::uint64_t samples_ = 0;      // servo samples since the first record (unwrapped)
  struct ArmedTriggers {
    TriggerPlan plan;
    bool started = false;     // its plan was executed: the program waits for BT or fires
    double pvt_start_s = 0;   // plan time at which the PVT part begins (hxt0)
  };
  std::optional<ArmedTriggers> triggers_;
  std::vector<double> fired_;  // the edges of the last armed plan, once disarmed
  GalilControllerPort port_;       // the DMC commands of a planned move, through send(), stamp() and time_of_sample()
  PlanSequencer sequencer_;        // the planned move in progress, over port_
  GalilClaim claim_;               // hxown/hxbeat on the controller, over link_
};

// Units of the thesis' controller setup in one place (docs/galil.md):
// MT 2 (stepper, active-high step pulses), YA 20 microsteps, CN 1 for normally-closed
// limit switches, KS 2 stepper smoothing; the homed flag is the controller variable
// `hxhomed` (1 once homed in this power cycle).
namespace galil_setup {
inline constexpr const char* kMotorType = "2";
inline constexpr const char* kLimitPolarity = "1";
inline constexpr const char* kSmoothing = "2";
inline constexpr const char* kHomedVariable = "hxhomed";
inline constexpr const char* kAxes = "ABCDEF";
// The data record's velocity field is 64 times TV (counts or steps per second), as
// Galil's record description has it and EPICS motorGalil decodes it.
inline constexpr double kRecordVelocityScale = 64.0;
inline constexpr double record_velocity(std::int32_t field) { return static_cast<double>(field) / kRecordVelocityScale; }
}  // namespace galil_setup

}  // namespace hexapod::dev
