#include "hexapod/devices/galil_drive.hpp"

#include <fmt/format.h>
#include <thread>
#include <spdlog/spdlog.h>

#include <cmath>
#include <fstream>

#include "hexapod/devices/galil_trigger_program.hpp"
#include "hexapod/devices/stop_code.hpp"
#include "hexapod/motion/controller_limits.hpp"
#include "hexapod/protocol/galil_record.hpp"

namespace hexapod::dev {

namespace {

using Clock = std::chrono::steady_clock;
constexpr char kLetters[] = "ABCDEF";
constexpr auto kMaxBackoff = std::chrono::milliseconds(5000);
// How long a Stop or Abort waits for the drive's lock before leaving itself pending: far
// more than one exchange with an answering controller (well under 10 ms), far less than
// a command or a connection waiting out its timeout on one that does not answer.
constexpr auto kStopLockWait = std::chrono::milliseconds(20);
// The longest that leftover motion may take to stand after its stop (a cam's master at
// a gentle deceleration from full speed takes seconds): beyond it the controller is
// not doing what it was told.
constexpr auto kMaxSettle = std::chrono::seconds(60);
// The bound of every exchange a Stop or Abort makes (the stop itself, a reconnection for
// it): a DMC answers ST in about a millisecond, and a Stop must not hang for the whole
// command timeout on a controller that has stopped answering. One that does not answer
// in time has its link closed, and the reconnection stops the motion when it answers.
constexpr auto kStopExchangeTimeout = std::chrono::milliseconds(150);

std::int64_t round_steps(double v) { return static_cast<std::int64_t>(std::llround(v)); }

std::string axes_of(const std::array<bool, 6>& which) {
  std::string s;
  for (int i = 0; i < 6; ++i)
    if (which[static_cast<std::size_t>(i)]) s += kLetters[i];
  return s;
}

// "SP 1,2,3,4,5,6": one value per leg axis A-F.
template <class F>
std::string per_axis(const char* command, F value) {
  std::string s = std::string(command) + " ";
  for (int i = 0; i < 6; ++i) s += (i ? "," : "") + fmt::format("{}", value(i));
  return s;
}

}  // namespace

namespace {
// Marks the exchanges of a Stop or Abort, which get the short timeout.
struct StopScope {
  explicit StopScope(std::atomic<bool>& flag) : flag_(flag), was_(flag.exchange(true)) {}
  ~StopScope() { flag_ = was_; }
  StopScope(const StopScope&) = delete;
  StopScope& operator=(const StopScope&) = delete;
  std::atomic<bool>& flag_;
  bool was_;
};
}  // namespace

// The drive's lock: a Stop or Abort left pending while it was held is sent before the
// lock is given back, so no other command of this drive comes between.
class GalilDrive::DriveLock {
 public:
  explicit DriveLock(GalilDrive& drive) : drive_(drive), owned_(true) { drive_.mutex_.lock(); }
  DriveLock(GalilDrive& drive, std::chrono::milliseconds within)
      : drive_(drive), owned_(drive_.mutex_.try_lock_for(within)) {}
  ~DriveLock() {
    if (!owned_) return;
    drive_.honour_pending_stop();
    drive_.mutex_.unlock();
  }
  DriveLock(const DriveLock&) = delete;
  DriveLock& operator=(const DriveLock&) = delete;
  bool owns_lock() const { return owned_; }

 private:
  GalilDrive& drive_;
  bool owned_;
};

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
          this_process_owner(), spec_.claim_stale_s) {}

GalilDrive::~GalilDrive() {
  if (link_.connected()) claim_.release();
  // The controller keeps a UDP handle until told: give it back.
  if (link_.connected() && stream_.is_open())
    (void)link_.command(fmt::format("DR 0;IH{}=>-1", stream_.handle()), command_timeout());
}

