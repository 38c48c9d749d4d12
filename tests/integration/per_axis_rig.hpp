#pragma once
// Issue 26 (per-axis motor clients) over the real protocol: hexapodd as a process, on its
// built-in simulator or on galil-sim (a process of its own), both in real time on
// loopback; the plant's true pose (the simulator's `sim_true_position`, galil-sim's
// control port `truth`) and the data recorder (`Record`, `RecordedData`) to judge the
// path. The checks that read the recorder are here, so that both drives are judged alike.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <fstream>
#include <ostream>
#include <cmath>
#include <string>
#include <vector>

#include "galil_sim_process.hpp"

namespace hexapod::test {

using Pose6 = std::array<double, 6>;  // x y z (mm), theta phi psi (deg), user frame
using Clock = std::chrono::steady_clock;

enum class PerAxisDrive { sim, galil };
inline const char* to_string(PerAxisDrive d) { return d == PerAxisDrive::sim ? "sim" : "galil"; }
inline void PrintTo(PerAxisDrive d, std::ostream* out) { *out << to_string(d); }  // gtest's test names

inline const std::array<std::string, 6> kAxes = {"x", "y", "z", "theta", "phi", "psi"};

struct PerAxisRig {
  PerAxisDrive drive;
  std::string dir;
  std::unique_ptr<GalilSimProcess> galil;  // galil only
  std::unique_ptr<Daemon> daemon;

  // Both in real time (time scale 1), so that "2 ms apart" and "at half its duration"
  // mean what they say on the drive's clock too. `stroke_mm` > 0: the daemon's hexapod
  // has legs of that stroke (+-) instead of M3's 47.3 mm, so that the angles' reach
  // depends on the pose near home (galil-sim keeps M3's: the daemon's limits are the tighter).
  PerAxisRig(const std::string& name, PerAxisDrive which, double stroke_mm = 0) : drive(which) {
    const std::string full = name + "_" + to_string(which);
    dir = scratch_dir(full);
    std::vector<std::string> extra;
    if (drive == PerAxisDrive::galil) {
      galil = std::make_unique<GalilSimProcess>(dir + "/galil-sim.log");
      extra = {"--drive", "galil:127.0.0.1:" + std::to_string(galil->port)};
    }
    if (stroke_mm > 0) {
      json hexapod = json::parse(std::ifstream(source_path("config/m3.json")));
      hexapod["legs"]["stroke_min_mm"] = std::vector<double>(6, -stroke_mm);
      hexapod["legs"]["stroke_max_mm"] = std::vector<double>(6, stroke_mm);
      std::ofstream(dir + "/m3_short_legs.json") << hexapod.dump(2);
      json daemon_config = json::parse(std::ifstream(source_path("config/hexapodd.json")));
      daemon_config["devices"][0]["hexapod"] = dir + "/m3_short_legs.json";
      std::ofstream(dir + "/hexapodd.json") << daemon_config.dump(2);
      extra.insert(extra.end(), {"--config", dir + "/hexapodd.json"});
    }
    daemon = std::make_unique<Daemon>(full + "_daemon", extra, 1.0);
  }

  LineClient client() { return daemon->client(); }

