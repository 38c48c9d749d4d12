// The Galil drive's link: connecting (with back-off), identifying the controller, its
// homed flag, the claim, and the record stream's UDP handle. A connection that finds
// motion left on the controller stops it first (galil_drive_stop.cpp).
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <fstream>

#include "galil_drive_parts.hpp"
#include "hexapod/motion/controller_limits.hpp"
#include "hexapod/protocol/galil_record.hpp"

namespace hexapod::dev {

using galil_detail::Clock;
using galil_detail::FlagScope;
using galil_detail::kMaxBackoff;
using galil_detail::kMaxSettle;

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
  const FlagScope attempt(reconnecting_);  // commands do not wait for it (DriveLock)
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

DriveResult GalilDrive::connected_for(const char* what) {
  if (link_.connected()) return drive_ok();
  const auto wait = std::chrono::duration_cast<std::chrono::milliseconds>(next_reconnect_ - Clock::now()).count();
  return {DriveStatus::not_connected,
          fmt::format("{} not sent: the link to {}:{} is down; the drive reconnects by itself ({})", what, spec_.host,
                      spec_.port, wait > 0 ? fmt::format("next try in {} ms", wait) : std::string("trying now"))};
}

DriveResult GalilDrive::not_sent_while_busy(const char* what) const {
  if (reconnecting_.load())
    return {DriveStatus::not_connected,
            fmt::format("{} not sent: the drive is reconnecting to {}:{} just now (the link was lost); send it again "
                        "once the device has recovered",
                        what, spec_.host, spec_.port)};
  return {DriveStatus::timeout,
          fmt::format("{} not sent: the controller at {}:{} has not answered the drive's exchange in progress for "
                      "{} ms; send it again once the device is ready",
                      what, spec_.host, spec_.port, galil_detail::kCommandLockPatience.count())};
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

}  // namespace hexapod::dev
