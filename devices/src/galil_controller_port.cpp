#include "hexapod/devices/galil_controller_port.hpp"

#include <fmt/format.h>

#include <cmath>

#include "hexapod/devices/plan_sequencer.hpp"
#include "hexapod/protocol/galil_record.hpp"
#include "hexapod/protocol/galil_reply.hpp"

namespace hexapod::dev {

namespace {
constexpr char kPortAxisLetters[] = "ABCDEF";  // legs 1-6
}  // namespace

std::string printable_reply(const std::string& text) {
  std::string out;
  for (unsigned char c : text.substr(0, 80)) {
    if (c < 0x20 || c >= 0x7f) out += fmt::format("\\x{:02x}", c);
    else out += static_cast<char>(c);
  }
  return text.size() > 80 ? out + "..." : out;
}

DriveResult GalilControllerPort::begin_take_up(const motion::TakeUp& t, bool& started) {
  std::string axes;
  for (int i = 0; i < 6; ++i) {
    const std::int64_t steps = t.steps[static_cast<std::size_t>(i)];
    if (steps == 0) continue;
    const char a = kPortAxisLetters[i];
    axes += a;
    if (auto s = send(fmt::format("SP{0}={1};AC{0}={2};DC{0}={2};PR{0}={3}", a, t.speed_steps_s, t.acceleration_steps_s2, steps));
        !s.ok())
      return s;
  }
  started = !axes.empty();
  return started ? send("BG" + axes) : drive_ok();
}

DriveResult GalilControllerPort::load_cam(const motion::CamMove& cam) {
  // EA, EM, EP, ET[0..N], EB1 (docs/galil.md, "ECAM on the documented controller").
  const CamLayout layout = cam_layout(cam);
  if (auto s = send("EAM"); !s.ok()) return s;
  // EM of the master is 2 .. 8,388,607 and may not exceed 256 x EP (TC 103), whichever
  // is set first: the smallest cycle fits any interval, then the interval, then the cycle.
  if (auto s = send("EMM=2"); !s.ok()) return s;
  if (auto s = send(fmt::format("EP {},0", layout.interval)); !s.ok()) return s;
  if (auto s = send(fmt::format("EMM={}", layout.master_cycle)); !s.ok()) return s;
  // No slave changes per cycle: the master never completes one, and an engaging slave
  // keeps its absolute step count (a slave's position is redefined into a cycle > 0).
  if (auto s = send("EM 0,0,0,0,0,0"); !s.ok()) return s;
  for (std::size_t k = 0; k < layout.points.size(); ++k) {
    const auto& p = layout.points[k];
    if (auto s = send(fmt::format("ET[{}]={},{},{},{},{},{}", k, p[0], p[1], p[2], p[3], p[4], p[5])); !s.ok()) return s;
  }
  return send("EB1");
}

DriveResult GalilControllerPort::prepare_master(const motion::CamMove& cam) {
  const auto& m = cam.master;
  if (auto s = send("DPM=0"); !s.ok()) return s;
  return send(fmt::format("SPM={};ACM={};DCM={};PAM={}", m.speed, m.acceleration, m.deceleration,
                          cam_layout(cam).master_end));
}

DriveResult GalilControllerPort::start_cam(double& started) { return start_timed("EG 0,0,0,0,0,0;BGM", started); }

DriveResult send_timed(const GalilSend& send, const std::string& line, double& time) {
  std::string text;
  if (auto s = send(line + ";MG TIME", &text); !s.ok()) return s;
  const auto v = protocol::parse_galil_numbers(text);
  if (!v || v->empty()) return {DriveStatus::rejected, "'" + line + ";MG TIME' answered '" + printable_reply(text) + "'"};
  time = v->back();
  return drive_ok();
}

std::uint16_t record_sample_of_time(double time) {
  return static_cast<std::uint16_t>(static_cast<std::int64_t>(std::floor(time)) & 0xffff);
}

DriveResult GalilControllerPort::start_timed(const std::string& line, double& started) {
  started = -1;
  if (!from_time_) return send(line);
  double time = 0;
  if (auto s = send_timed(send_, line, time); !s.ok()) return s;
  started = from_time_(time);
  return drive_ok();
}

DriveResult GalilControllerPort::master_moving(bool& moving) {
  std::string text;
  if (auto s = send("MG _BGM", &text); !s.ok()) return s;
  // Only 0 or 1 is an answer: anything else taken for "stopped" would end a cam move
  // early on the strength of a garbled reply.
  const auto v = protocol::parse_galil_numbers(text);
  if (!v || v->size() != 1 || ((*v)[0] != 0 && (*v)[0] != 1))
    return {DriveStatus::rejected, "MG _BGM answered '" + printable_reply(text) + "': expected 0 or 1"};
  moving = (*v)[0] == 1;
  return drive_ok();
}

DriveResult GalilControllerPort::master_position(std::int64_t& counts) {
  std::string text;
  if (auto s = send("MG _TPM", &text); !s.ok()) return s;
  const auto here = protocol::parse_galil_numbers(text);
  if (!here || here->empty()) return {DriveStatus::rejected, "MG _TPM answered '" + printable_reply(text) + "'"};
  counts = static_cast<std::int64_t>(std::llround((*here)[0]));
  return drive_ok();
}

DriveResult GalilControllerPort::disengage_cam(std::int64_t master_counts) {
  return send(fmt::format("EQ {0},{0},{0},{0},{0},{0}", master_counts));
}

DriveResult GalilControllerPort::disable_cam() { return send("EB0"); }

DriveResult GalilControllerPort::clear_pvt() {
  for (int i = 0; i < 6; ++i)
    if (auto s = send(fmt::format("PV{}=0,0,-1", kPortAxisLetters[i])); !s.ok()) return s;
  return drive_ok();
}

DriveResult GalilControllerPort::pvt_executed(std::array<std::size_t, 6>& segments) {
  std::string text;
  if (auto s = send("MG _BTA,_BTB,_BTC,_BTD,_BTE,_BTF", &text); !s.ok()) return s;
  const auto executed = protocol::parse_galil_numbers(text);
  if (!executed || executed->size() != 6) return {DriveStatus::rejected, "MG _BT answered '" + printable_reply(text) + "'"};
  for (std::size_t i = 0; i < 6; ++i) segments[i] = static_cast<std::size_t>((*executed)[i]);
  return drive_ok();
}

DriveResult GalilControllerPort::send_pvt(int leg, const motion::PvtSegment& seg) {
  return send(fmt::format("PV{}={},{},{}", kPortAxisLetters[leg], seg.delta_steps, seg.end_velocity_steps_s, seg.samples));
}

DriveResult GalilControllerPort::end_pvt(int leg) { return send(fmt::format("PV{}=0,0,0", kPortAxisLetters[leg])); }

DriveResult GalilControllerPort::begin_pvt(double& started) {
  return start_timed(pvt_start_commands_.empty() ? std::string("BT ABCDEF") : "BT ABCDEF;" + pvt_start_commands_, started);
}

DriveResult GalilControllerPort::stop_master() { return send("STM"); }

DriveResult GalilControllerPort::stop_all() { return send("ST ABCDEFM"); }

DriveResult GalilControllerPort::stop_all_braking(const motion::LegSteps& d) {
  if (auto s = send(fmt::format("DC {},{},{},{},{},{}", d[0], d[1], d[2], d[3], d[4], d[5])); !s.ok()) return s;
  return stop_all();
}

}  // namespace hexapod::dev