  // The plant's true pose; NaN when it cannot be read.
  Pose6 truth(LineClient& c) const {
    Pose6 p;
    p.fill(std::nan(""));
    if (drive == PerAxisDrive::galil) {
      if (auto t = galil->truth()) p = t->pose;
      return p;
    }
    const json r = ask(c, {{"id", 950}, {"op", "read"}, {"attrs", {"sim_true_position"}}});
    if (!r.value("ok", false)) return p;
    for (int a = 0; a < 6; ++a) p[a] = r["values"]["sim_true_position"]["value"][a].get<double>();
    return p;
  }
};

inline json command(LineClient& c, const std::string& name, json arg = nullptr,
                    std::chrono::milliseconds timeout = std::chrono::milliseconds(10000)) {
  json request = {{"id", 960}, {"op", "command"}, {"name", name}};
  if (!arg.is_null()) request["arg"] = std::move(arg);
  return ask(c, request, timeout);
}

inline json write(LineClient& c, const std::string& attr, json value) {
  return ask(c, {{"id", 961}, {"op", "write"}, {"attr", attr}, {"value", std::move(value)}});
}

// The readings ({value, w_value, quality, time}) of `attrs`; an empty object on error.
inline json readings(LineClient& c, const std::vector<std::string>& attrs) {
  const json r = ask(c, {{"id", 962}, {"op", "read"}, {"attrs", attrs}});
  EXPECT_TRUE(r.value("ok", false)) << r.dump();
  return r.value("ok", false) ? r["values"] : json::object();
}

inline Pose6 pose_of(const json& v) {
  Pose6 p;
  p.fill(std::nan(""));
  if (v.is_array() && v.size() == 6)
    for (int a = 0; a < 6; ++a) p[a] = v[a].is_number() ? v[a].get<double>() : std::nan("");
  return p;
}

inline Pose6 position(LineClient& c) { return pose_of(readings(c, {"position"})["position"]["value"]); }
inline Pose6 set_point(LineClient& c) { return pose_of(readings(c, {"position"})["position"]["w_value"]); }
inline std::string status_of(LineClient& c) { return readings(c, {"Status"})["Status"]["value"].get<std::string>(); }
inline json supervisor(LineClient& c) { return readings(c, {"diagnostics"})["diagnostics"]["value"]["supervisor"]; }
inline int supervisor_count(LineClient& c, const std::string& counter) {
  const json s = supervisor(c);
  return s.contains(counter) && s[counter].is_number() ? s[counter].get<int>() : -1;
}

// The static (end of move) or dynamic (during a move) thresholds, attribute
// `thresholds`, in mm and deg.
inline Pose6 thresholds_of(LineClient& c, const std::string& which) {
  const json t = readings(c, {"thresholds"})["thresholds"]["value"][which]["pose_um_urad"];
  Pose6 out;
  for (int a = 0; a < 6; ++a) out[a] = t[a].get<double>() * (a < 3 ? 1e-3 : 1e-6 * 180 / M_PI);
  return out;
}
inline Pose6 static_thresholds(LineClient& c) { return thresholds_of(c, "static"); }
// The dynamic leg threshold (mm): how far a leg may lag or lead its reference in a move.
inline double dynamic_leg_threshold(LineClient& c) {
  return readings(c, {"thresholds"})["thresholds"]["value"]["dynamic"]["leg_um"].get<double>() * 1e-3;
}
inline Pose6 dynamic_thresholds(LineClient& c) { return thresholds_of(c, "dynamic"); }

// The legs' acceleration limit (mm/s^2), the device attribute `acceleration`.
inline double acceleration_limit(LineClient& c) { return readings(c, {"acceleration"})["acceleration"]["value"].get<double>(); }

inline std::string pose_text(const Pose6& p) {
  std::string s = "(";
  for (int a = 0; a < 6; ++a) s += (a ? ", " : "") + std::to_string(p[a]);
  return s + ")";
}

// Every axis of `got` within `tolerance` of `want`; the first that is not, else "".
inline std::string off_by_more(const Pose6& got, const Pose6& want, const Pose6& tolerance) {
  for (int a = 0; a < 6; ++a)
    if (!(std::abs(got[a] - want[a]) <= tolerance[a]))
      return kAxes[a] + " = " + std::to_string(got[a]) + ", wanted " + std::to_string(want[a]) + " +- " +
             std::to_string(tolerance[a]) + " in " + pose_text(got);
  return "";
}

inline Pose6 with(Pose6 p, int axis, double value) {
  p[axis] = value;
  return p;
}

// The recorder's rows (RecordedData, paged by `next`), by column.
struct RecordedRow {
  double time = 0;          // s, drive clock
  double plan_time = -1;    // s into the running plan; -1 at rest
  Pose6 axes{};             // estimate, user frame (mm, deg)
  Pose6 set_axes{};         // the plan's reference
  std::array<double, 6> legs{};       // mm, encoders
  std::array<double, 6> reference{};  // mm, the commanded leg: encoder minus leg error
};

inline std::vector<RecordedRow> recorded_rows(LineClient& c) {
  std::vector<RecordedRow> out;
  json arg = json::object();
  for (int page = 0; page < 20; ++page) {
    const json r = command(c, "RecordedData", arg);
    EXPECT_TRUE(r.value("ok", false)) << r.dump().substr(0, 400);
    if (!r.value("ok", false)) return out;
    const json& result = r["result"];
    std::vector<std::string> columns = result["columns"].get<std::vector<std::string>>();
    auto column = [&](const std::string& name) {
      const auto it = std::find(columns.begin(), columns.end(), name);
      EXPECT_NE(it, columns.end()) << "RecordedData has no column " << name;
      return static_cast<std::size_t>(it - columns.begin());
    };
    const std::size_t t = column("time");
    const std::size_t pt = column("plan_time");
    std::array<std::size_t, 6> ax{}, set{}, leg{}, err{};
    for (int a = 0; a < 6; ++a) {
      ax[a] = column(kAxes[a]);
      set[a] = column(kAxes[a] + "_set");
      leg[a] = column("leg" + std::to_string(a + 1));
      err[a] = column("leg" + std::to_string(a + 1) + "_error");
    }
    auto number = [](const json& v) { return v.is_number() ? v.get<double>() : std::nan(""); };
    for (const json& row : result["rows"]) {
      RecordedRow r;
      r.time = number(row[t]);
      r.plan_time = number(row[pt]);
      for (int a = 0; a < 6; ++a) {
        r.axes[a] = number(row[ax[a]]);
        r.set_axes[a] = number(row[set[a]]);
        r.legs[a] = number(row[leg[a]]);
        r.reference[a] = r.legs[a] - number(row[err[a]]);
      }
      out.push_back(r);
    }
    if (result["next"].is_null()) break;
    arg = {{"from", result["next"]}};
  }
  return out;
}

// How far `p` lies off the segment from `a` to `b`, in units of `scale` per axis (the
// worst axis), measured from the closest point of the segment in those units: lag along
// the line does not count, leaving it (or passing its ends) does.
inline double off_segment(const Pose6& p, const Pose6& a, const Pose6& b, const Pose6& scale) {
  double along = 0, length2 = 0;
  for (int k = 0; k < 6; ++k) {
    const double d = (b[k] - a[k]) / scale[k];
    along += (p[k] - a[k]) / scale[k] * d;
    length2 += d * d;
  }
  const double s = length2 > 0 ? std::clamp(along / length2, 0.0, 1.0) : 0.0;
  double worst = 0;
  for (int k = 0; k < 6; ++k) worst = std::max(worst, std::abs(p[k] - (a[k] + s * (b[k] - a[k]))) / scale[k]);
  return worst;
}

struct OffLine {
  double worst = 0;  // in static thresholds
  std::size_t row = 0;
  std::size_t rows = 0;
};

// The worst row of `rows` off the segment a..b, by its estimate or by its reference.
inline OffLine worst_off_line(const std::vector<RecordedRow>& rows, const Pose6& a, const Pose6& b,
                              const Pose6& thresholds, bool reference) {
  OffLine out;
  out.rows = rows.size();
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const double off = off_segment(reference ? rows[i].set_axes : rows[i].axes, a, b, thresholds);
    if (!(off <= out.worst)) out.worst = off, out.row = i;
  }
  return out;
}

