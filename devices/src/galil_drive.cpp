// The facade of the Galil drive: its construction, the lifecycle (configure, activate,
// deactivate), send() with its timeouts, the homed flag and the description. The other
// rooms are listed in galil_drive_parts.hpp.
#include "hexapod/devices/galil_drive.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <thread>

#include "galil_drive_parts.hpp"
#include "hexapod/protocol/galil_record.hpp"

namespace hexapod::dev {

using galil_detail::Clock;
using galil_detail::kMaxSettle;
using galil_detail::kStopExchangeTimeout;
using galil_detail::per_axis;
using galil_detail::round_steps;

GalilDrive::GalilDrive(const config::HexapodConfig& config, GalilDriveSpec spec)
    : config_(config),
      spec_(std::move(spec)),
      port_(sender(), [this] { return stamp(); },
            [this](double controller_time) { return time_of_sample(controller_time); }),
      sequencer_(port_),
      claim_(
          [this](const std::string& line, bool expect_refusal) {
            auto r = link_.command(line, command_timeout(), 0, expect_refusal);
            if (!r.ok() && !link_.connected()) lost_ = true;
            return r;
          },
          this_process_owner(), spec_.claim_stale_s) {
  note_description();
}

GalilDrive::~GalilDrive() {
  if (link_.connected()) claim_.release();
  // The controller keeps a UDP handle until told: give it back.
  if (link_.connected() && stream_.is_open())
    (void)link_.command(fmt::format("DR 0;IH{}=>-1", stream_.handle()), command_timeout());
}

std::string GalilDrive::describe() const {
  // Not behind a reconnection or a command waiting out its timeout: the device asks it
  // under its own mutex. As of the drive's last exchange (note_description).
  std::lock_guard lock(description_mutex_);
  return description_;
}

void GalilDrive::note_description() {
  const std::string name = identity_.empty() ? "controller" : identity_;
  std::string text =
      !link_.connected()
          ? fmt::format("Galil {} at {}:{} (not connected)", name, spec_.host, spec_.port)
          : fmt::format("Galil {} at {}:{}, records {}", name, spec_.host, spec_.port,
                        streaming_ ? fmt::format("streamed (DR) to UDP handle {}", stream_.handle())
                                   : std::string("polled (QR): no UDP handle"));
  std::lock_guard lock(description_mutex_);
  if (text != description_) description_ = std::move(text);
}

DriveResult GalilDrive::from(const GalilCommandResult& r, const std::string& what) const {
  using S = GalilCommandResult::Status;
  switch (r.status) {
    case S::ok: return drive_ok();
    case S::rejected: return {DriveStatus::rejected, what + ": " + r.error};
    case S::timeout: return {DriveStatus::timeout, what + ": " + r.error + "; the link was closed and will be reopened"};
    case S::disconnected: return {DriveStatus::not_connected, what + ": " + r.error};
    case S::garbled: return {DriveStatus::not_connected, what + ": " + r.error + "; the link was closed"};
  }
  return {DriveStatus::not_connected, what};
}

DriveResult GalilDrive::send(const std::string& line, std::string* value) {
  // A Stop or Abort came while this drive was busy: nothing goes before it.
  if (pending_stop_.load() != PendingStop::none)
    return {DriveStatus::rejected, "'" + line + "' not sent: a Stop or Abort is pending and goes first"};
  const auto r = link_.command(line, command_timeout());
  if (!r.ok()) {
    if (!link_.connected()) lost_ = true;
    return from(r, "'" + line + "'");
  }
  if (value) *value = r.last_text();
  // The controller ran the line before it answered: a record sampled earlier (in
  // flight, or waiting on the socket) would show the axes as they were before it.
  if (streaming_) stream_.forget_records(protocol::galil_record_size(axes_));
  return drive_ok();
}

DriveResult GalilDrive::configure(const config::HexapodConfig&) {
  // The first configure is the device's start: no client is served before it returns,
  // so the legs that a stopped or killed daemon left decelerating are waited for (the
  // lock given back between looks), and a restart comes up ON. An Init later does not
  // wait: it runs under the device's lock, which a Stop needs.
  bool first = false;
  {
    DriveLock lock(*this, ForCommand{});
    if (!lock.owns_lock()) return not_sent_while_busy("Init");
    first = !configured_;
  }
  DriveResult r = configure_now();
  const auto give_up = Clock::now() + kMaxSettle;
  while (first && !r.ok() && Clock::now() < give_up) {
    {
      DriveLock lock(*this);
      if (!settling_) break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    r = configure_now();
  }
  return r;
}

DriveResult GalilDrive::configure_now() {
  DriveLock lock(*this, ForCommand{});
  if (!lock.owns_lock()) return not_sent_while_busy("Init");
  honour_pending_stop();  // a Stop's reconnection first (the link down: Init reconnects anyway)
  next_reconnect_ = {};
  const bool was_connected = link_.connected() && !settling_;
  // From now on every connection is set up (here on a live link, or by
  // settle_leftover_motion once what runs on a new one stands). No wait here for legs
  // that still decelerate: this runs under the device's lock, which a Stop needs.
  configured_ = true;
  if (auto s = ensure_connected(); !s.ok()) return s;
  if (settling_)
    if (auto s = settle_leftover_motion(); !s.ok()) return s;
  if (!was_connected) return drive_ok();  // set up as the new connection settled
  // Init on a live link: the controller may have been homed (or power-cycled) since.
  if (auto s = read_homed_flag(); !s.ok()) return s;
  return send_setup();
}

DriveResult GalilDrive::send_setup() {
  const double steps_per_mm = config_.legs.motor_steps_per_mm;
  const double speed = config_.legs.max_speed * steps_per_mm;
  const double accel = config_.legs.max_acceleration * steps_per_mm;
  for (const std::string& line :
       {per_axis("MT", [](int) { return galil_setup::kMotorType; }),
        std::string("CN ") + galil_setup::kLimitPolarity, per_axis("LD", [](int) { return 0; }),
        per_axis("SP", [&](int) { return round_steps(speed); }), per_axis("AC", [&](int) { return round_steps(accel); }),
        per_axis("DC", [&](int) { return round_steps(accel); }),
        per_axis("KS", [](int) { return galil_setup::kSmoothing; }), per_axis("OE", [](int) { return 0; })}) {
    if (auto s = send(line); !s.ok()) return s;
  }
  return drive_ok();
}

DriveResult GalilDrive::activate() {
  DriveLock lock(*this, ForCommand{});
  if (!lock.owns_lock()) return not_sent_while_busy("motors on (SH)");
  if (auto s = connected_for("motors on (SH)"); !s.ok()) return s;
  if (settling_)
    if (auto s = settle_leftover_motion(); !s.ok()) return s;
  const DriveResult r = send(std::string("SH ") + galil_setup::kAxes);
  if (r.ok()) motors_on_ = true;
  return r;
}

DriveResult GalilDrive::deactivate() {
  DriveLock lock(*this, ForCommand{});
  if (!lock.owns_lock()) return not_sent_while_busy("motors off (MO)");
  if (auto s = connected_for("motors off (MO)"); !s.ok()) return s;
  sequencer_.end();
  disarm_triggers(true);
  motors_on_ = false;
  return send(std::string("MO ") + galil_setup::kAxes);
}

GalilSend GalilDrive::sender() {
  return [this](const std::string& line, std::string* reply) { return send(line, reply); };
}

std::chrono::milliseconds GalilDrive::configured_timeout() const {
  return std::chrono::milliseconds(static_cast<int>(spec_.command_timeout_s * 1000));
}

std::chrono::milliseconds GalilDrive::command_timeout() const {
  return stopping_ ? std::min(configured_timeout(), kStopExchangeTimeout) : configured_timeout();
}

bool GalilDrive::positions_known() const { return positions_known_.load(); }

DriveResult GalilDrive::set_positions_known(bool known) {
  DriveLock lock(*this, ForCommand{});
  if (!lock.owns_lock()) return not_sent_while_busy("the homed flag");
  if (auto s = connected_for("the homed flag"); !s.ok()) return s;
  if (auto s = send(fmt::format("{}={}", galil_setup::kHomedVariable, known ? 1 : 0)); !s.ok()) return s;
  positions_known_ = known;
  return drive_ok();
}

std::uint64_t GalilDrive::records_read() const {
  std::lock_guard lock(mutex_);
  return records_;
}

std::uint64_t GalilDrive::commands_sent() const {
  std::lock_guard lock(mutex_);
  return link_.commands_sent();
}

}  // namespace hexapod::dev
