// The Galil drive's readings: read() waits for the next data record (streamed by DR, or
// polled by QR) without the drive's lock, decodes it on the controller's own clock, and
// steps the planned move's stages; the controller time of a sample for the port.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "galil_drive_parts.hpp"
#include "hexapod/devices/stop_code.hpp"
#include "hexapod/motion/controller_limits.hpp"
#include "hexapod/protocol/galil_record.hpp"

namespace hexapod::dev {

void GalilDrive::log_program_messages() {
  std::string text = stream_.take_messages();
  std::size_t start = 0;
  while (start < text.size()) {
    std::size_t end = text.find_first_of("\r\n", start);
    if (end == std::string::npos) end = text.size();
    if (end > start) spdlog::info("galil: program message: {}", printable_reply(text.substr(start, end - start)));
    start = end + 1;
  }
}

DriveResult GalilDrive::fetch_record(std::vector<std::uint8_t>& bytes, std::chrono::steady_clock::time_point deadline) {
  const auto timeout = command_timeout();
  const std::size_t size = protocol::galil_record_size(axes_);
  if (!streaming_) {
    auto r = link_.command("QR", timeout, size);
    if (!r.ok()) {
      lost_ = !link_.connected();
      return from(r, "data record (QR)");
    }
    bytes = std::move(r.replies.front().bytes);
    return drive_ok();
  }
  // The stream's records come whatever the command link does: a closed link is looked for.
  if (!link_.still_connected()) {
    lost_ = true;
    return {DriveStatus::not_connected, "the controller closed the command link; reconnecting"};
  }
  std::string error;
  auto got = GalilRecordStream::Wait::timeout;
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    got = stream_.next_record(size, std::max(left, std::chrono::milliseconds(0)), bytes, error);
    log_program_messages();
    if (got != GalilRecordStream::Wait::record) break;
    if (!records_after_) return drive_ok();
    const auto sample = protocol::galil_record_sample_number(bytes);
    // One too short is read_record's to report. Later than the BG: ahead of it by less
    // than the counter's half span.
    if (!sample || samples_after(*sample, *records_after_) > 0) {
      records_after_.reset();  // the records after this one are later still
      return drive_ok();
    }
    // Sampled before the last BG, or in its sample (before it ran): not the state after it.
  }
  link_.close();
  lost_ = true;
  if (got == GalilRecordStream::Wait::timeout)
    return {DriveStatus::timeout, fmt::format("no data record on UDP handle {} for {} ms; the link was closed and will "
                                              "be reopened (check that UDP from {}:{} reaches this host)",
                                              stream_.handle(), timeout.count(), spec_.host, spec_.port)};
  return {DriveStatus::not_connected, error + "; the link was closed"};
}

DriveResult GalilDrive::read_record_now(LegReadings& out) {
  return read_record(out, std::chrono::steady_clock::now() + command_timeout());
}

DriveResult GalilDrive::read_record(LegReadings& out, std::chrono::steady_clock::time_point deadline) {
  std::vector<std::uint8_t> bytes;
  if (auto s = fetch_record(bytes, deadline); !s.ok()) return s;
  const auto decoded = protocol::decode_galil_record(bytes);
  // A record must fill the reply exactly: a header that claims fewer axes than the
  // controller has means the bytes are not the record asked for.
  if (!decoded.ok() || decoded.record.axes.size() < 6 || decoded.bytes_used != bytes.size()) {
    std::string hex;
    for (std::size_t i = 0; i < std::min<std::size_t>(bytes.size(), 16); ++i) hex += fmt::format("{:02x} ", bytes[i]);
    const std::string why = decoded.ok() ? fmt::format("{} axes, {} bytes where {} were read", decoded.record.axes.size(),
                                                       decoded.bytes_used, bytes.size())
                                         : std::string(protocol::to_string(decoded.status));
    spdlog::error("galil: data record does not decode ({}), {} bytes starting {}", why, bytes.size(), hex);
    link_.close();
    lost_ = true;
    return {DriveStatus::not_connected, "data record does not decode (" + why + "), starting " + hex + "; the link was closed"};
  }
  ++records_;
  // The controller's own clock (servo samples, 16 bits, unwrapped): the plan's time
  // base, whatever the host's scheduling or an emulator's time scale.
  const std::uint16_t sample = decoded.record.sample_number;
  if (records_ == 1) last_sample_ = sample;
  samples_ += static_cast<std::uint16_t>(sample - last_sample_);
  last_sample_ = sample;
  out.time = static_cast<double>(samples_) / motion::galil::kPvtSamplesPerSecond;
  for (int i = 0; i < 6; ++i) {
    const auto& a = decoded.record.axes[static_cast<std::size_t>(i)];
    const auto k = static_cast<std::size_t>(i);
    out.encoder_counts[k] = a.motor_position;
    out.motor_steps[k] = a.reference_position;
    out.encoder[i] = a.motor_position / config_.legs.encoder_counts_per_mm;
    out.commanded[i] = a.reference_position / config_.legs.motor_steps_per_mm;
    // Switch bits read 1 when the switch is inactive (as _LF/_LR).
    out.forward_limit[k] = (a.switches & protocol::galil_switch::forward_limit) == 0;
    out.reverse_limit[k] = (a.switches & protocol::galil_switch::reverse_limit) == 0;
    out.moving[k] = (a.status & protocol::galil_axis_status::move_in_progress) != 0;
    out.motor_on[k] = (a.status & protocol::galil_axis_status::motor_off) == 0;
    out.stop_code[k] = stop_code_of(a.stop_code);
  }
  return drive_ok();
}