struct PeakAcceleration {
  double value = 0;   // mm/s^2
  int leg = -1;       // 0..5
  double time = 0;    // s, drive clock, of the middle sample
};

// The legs' largest acceleration by second differences of the commanded legs
// (reference) or of the encoders, over samples `span` seconds apart on each side (by
// their recorded times, so that the simulator's 1 kHz rows and galil-sim's 512 Hz ones
// are judged alike). A velocity step dv reads about dv / span; a position step d (a
// sub-micrometre take-up) only d / span^2. The reference is judged within one plan (its
// plan time running on through the three samples): a new plan's reference starts where
// the encoders stand, a few um from where the last one's braking model left it, while
// the motor commands (and the encoders, judged across) go on without a step.
inline PeakAcceleration peak_leg_acceleration(const std::vector<RecordedRow>& rows, double span, bool reference) {
  PeakAcceleration out;
  std::size_t before = 0, after = 0;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    if (rows.front().time > rows[i].time - span) continue;  // not yet `span` into the rows
    while (before + 1 < rows.size() && rows[before + 1].time <= rows[i].time - span) ++before;
    while (after < rows.size() && rows[after].time < rows[i].time + span) ++after;
    if (after >= rows.size()) break;
    const RecordedRow& r0 = rows[before];
    const RecordedRow& r1 = rows[i];
    const RecordedRow& r2 = rows[after];
    if (reference && !(r0.plan_time >= 0 && r0.plan_time <= r1.plan_time && r1.plan_time <= r2.plan_time)) continue;
    const double dt1 = r1.time - r0.time, dt2 = r2.time - r1.time;
    const auto& l0 = reference ? r0.reference : r0.legs;
    const auto& l1 = reference ? r1.reference : r1.legs;
    const auto& l2 = reference ? r2.reference : r2.legs;
    for (int k = 0; k < 6; ++k) {
      const double acc = 2 * ((l2[k] - l1[k]) / dt2 - (l1[k] - l0[k]) / dt1) / (dt1 + dt2);
      if (!(std::abs(acc) <= out.value)) out.value = std::abs(acc), out.leg = k, out.time = r1.time;
    }
  }
  return out;
}

struct WorstLegError {
  double value = 0;  // mm, |encoder - reference|
  int leg = -1;
  std::size_t row = 0;
};

// The largest leg error (encoder minus the plan's reference) in the rows.
inline WorstLegError worst_leg_error(const std::vector<RecordedRow>& rows) {
  WorstLegError out;
  for (std::size_t i = 0; i < rows.size(); ++i)
    for (int k = 0; k < 6; ++k) {
      const double e = std::abs(rows[i].legs[k] - rows[i].reference[k]);
      if (!(e <= out.value)) out.value = e, out.leg = k, out.row = i;
    }
  return out;
}

// Waits (bounded) until the state leaves MOVING; the state.
inline std::string wait_done(LineClient& c, std::chrono::milliseconds limit = std::chrono::milliseconds(20000)) {
  return wait_not_moving(c, limit);
}

inline void sleep_s(double s) { std::this_thread::sleep_for(std::chrono::duration<double>(std::max(0.0, s))); }

}  // namespace hexapod::test
