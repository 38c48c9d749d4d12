#pragma once
// What retarget_bench needs around one daemon: hexapodd (on its simulator, or on a
// galil-sim of its own) started as a process from a given build, two clients over the
// real protocol, the data recorder's rows, and the mapping from the wall clock (when a
// client wrote) to the drive's clock (when the recorder's rows were sampled).
#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <csignal>
#include <fstream>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "../tests/integration/process.hpp"

namespace hexapod::bench {

using json = nlohmann::json;
using Pose6 = std::array<double, 6>;  // x, y, z (mm), theta, phi, psi (deg)

constexpr double kPi = 3.14159265358979323846;
constexpr const char* kAxisNames[6] = {"x", "y", "z", "theta", "phi", "psi"};

inline double wall_now() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}
inline void sleep_s(double s) {
  if (s > 0) std::this_thread::sleep_for(std::chrono::duration<double>(s));
}

// Each axis' resolution from the hexapod file (config/m3.json), in protocol units.
inline Pose6 axis_resolutions(const std::string& hexapod_file) {
  const json c = json::parse(std::ifstream(hexapod_file));
  Pose6 r{};
  for (std::size_t a = 0; a < 6; ++a) {
    const json& axis = c.at("axes").at(kAxisNames[a]);
    r[a] = a < 3 ? axis.at("resolution_um").get<double>() * 1e-3 : axis.at("resolution_urad").get<double>() * 1e-6 * 180 / kPi;
  }
  return r;
}

// The largest |a - b| over the axes, in resolutions.
inline double difference_in_resolutions(const Pose6& a, const Pose6& b, const Pose6& resolution) {
  double worst = 0;
  for (std::size_t i = 0; i < 6; ++i) worst = std::max(worst, std::abs(a[i] - b[i]) / resolution[i]);
  return worst;
}

// One recorder row: RecordedData's columns time, plan_time, x..psi, x_set..psi_set.
struct Row {
  double time = 0;                   // s, drive clock, when the legs were read
  std::optional<double> plan_time;   // s into the running plan; none at rest
  Pose6 pose{};                      // the estimate (encoders), user frame
  Pose6 set{};                       // the plan's reference (at rest: the set point)
  std::array<double, 6> legs{};      // mm, leg deltas from the encoders
};

// The drive-clock time of the first row at or after `from` where some leg's encoder has
// moved from where it stood before `from` (by one count, 0.1 um, or more): the drive's
// first motion, without any clock of the plan's. NaN when no leg moved.
inline double first_leg_motion(const std::vector<Row>& rows, double from) {
  std::optional<std::array<double, 6>> rest;
  for (const Row& r : rows) {
    if (r.time < from || !rest) {
      rest = r.legs;
      if (r.time < from) continue;
    }
    for (std::size_t i = 0; i < 6; ++i)
      if (std::abs(r.legs[i] - (*rest)[i]) > 0.5e-4) return r.time;
  }
  return std::nan("");
}

// The drive-clock time z first reaches `level` (mm) after `from`, linear between rows;
// NaN when it does not.
inline double z_crossing(const std::vector<Row>& rows, double level, double from) {
  for (std::size_t k = 1; k < rows.size(); ++k) {
    const Row& a = rows[k - 1];
    const Row& b = rows[k];
    if (b.time < from || b.pose[2] < level || a.pose[2] >= level) continue;
    return a.time + (b.time - a.time) * (level - a.pose[2]) / (b.pose[2] - a.pose[2]);
  }
  return std::nan("");
}