std::string GalilDrive::describe() const {
  // Not behind a reconnection or a command waiting out its timeout: the device asks it
  // under its own mutex. Busy, the drive names itself without its link's state.
  std::unique_lock lock(mutex_, std::defer_lock);
  if (!lock.try_lock_for(kStopLockWait))
    return fmt::format("Galil controller at {}:{} (busy with it just now)", spec_.host, spec_.port);
  if (!link_.connected())
    return fmt::format("Galil {} at {}:{} (not connected)", identity_.empty() ? "controller" : identity_, spec_.host, spec_.port);
  return fmt::format("Galil {} at {}:{}, records {}", identity_.empty() ? "controller" : identity_, spec_.host, spec_.port,
                     streaming_ ? fmt::format("streamed (DR) to UDP handle {}", stream_.handle())
                                : std::string("polled (QR): no UDP handle"));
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

DriveResult GalilDrive::identify() {
  const auto timeout = command_timeout();
  // ^R^V: model and firmware revision.
  auto r = link_.command_bytes("\x12\x16\r", 1, timeout);
  if (!r.ok()) return from(r, "identify (^R^V)");
  // "DMC4080 Rev 1.3k": anything else is not a controller this drive speaks to (or
  // not a reply at all), and must not be shown as the controller's name.
  if (r.text().rfind("DMC", 0) != 0)
    return {DriveStatus::rejected, "identify (^R^V) answered '" + printable_reply(r.text()) + "': not a Galil DMC controller"};
  identity_ = r.text();
  std::string text;
  if (auto s = send("QZ", &text); !s.ok()) return s;
  const auto numbers = protocol::parse_galil_numbers(text);
  if (!numbers || numbers->size() != 4 || (*numbers)[0] < 6)
    return {DriveStatus::rejected, "QZ answered '" + printable_reply(text) + "': expected 4 numbers and at least 6 axes"};
  axes_ = static_cast<int>((*numbers)[0]);
  if (auto s = send("WH", &text); !s.ok()) return s;
  spdlog::info("galil: {} with {} axes on handle {}", identity_, axes_, text);
  if (auto s = read_homed_flag(); !s.ok()) return s;
  lost_ = false;
  backoff_ = std::chrono::milliseconds(200);
  return drive_ok();
}

DriveResult GalilDrive::read_homed_flag() {
  const auto timeout = command_timeout();
  // Whether this controller was homed in this power cycle: its own variable, not our memory.
  const auto homed = link_.command(std::string("MG ") + galil_setup::kHomedVariable, timeout, 0,
                                   /*expected_rejection=*/true);
  if (homed.ok()) {
    const auto v = protocol::parse_galil_numbers(homed.text());
    positions_known_ = v && !v->empty() && (*v)[0] == 1.0;
  } else if (homed.status == GalilCommandResult::Status::rejected) {
    if (positions_known_) spdlog::warn("galil: the controller no longer has {}: it was power-cycled, the platform "
                                       "is not homed", galil_setup::kHomedVariable);
    else spdlog::info("galil: no {} on the controller: not homed since its power-up", galil_setup::kHomedVariable);
    positions_known_ = false;
  } else {
    return from(homed, "reading the homed flag");
  }
  return drive_ok();
}

DriveResult GalilDrive::ensure_connected(bool urgent) {
  if (link_.connected()) return drive_ok();
  const auto t = Clock::now();
  if (t < next_reconnect_ && !urgent)
    return {DriveStatus::not_connected,
            fmt::format("link to {}:{} lost; reconnecting (next try in {} ms)", spec_.host, spec_.port,
                        std::chrono::duration_cast<std::chrono::milliseconds>(next_reconnect_ - t).count())};
  // A failed attempt: the link closed, the next one after a longer back-off.
  auto retry_later = [&](DriveResult why) {
    link_.close();
    next_reconnect_ = t + backoff_;
    backoff_ = std::min(backoff_ * 2, kMaxBackoff);
    lost_ = true;
    settling_ = false;
    return why;
  };
  std::string error;
  if (!link_.connect(spec_.host, spec_.port, command_timeout(), error))
    return retry_later({DriveStatus::not_connected, error});
  const bool was_lost = lost_;
  if (auto s = identify(); !s.ok()) return retry_later(s);
  if (auto s = claim_controller(); !s.ok()) return retry_later(s);  // before anything that moves or takes a stream
  lost_ = true;  // until re-synchronised: nothing is planned on this link before that
  if (auto s = start_record_stream(); !s.ok()) return retry_later(s);
  // Whatever runs on the controller (a cam left by a daemon that was killed, a move
  // from before the link dropped) is not ours to continue: it is stopped on its line,
  // and the link is re-synchronised once every axis stands (settle_leftover_motion).
  if (auto s = stop_leftover_motion(); !s.ok()) return retry_later(s);
  settling_ = true;
  settle_deadline_ = Clock::now() + kMaxSettle;
  if (was_lost) spdlog::warn("galil: link re-established with {}:{}; stopping what still runs on the controller",
                             spec_.host, spec_.port);
  return settle_leftover_motion();
}

DriveResult GalilDrive::stop_leftover_motion() {
  // A trigger program left running first (its pulses belong to a plan no longer ours):
  // this daemon's halted, its output low, the edges it fired kept for fired_triggers()
  // (a fly scan whose link dropped reports them); another daemon's halted.
  disarm_triggers(true);
  if (auto s = send(fmt::format("HX{}", galil_trigger::kThread)); !s.ok()) return s;
  const bool ours = sequencer_.running();
  sequencer_.end();
  std::string text;
  if (auto s = send("MG _BGM,_TVA,_TVB,_TVC,_TVD,_TVE,_TVF", &text); !s.ok()) return s;
  const auto v = protocol::parse_galil_numbers(text);
  if (!v || v->size() != 7)
    return {DriveStatus::rejected, "MG _BGM,_TVA.._TVF answered '" + printable_reply(text) + "': expected 7 numbers"};
  if ((*v)[0] != 0) {
    // A cam: the master decelerates at the DCM its plan set, and the engaged legs follow
    // it down the table: the platform stays on the plan's line.
    spdlog::warn("galil: {} cam move was running: its master stopped (STM), the legs follow it on the line",
                 ours ? "this daemon's" : "a");
    return send("STM");
  }
  std::array<double, 6> speeds{};
  bool any = false;
  for (int i = 0; i < 6; ++i) {
    speeds[static_cast<std::size_t>(i)] = (*v)[static_cast<std::size_t>(i) + 1];
    any = any || speeds[static_cast<std::size_t>(i)] != 0;
  }
  if (!any) return send("ST ABCDEFM");  // nothing moves; ST disengages any slave
  // Legs that run on their own (a take-up, PVT, a jog, homing): each braked in
  // proportion to its speed, so that all stand at once, the fastest at the plan's
  // deceleration (the configured one for motion this daemon did not start).
  const double acceleration = plan_leg_acceleration_ > 0 ? plan_leg_acceleration_ : config_.legs.max_acceleration;
  const motion::LegSteps dc = braking_in_one_time(speeds, acceleration * config_.legs.motor_steps_per_mm);
  spdlog::warn("galil: legs were moving (steps/s {:.0f}, {:.0f}, {:.0f}, {:.0f}, {:.0f}, {:.0f}): braked together "
               "at {:.3f} mm/s^2 at most",
               speeds[0], speeds[1], speeds[2], speeds[3], speeds[4], speeds[5], acceleration);
  if (auto s = send(fmt::format("DC {},{},{},{},{},{}", dc[0], dc[1], dc[2], dc[3], dc[4], dc[5])); !s.ok()) return s;
  return send("ST ABCDEF");
}

DriveResult GalilDrive::settle_leftover_motion() {
  if (!settling_) return drive_ok();
  auto failed = [&](DriveResult why) {
    link_.close();
    lost_ = true;
    settling_ = false;
    return why;
  };
  std::string text;
  if (auto s = send("MG _BGA,_BGB,_BGC,_BGD,_BGE,_BGF,_BGM", &text); !s.ok()) return failed(s);
  const auto moving = protocol::parse_galil_numbers(text);
  if (!moving || moving->size() != 7)
    return failed({DriveStatus::rejected, "MG _BGA.._BGM answered '" + printable_reply(text) + "': expected 7 numbers"});
  // Engaged legs read as moving while their master stands: the master alone says.
  if ((*moving)[6] != 0 || !std::all_of(moving->begin(), moving->end() - 1, [](double m) { return m == 0; })) {
    const bool master = (*moving)[6] != 0;
    if (!master) {
      // Only engaged legs of a standing master left: ST ends the cam where they are.
      std::string tv;
      if (auto s = send("MG _TVA,_TVB,_TVC,_TVD,_TVE,_TVF", &tv); !s.ok()) return failed(s);
      const auto v = protocol::parse_galil_numbers(tv);
      if (v && v->size() == 6 && std::all_of(v->begin(), v->end(), [](double x) { return x == 0; }))
        if (auto s = send("ST ABCDEFM"); !s.ok()) return failed(s);
    }
    if (Clock::now() > settle_deadline_)
      return failed({DriveStatus::rejected,
                     fmt::format("the axes still move {} s after they were stopped: check the controller",
                                 std::chrono::duration_cast<std::chrono::seconds>(kMaxSettle).count())});
    return {DriveStatus::not_connected, master ? "re-synchronising: the motion left on the controller is being "
                                                 "stopped (the cam's master decelerates; the legs follow it)"
                                               : "re-synchronising: the motion left on the controller is being "
                                                 "stopped (the legs decelerate)"};
  }
  if (auto s = send("EB0"); !s.ok()) return failed(s);
  // Re-synchronised means set up as configure() and activate() left it: a controller
  // that was power-cycled behind the link lost its setup and its motors are off.
  if (configured_) {
    DriveResult s = send_setup();
    if (s.ok() && motors_on_) s = send(std::string("SH ") + galil_setup::kAxes);
    if (!s.ok()) return failed(s);
  }
  settling_ = false;
  lost_ = false;
  spdlog::info("galil: re-synchronised: every axis stands, setup sent again and state re-read (homed: {})",
               positions_known_.load());
  return drive_ok();
}

DriveResult GalilDrive::claim_controller() {
  const ClaimResult r = claim_.acquire();
  if (r.ok()) return drive_ok();
  const std::string where = fmt::format("Galil controller {}:{}", spec_.host, spec_.port);
  if (r.status == ClaimResult::Status::held_by_other) {
    spdlog::error("galil: {}: {}", where, r.message);
    return {DriveStatus::rejected, where + ": " + r.message};
  }
  return {link_.connected() ? DriveStatus::rejected : DriveStatus::not_connected,
          "reading the claim on the " + where + ": " + r.message};
}

DriveResult GalilDrive::refresh_claim() {
  const ClaimResult r = claim_.heartbeat(Clock::now());
  if (r.ok()) return drive_ok();
  // Not ours any more (or gone): nothing more is sent on this link; the reconnection
  // reads the claim again before anything else.
  if (r.status == ClaimResult::Status::held_by_other) spdlog::error("galil: {}", r.message);
  link_.close();
  lost_ = true;
  return {r.status == ClaimResult::Status::held_by_other ? DriveStatus::rejected : DriveStatus::not_connected,
          r.message};
}

DriveResult GalilDrive::configure(const config::HexapodConfig&) {
  // The first configure is the device's start: no client is served before it returns,
  // so the legs that a stopped or killed daemon left decelerating are waited for (the
  // lock given back between looks), and a restart comes up ON. An Init later does not
  // wait: it runs under the device's lock, which a Stop needs.
  bool first = false;
  {
    DriveLock lock(*this);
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
  DriveLock lock(*this);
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
  DriveLock lock(*this);
  if (auto s = ensure_connected(); !s.ok()) return s;
  if (settling_)
    if (auto s = settle_leftover_motion(); !s.ok()) return s;
  const DriveResult r = send(std::string("SH ") + galil_setup::kAxes);
  if (r.ok()) motors_on_ = true;
  return r;
}

DriveResult GalilDrive::deactivate() {
  DriveLock lock(*this);
  if (auto s = ensure_connected(); !s.ok()) return s;
  sequencer_.end();
  disarm_triggers(true);
  motors_on_ = false;
  return send(std::string("MO ") + galil_setup::kAxes);
}

DriveResult GalilDrive::start_record_stream() {
  streaming_ = false;
  records_after_.reset();
  const auto probe = std::chrono::milliseconds(static_cast<int>(std::min(spec_.command_timeout_s, 0.5) * 1000));
  std::string why;
  const std::uint16_t remembered = spec_.udp_port != 0 ? spec_.udp_port : remembered_udp_port();
  if (!stream_.open(spec_.host, spec_.port, remembered, probe, why)) {
    // No UDP from the controller (a firewall, or a controller that has none): the
    // estimates still come, one QR round trip each. Messages stay off the command
    // handle's replies by their bit 7 (CW1).
    if (!warned_no_udp_) spdlog::warn("galil: no UDP handle ({}): polling QR on the command handle instead of the DR stream", why);
    warned_no_udp_ = true;
    return send("CW1");
  }
  const int samples = std::max(motion::galil::kMinRecordPeriodSamples,
                               static_cast<int>(std::lround(spec_.record_period_s * motion::galil::kPvtSamplesPerSecond)));
  const char h = stream_.handle();
  // Program messages as plain bytes on the UDP handle, then the record stream there.
  if (auto s = send(fmt::format("CW2;CF {}", h)); !s.ok()) return s;
  if (auto s = send(fmt::format("DR {},{}", samples, h)); !s.ok()) return s;
  streaming_ = true;
  warned_no_udp_ = false;
  if (spec_.udp_port == 0 && stream_.local_port() != remembered) remember_udp_port(stream_.local_port());
  spdlog::info("galil: data records every {} samples and program messages on UDP handle {} (local port {})", samples, h,
               stream_.local_port());
  return drive_ok();
}

std::uint16_t GalilDrive::remembered_udp_port() const {
  if (spec_.udp_port_file.empty()) return 0;
  std::ifstream in(spec_.udp_port_file);
  long port = 0;
  return (in >> port) && port > 0 && port < 65536 ? static_cast<std::uint16_t>(port) : 0;
}

void GalilDrive::remember_udp_port(std::uint16_t port) const {
  if (spec_.udp_port_file.empty()) return;
  std::ofstream out(spec_.udp_port_file, std::ios::trunc);
  out << port << "\n";
  if (!out) spdlog::warn("galil: cannot keep the record stream's UDP port in {}: a daemon restarted after a kill will "
                         "take a new UDP handle on the controller", spec_.udp_port_file);
}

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

GalilSend GalilDrive::sender() {
  return [this](const std::string& line, std::string* reply) { return send(line, reply); };
}

std::chrono::milliseconds GalilDrive::configured_timeout() const {
  return std::chrono::milliseconds(static_cast<int>(spec_.command_timeout_s * 1000));
}

std::chrono::milliseconds GalilDrive::command_timeout() const {
  return stopping_ ? std::min(configured_timeout(), kStopExchangeTimeout) : configured_timeout();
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

DriveResult GalilDrive::execute(const motion::MovePlan& plan) {
  DriveLock lock(*this);
  if (auto s = ensure_connected(); !s.ok()) return s;
  if (sequencer_.running()) return {DriveStatus::busy, "a move is in progress: stop it first"};
  if (plan.null_move()) return drive_ok();
  plan_leg_acceleration_ = plan.max_leg_acceleration;
  port_.set_pvt_start_commands("");
  if (triggers_)
    if (auto s = start_triggers(plan); !s.ok()) return s;
  DriveResult begun = sequencer_.begin(plan);
  if (!begun.ok() && triggers_) disarm_triggers(true);
  return begun;
}

DriveResult GalilDrive::arm_triggers(const TriggerPlan& t) {
  // Bad input changes nothing, on the controller or here.
  if (auto refused = check_trigger_plan(t, 1.0 / galil_trigger::kSamplesPerSecond)) return *refused;
  if (t.times.size() > galil_trigger::kMaxTriggers)
    return {DriveStatus::rejected, fmt::format("{} trigger times: at most {} (the controller's array memory)",
                                               t.times.size(), galil_trigger::kMaxTriggers)};
  DriveLock lock(*this);
  if (auto s = ensure_connected(); !s.ok()) return s;
  if (sequencer_.running()) return {DriveStatus::busy, "a move is in progress: arm the triggers before it"};
  disarm_triggers(true);
  fired_.clear();
  // DL is refused while a program runs (TC 7): the trigger thread's is halted here; a
  // program of the user's in another thread is reported as the controller refuses it.
  if (auto s = send(fmt::format("HX{}", galil_trigger::kThread)); !s.ok()) return s;
  std::string download = "DL\r";
  for (const std::string& line :
       galil_trigger::program(t.output, galil_trigger::width_samples(t.pulse_width), t.times.size()))
    download += line + "\r";
  download += "\\";  // the end of the download
  const auto timeout = command_timeout();
  if (const auto r = link_.command_bytes(download, 2, timeout); !r.ok()) {
    if (!link_.connected()) lost_ = true;
    return from(r, "downloading the trigger program (DL)");
  }
  const std::size_t n = t.times.size();
  if (auto s = send("DA hxr[],hxup[]"); !s.ok()) return s;
  if (auto s = send(fmt::format("DM hxr[{0}],hxup[{0}]", n)); !s.ok()) return s;
  for (const std::string& line : galil_trigger::rise_lines(t.times))
    if (auto s = send(line); !s.ok()) return s;
  if (auto s = send(fmt::format("CB{}", t.output)); !s.ok()) return s;
  triggers_ = ArmedTriggers{t, false, 0};
  return drive_ok();
}

DriveResult GalilDrive::start_triggers(const motion::MovePlan& plan) {
  const TriggerPlan& t = triggers_->plan;
  if (plan.mode != motion::ExecutionMode::pvt)
    return {DriveStatus::rejected, fmt::format("the armed triggers need a PVT plan; this plan runs as {}",
                                               motion::to_string(plan.mode))};
  const double first = t.times.front(), last = t.times.back() + t.pulse_width;
  const double begin = plan.pvt.start_time_s, end = plan.pvt.start_time_s + plan.pvt.duration_s;
  // Before the PVT the take-up runs for a time the host's latency stretches: a pulse
  // there cannot be timed to the plan's clock.
  if (first < begin)
    return {DriveStatus::rejected, fmt::format("trigger 1 at {} s is before the plan's PVT part begins ({} s)", first, begin)};
  if (last > end)
    return {DriveStatus::rejected, fmt::format("the last trigger ends at {} s, after the plan's PVT part ends ({} s)", last, end)};
  if (auto s = send(galil_trigger::start_variables(begin)); !s.ok()) return s;
  if (auto s = send(fmt::format("XQ {},{}", galil_trigger::kLabel, galil_trigger::kThread)); !s.ok()) return s;
  port_.set_pvt_start_commands("hxt0=TIME;hxrun=1");
  triggers_->started = true;
  triggers_->pvt_start_s = begin;
  return drive_ok();
}

DriveResult GalilDrive::upload_edges(std::vector<double>& edges) {
  edges.clear();
  std::string text;
  if (auto s = send("MG hxk,hxt0", &text); !s.ok()) return s;
  const auto head = protocol::parse_galil_numbers(text);
  if (!head || head->size() != 2) return {DriveStatus::rejected, "MG hxk,hxt0 answered '" + printable_reply(text) + "'"};
  const double t0 = (*head)[1];
  if (t0 == 0) return drive_ok();  // BT has not run: nothing fired
  const std::size_t n = triggers_->plan.times.size();
  // hxk pulses are complete; the next one may be high already (its hxup set, not 0).
  const std::size_t count = std::min(n, static_cast<std::size_t>(std::max(0.0, (*head)[0])) + 1);
  for (std::size_t first = 0; first < count;) {
    const std::vector<std::string> lines = galil_trigger::upload_lines(first, count - first);
    if (auto s = send(lines.front(), &text); !s.ok()) return s;
    const auto values = protocol::parse_galil_numbers(text);
    if (!values || values->empty()) return {DriveStatus::rejected, "'" + lines.front() + "' answered '" + printable_reply(text) + "'"};
    for (double v : *values)
      if (v != 0) edges.push_back(triggers_->pvt_start_s + (v - t0) / galil_trigger::kSamplesPerSecond);
    first += values->size();
  }
  return drive_ok();
}

void GalilDrive::disarm_triggers(bool halt_program) {
  port_.set_pvt_start_commands("");
  if (!triggers_) return;
  if (link_.connected()) {
    // The program first (no pulse after this), then the output low (a pulse cut short).
    if (halt_program) (void)send(fmt::format("HX{}", galil_trigger::kThread));
    (void)send(fmt::format("CB{}", triggers_->plan.output));
    if (triggers_->started) {
      if (auto s = upload_edges(fired_); !s.ok()) spdlog::warn("galil: reading the fired triggers: {}", s.message);
    }
  }
  triggers_.reset();
}

DriveResult GalilDrive::fired_triggers(std::vector<double>& edges) {
  DriveLock lock(*this);
  if (!triggers_ || !triggers_->started) {
    edges = fired_;
    return drive_ok();
  }
  if (auto s = ensure_connected(); !s.ok()) return s;
  return upload_edges(edges);
}

DriveResult GalilDrive::move_legs(const LegVector& target_deltas, double speed, double acceleration) {
  LegReadings now;
  if (auto s = read(now); !s.ok()) return s;
  DriveLock lock(*this);
  if (sequencer_.running() || now.any_moving()) return {DriveStatus::busy, "a motion is in progress: stop it first"};
  const double steps_per_mm = config_.legs.motor_steps_per_mm;
  std::array<bool, 6> axes{};
  for (int i = 0; i < 6; ++i) {
    // Closed on the encoder: the motor travels what the leg still lacks.
    const std::int64_t steps = round_steps((target_deltas[i] - now.encoder[i]) * steps_per_mm);
    if (steps == 0) continue;
    axes[static_cast<std::size_t>(i)] = true;
    if (auto s = send(fmt::format("SP{0}={1};AC{0}={2};DC{0}={2};PR{0}={3}", kLetters[i], round_steps(speed * steps_per_mm),
                                  round_steps(acceleration * steps_per_mm), steps));
        !s.ok())
      return s;
  }
  const std::string letters = axes_of(axes);
  return letters.empty() ? drive_ok() : begin_motion(letters);
}

DriveResult GalilDrive::jog(const LegVector& speeds) {
  DriveLock lock(*this);
  if (auto s = ensure_connected(); !s.ok()) return s;
  const double steps_per_mm = config_.legs.motor_steps_per_mm;
  const auto accel = round_steps(config_.legs.max_acceleration * steps_per_mm);
  std::array<bool, 6> axes{};
  for (int i = 0; i < 6; ++i) {
    if (speeds[i] == 0) continue;
    axes[static_cast<std::size_t>(i)] = true;
    if (auto s = send(fmt::format("AC{0}={1};DC{0}={1};JG{0}={2}", kLetters[i], accel, round_steps(speeds[i] * steps_per_mm)));
        !s.ok())
      return s;
  }
  const std::string letters = axes_of(axes);
  return letters.empty() ? drive_ok() : begin_motion(letters);
}

DriveResult GalilDrive::find_index(const std::array<bool, 6>& legs, double speed) {
  DriveLock lock(*this);
  if (auto s = ensure_connected(); !s.ok()) return s;
  const double steps_per_mm = config_.legs.motor_steps_per_mm;
  for (int i = 0; i < 6; ++i) {
    if (!legs[static_cast<std::size_t>(i)]) continue;
    // FI returns to the index at HV (Galil's FI): the return runs at the search's speed.
    const auto steps = round_steps(speed * steps_per_mm);
    if (auto s = send(fmt::format("JG{0}={1};HV{0}={2};FI{0}", kLetters[i], steps, steps < 0 ? -steps : steps)); !s.ok())
      return s;
  }
  const std::string letters = axes_of(legs);
  return letters.empty() ? drive_ok() : begin_motion(letters);
}

DriveResult GalilDrive::define_position(const LegVector& deltas) {
  DriveLock lock(*this);
  if (auto s = ensure_connected(); !s.ok()) return s;
  for (int i = 0; i < 6; ++i) {
    if (auto s = send(fmt::format("DP{0}={1};DE{0}={2}", kLetters[i], round_steps(deltas[i] * config_.legs.motor_steps_per_mm),
                                  round_steps(deltas[i] * config_.legs.encoder_counts_per_mm)));
        !s.ok())
      return s;
  }
  return drive_ok();
}

DriveResult GalilDrive::stop() {
  DriveLock lock(*this, kStopLockWait);
  if (!lock.owns_lock()) {
    // Busy with a controller that does not answer: the stop goes first once it does.
    PendingStop none = PendingStop::none;
    pending_stop_.compare_exchange_strong(none, PendingStop::stop);
    if (lost_.load()) return link_down_while_busy("Stop");
    return {DriveStatus::ok, "stop pending: the controller has not answered the drive's last command yet; the Stop is "
                             "sent the moment it does, before anything else"};
  }
  return stop_now();
}

DriveResult GalilDrive::stop_now() {
  const StopScope scope(stopping_);
  // A closed link is reconnected at once (no back-off): the reconnection stops what
  // runs on the controller, on its line.
  auto stop_by_reconnecting = [&] {
    const DriveResult reconnected = ensure_connected(/*urgent=*/true);
    return reconnected.ok() || settling_ ? drive_ok() : reconnected;
  };
  if (link_.connected() && !link_.still_connected()) lost_ = true;
  if (!link_.connected()) return stop_by_reconnecting();
  if (settling_) return drive_ok();  // the leftover motion is being stopped already
  // The trigger program first (one command: no pulse after the stop), the legs at once
  // after it, then the output low and the edges read.
  if (triggers_) (void)send(fmt::format("HX{}", galil_trigger::kThread));
  const DriveResult stopped = sequencer_.stop();
  disarm_triggers(false);
  if (stopped.ok() || link_.connected()) return stopped;
  // The link went as the stop was sent. A controller that closed it is reconnected at
  // once, which stops the motion; one that did not answer in time gets the same on its
  // reconnection, as soon as it answers.
  if (stopped.status != DriveStatus::timeout) return stop_by_reconnecting();
  return {DriveStatus::ok, "the controller did not answer the Stop within " +
                               std::to_string(kStopExchangeTimeout.count()) +
                               " ms: its link is closed, and the reconnection stops the motion, on its line, the "
                               "moment the controller answers"};
}

DriveResult GalilDrive::abort() {
  DriveLock lock(*this, kStopLockWait);
  if (!lock.owns_lock()) {
    pending_stop_.store(PendingStop::abort);  // an Abort outranks a pending Stop
    if (lost_.load()) return link_down_while_busy("Abort");
    return {DriveStatus::ok, "abort pending: the controller has not answered the drive's last command yet; the Abort is "
                             "sent the moment it does, before anything else"};
  }
  return abort_now();
}

DriveResult GalilDrive::abort_now() {
  const StopScope scope(stopping_);
  sequencer_.end();
  if (auto s = ensure_connected(/*urgent=*/true); !s.ok() && !link_.connected()) return s;
  // AB (without 1) also halts the programs; during a reconnection's settling it cuts
  // the leftover motion's deceleration short.
  const DriveResult r = send("AB");
  (void)send("EB0");
  disarm_triggers(false);
  return r;
}

DriveResult GalilDrive::link_down_while_busy(const char* what) const {
  // Not a promise that it will be sent: the link is down and the drive is trying to
  // get it back; what stops the motion then is the reconnection itself.
  return {DriveStatus::not_connected,
          fmt::format("{} not sent: the link to {}:{} is down and the drive is reconnecting; the reconnection stops "
                      "the motion on its line before anything else",
                      what, spec_.host, spec_.port)};
}

void GalilDrive::honour_pending_stop() {
  const PendingStop pending = pending_stop_.exchange(PendingStop::none);
  if (pending == PendingStop::none) return;
  const DriveResult r = pending == PendingStop::abort ? abort_now() : stop_now();
  spdlog::warn("galil: the pending {} was sent: {}", pending == PendingStop::abort ? "Abort" : "Stop",
               r.ok() ? std::string("ok") : r.message);
}

bool GalilDrive::positions_known() const { return positions_known_.load(); }

DriveResult GalilDrive::set_positions_known(bool known) {
  DriveLock lock(*this);
  if (auto s = ensure_connected(); !s.ok()) return s;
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