double GalilDrive::stamp() {
  LegReadings now;
  return read_record_now(now).ok() ? now.time : -1;
}

DriveResult GalilDrive::begin_motion(const std::string& axes) {
  // TIME on BG's line: the sample the motion began in. A streamed record sampled
  // before it (one in flight as BG ran) would show these axes standing, and a
  // reader would take a move that has not begun for one that has ended.
  if (!streaming_) return send("BG" + axes);
  double time = 0;
  if (auto s = send_timed(sender(), "BG" + axes, time); !s.ok()) return s;
  records_after_ = record_sample_of_time(time);
  return drive_ok();
}

double GalilDrive::time_of_sample(double controller_time) {
  // The records' clock now: the last record read may be long ago (the PV segments
  // sent ahead of BT take hundreds of round trips), beyond the counter's half span.
  LegReadings now;
  if (!read_record_now(now).ok() || records_ == 0) return -1;
  // Within half the counter's span (32 s) of the last record, before or after it.
  const std::int16_t ahead = samples_after(record_sample_of_time(controller_time), last_sample_);
  return static_cast<double>(static_cast<std::int64_t>(samples_) + ahead) / motion::galil::kPvtSamplesPerSecond;
}

DriveResult GalilDrive::read(LegReadings& out) {
  // The wait for the stream's next record (up to a record period) is spent without the
  // lock: a Stop, or a client's read of the drive, does not queue behind it. It looks
  // at the command link every few record periods, so that a controller that closed it
  // (and stopped streaming) is noticed then, not after the command timeout.
  const auto deadline = std::chrono::steady_clock::now() + configured_timeout();
  if (streaming_.load()) {
    const auto slice = std::max(std::chrono::milliseconds(10),
                                std::chrono::milliseconds(static_cast<int>(5000 * spec_.record_period_s)));
    while (!stream_.wait_readable(std::min(slice, configured_timeout()))) {
      if (std::chrono::steady_clock::now() >= deadline) break;
      DriveLock look(*this, std::chrono::milliseconds(0));
      if (look.owns_lock() && (!link_.connected() || lost_ || !link_.still_connected())) break;
    }
  }
  DriveLock lock(*this);
  if (auto s = ensure_connected(); !s.ok()) return s;
  if (settling_)
    if (auto s = settle_leftover_motion(); !s.ok()) return s;
  if (lost_) return {DriveStatus::not_connected, "re-synchronising with the controller"};
  if (auto s = refresh_claim(); !s.ok()) return s;
  if (auto s = read_record(out, deadline); !s.ok()) return s;
  if (sequencer_.running()) {
    out.plan_time = sequencer_.plan_time(out.time);
    if (auto s = sequencer_.step(out.time, out.any_moving()); !s.ok()) {
      (void)send("AB");
      return s;
    }
    if (sequencer_.running()) out.moving.fill(true);  // between stages no axis runs for a moment
    else if (triggers_ && triggers_->started) disarm_triggers(true);  // the plan's end
  }
  return drive_ok();
}

}  // namespace hexapod::dev