// The largest distance of the rows' poses from `time` on from the straight line through
// `start` and `target`, axis by axis, in resolutions (the line in resolution units).
inline double largest_off_line(const std::vector<Row>& rows, double from, const Pose6& start, const Pose6& target,
                               const Pose6& resolution) {
  Pose6 u{};
  double length = 0;
  for (std::size_t i = 0; i < 6; ++i) {
    u[i] = (target[i] - start[i]) / resolution[i];
    length += u[i] * u[i];
  }
  length = std::sqrt(length);
  if (length == 0) return 0;
  for (double& c : u) c /= length;
  double worst = 0;
  for (const Row& r : rows) {
    if (r.time < from) continue;
    Pose6 d{};
    double along = 0;
    for (std::size_t i = 0; i < 6; ++i) {
      d[i] = (r.pose[i] - start[i]) / resolution[i];
      along += d[i] * u[i];
    }
    along = std::clamp(along, 0.0, length);
    for (std::size_t i = 0; i < 6; ++i) worst = std::max(worst, std::abs(d[i] - along * u[i]));
  }
  return worst;
}

// The pose (or reference) of `rows` at `t` s after `start` (drive clock), linear between
// rows; the first row's before them, the last row's after them.
inline Pose6 pose_into_move(const std::vector<Row>& rows, double start, double t, bool reference) {
  const auto at = [&](const Row& r) { return reference ? r.set : r.pose; };
  const double when = start + t;
  auto after = std::lower_bound(rows.begin(), rows.end(), when, [](const Row& r, double v) { return r.time < v; });
  if (after == rows.begin()) return at(rows.front());
  if (after == rows.end()) return at(rows.back());
  const Row& b = *after;
  const Row& a = *(after - 1);
  const double f = b.time > a.time ? (when - a.time) / (b.time - a.time) : 1.0;
  Pose6 out{};
  for (std::size_t i = 0; i < 6; ++i) out[i] = at(a)[i] + f * (at(b)[i] - at(a)[i]);
  return out;
}

// The programs of one build: its hexapodd and its galil-sim.
struct Build {
  std::string label;     // for the report
  std::string hexapodd;  // path
  std::string galil_sim; // path
};

// One hexapodd (and, on the Galil drive, its galil-sim), two clients.
class Rig {
 public:
  // Starts the processes; false with `error` set when either did not come up.
  bool start(const Build& build, bool galil, const std::string& dir, std::string& error) {
    std::vector<std::string> args = {"--config", HEXAPOD_SOURCE_DIR "/config/hexapodd.json", "--port", "0",
                                     "--state-dir", dir, "--log-level", "warn", "--time-scale", "1"};
    if (galil) {
      sim_ = std::make_unique<test::ChildProcess>(
          build.galil_sim,
          std::vector<std::string>{"--config", HEXAPOD_SOURCE_DIR "/config/m3.json", "--port", "0", "--control-port",
                                   "0", "--start-homed", "--time-scale", "1"},
          dir + "/galil-sim.log");
      const auto port = test::listening_port(*sim_, std::chrono::milliseconds(10000));
      if (!port) {
        error = "galil-sim did not print its port (see " + dir + "/galil-sim.log)";
        return false;
      }
      args.insert(args.end(), {"--drive", "galil:127.0.0.1:" + std::to_string(*port)});
    }
    daemon_ = std::make_unique<test::ChildProcess>(build.hexapodd, args, dir + "/hexapodd.log");
    const auto port = test::listening_port(*daemon_, std::chrono::milliseconds(20000));
    if (!port || !writer.connect(*port) || !second.connect(*port)) {
      error = "hexapodd did not start (see " + dir + "/hexapodd.log)";
      return false;
    }
    return true;
  }

  ~Rig() {
    writer.close();
    second.close();
    if (daemon_) {
      daemon_->signal(SIGTERM);
      daemon_->wait(std::chrono::milliseconds(5000));
    }
    if (sim_) {
      sim_->signal(SIGTERM);
      sim_->wait(std::chrono::milliseconds(5000));
    }
  }

  static json ask(test::LineClient& c, const json& request, double timeout_s = 10) {
    const auto line = c.request(request.dump(), std::chrono::milliseconds(static_cast<int>(timeout_s * 1000)));
    if (!line) return json{{"ok", false}, {"error", {{"reason", "NO_REPLY"}, {"desc", "no reply from hexapodd"}}}};
    json j = json::parse(*line, nullptr, false);
    if (j.is_discarded()) return json{{"ok", false}, {"error", {{"reason", "NOT_JSON"}, {"desc", *line}}}};
    return j;
  }
  json ask(const json& request, double timeout_s = 10) { return ask(writer, request, timeout_s); }
  json command(const std::string& name, const json& arg = nullptr) {
    json r{{"op", "command"}, {"name", name}};
    if (!arg.is_null()) r["arg"] = arg;
    return ask(r);
  }
  static json write_request(const std::string& attr, double value) {
    return json{{"op", "write"}, {"attr", attr}, {"value", value}};
  }
  json read_value(const std::string& attr) {
    const json r = ask({{"op", "read"}, {"attrs", {attr}}});
    return r.value("ok", false) ? r["values"][attr]["value"] : json();
  }
  std::string state() {
    const json s = read_value("State");
    return s.is_string() ? s.get<std::string>() : "?";
  }
  std::optional<Pose6> position() {
    const json p = read_value("position");
    if (!p.is_array() || p.size() != 6) return std::nullopt;
    Pose6 out{};
    for (std::size_t a = 0; a < 6; ++a) out[a] = p[a].get<double>();
    return out;
  }

  // Polls State every millisecond until it is neither MOVING nor INIT (at most
  // `limit_s`); the wall-clock time it was first seen so, NaN on timeout.
  double wait_at_rest(double limit_s = 30) {
    const double deadline = wall_now() + limit_s;
    while (wall_now() < deadline) {
      const std::string s = state();
      const double now = wall_now();
      if (s != "MOVING" && s != "INIT" && s != "?") return now;
      sleep_s(0.001);
    }
    return std::nan("");
  }

  // Moves to `axes` ({axis: value}) with MoveTo and waits for the end; false when refused.
  bool move_to(const json& axes) {
    const json r = command("MoveTo", axes);
    if (!r.value("ok", false)) return false;
    return !std::isnan(wait_at_rest());
  }

  // Clears the recorder and records from now on.
  bool record_afresh() { return command("Record", {{"on", true}, {"clear", true}}).value("ok", false); }

  // Wall clock minus drive clock (s): the estimate's wall-clock sample time (position's
  // `time`) against the recorder's newest row (the same estimate, on the drive's clock),
  // read together; the median of `samples` reads, so that a read that straddled the
  // next estimate (one estimate period off) does not count. Needs the recorder on.
  double wall_minus_drive(int samples = 3) {
    std::vector<double> offsets;
    for (int k = 0; k < samples; ++k) {
      const json r = ask({{"op", "read"}, {"attrs", {"position", "recorder"}}});
      if (!r.value("ok", false)) continue;
      const json& newest = r["values"]["recorder"]["value"]["newest"];
      if (!newest.is_number()) continue;
      offsets.push_back(r["values"]["position"]["time"].get<double>() - newest.get<double>());
    }
    if (offsets.empty()) return std::nan("");
    std::sort(offsets.begin(), offsets.end());
    return offsets[offsets.size() / 2];
  }

  // The recorder's rows from drive time `from` on, every one (in as many calls as needed).
  std::vector<Row> rows_since(double from) {
    std::vector<Row> rows;
    json next = from;
    for (int calls = 0; calls < 20 && next.is_number(); ++calls) {
      const json r = command("RecordedData", {{"from", next}});
      if (!r.value("ok", false)) break;
      for (const json& row : r["result"]["rows"]) {
        Row out;
        out.time = row[0].get<double>();
        if (row[1].is_number()) out.plan_time = row[1].get<double>();
        for (std::size_t a = 0; a < 6; ++a) {
          out.pose[a] = row[2 + a].get<double>();
          out.set[a] = row[8 + a].get<double>();
          out.legs[a] = row[14 + a].get<double>();
        }
        rows.push_back(out);
      }
      next = r["result"]["next"];
    }
    return rows;
  }

  test::LineClient writer;  // every request unless said otherwise
  test::LineClient second;  // a second client: the other motor of a group

 private:
  std::unique_ptr<test::ChildProcess> sim_;
  std::unique_ptr<test::ChildProcess> daemon_;
};

}  // namespace hexapod::bench
