// Fly scans and the data recorder on the real daemon over the simulator, through the
// protocol, as issue 18's "Done means" states them: z from 0.1 to 0.6 mm in 40 intervals
// of 0.05 s gives 41 rows on the line within 1 um, 0.05 s apart within 1 ms; the cruise's
// speed ripple is within 1 % and it stays on the line within one resolution.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "daemon_fixture.hpp"

namespace hexapod::test {
namespace {

json command(LineClient& c, const std::string& name, const json& arg = nullptr) {
  json request{{"id", 10}, {"op", "command"}, {"name", name}};
  if (!arg.is_null()) request["arg"] = arg;
  return ask(c, request);
}

json read_json(LineClient& c, const std::string& attr) {
  json r = ask(c, {{"id", 11}, {"op", "read"}, {"attrs", {attr}}});
  return r.value("ok", false) ? r["values"][attr]["value"] : json(nullptr);
}

const json kScan{{"axes", {{"z", {0.1, 0.6}}}}, {"intervals", 40}, {"time", 0.05}};

// A simulator at x5: the recorder's rows are 5 ms of controller time apart.
constexpr double kTimeScale = 5.0;

TEST(FlyScan, FortyIntervalsOfZOnTheLineAtConstantSpeed) {
  Daemon daemon("fly_scan_z", {}, kTimeScale);
  LineClient c = daemon.client();
  json r = command(c, "FlyScan", kScan);
  ASSERT_TRUE(r.value("ok", false)) << r.dump();
  EXPECT_GT(r["result"]["run_up"]["z"].get<double>(), 0);
  EXPECT_EQ(wait_not_moving(c), "ON");
  const json scan = read_json(c, "fly_scan");
  ASSERT_EQ(scan["state"], "done") << scan.dump();
  const json& rows = scan["rows"];
  ASSERT_EQ(rows.size(), 41u) << scan.dump();
  const auto& columns = scan["columns"];
  ASSERT_EQ(columns[0], "time");
  ASSERT_EQ(columns[3], "z");
  // Seconds from the first trigger (docs/fly-scans.md): the first row reads 0, not the
  // first pulse's lateness against its planned time (it read 0.000649).
  EXPECT_EQ(rows[0][0].get<double>(), 0.0);
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const double nominal = 0.1 + 0.5 * double(k) / 40;
    EXPECT_NEAR(rows[k][3].get<double>(), nominal, 1e-3) << "trigger " << k;  // 1 um
    if (k > 0) {
      EXPECT_NEAR(rows[k][0].get<double>() - rows[k - 1][0].get<double>(), 0.05, 1e-3) << "trigger " << k;
    }
    for (int a : {1, 2}) EXPECT_NEAR(rows[k][a].get<double>(), 0, 1e-3) << "x, y at trigger " << k;
  }

  // The recorder's rows between the first and the last trigger: speed in windows of
  // five intervals within 1 % of 0.25 mm/s, every other axis within one resolution.
  const json recorded = scan["recorded"];
  json data = command(c, "RecordedData", {{"from", recorded["from"]}, {"to", recorded["to"]}});
  ASSERT_TRUE(data.value("ok", false)) << data.dump();
  const json& table = data["result"]["rows"];
  ASSERT_GT(table.size(), 100u);
  // plan_time (column 1) and z (column 4); the cruise lies between the first and last trigger.
  std::vector<std::pair<double, json>> cruise;
  const double first_z = 0.1, last_z = 0.6;
  for (const auto& row : table) {
    if (row[1].is_null()) continue;
    const double z = row[4].get<double>();
    if (z >= first_z && z <= last_z) cruise.emplace_back(row[0].get<double>(), row);
  }
  ASSERT_GT(cruise.size(), 50u);
  const double window = 0.25;  // s of controller time
  std::size_t windows = 0;
  for (std::size_t i = 0; i < cruise.size(); ++i) {
    for (std::size_t j = i + 1; j < cruise.size(); ++j) {
      const double dt = cruise[j].first - cruise[i].first;
      if (dt < window) continue;
      const double v = (cruise[j].second[4].get<double>() - cruise[i].second[4].get<double>()) / dt;
      EXPECT_NEAR(v, 0.25, 0.0025) << "speed from t=" << cruise[i].first << " over " << dt << " s";
      ++windows;
      i = j;
      break;
    }
  }
  EXPECT_GE(windows, 5u);
  const double resolution[6] = {1e-3, 1e-3, 1e-3, 1e-3 * 180 / M_PI * 1e-3, 0.5e-6 * 180 / M_PI, 0.5e-6 * 180 / M_PI};
  for (const auto& [t, row] : cruise) {
    for (int a : {0, 1, 3, 4, 5}) {
      EXPECT_LE(std::abs(row[2 + a].get<double>()), resolution[a] + 1e-12) << "axis " << a << " at t=" << t;
    }
  }
}

TEST(FlyScan, AtWallClockSpeedRightAfterStartUpEveryTriggerHasItsPoseOnTheLine) {
  // At x1 the approach often ends in the reading that starts the line: that reading's
  // row belongs to the approach's plan, at the same drive time as the line's start,
  // and must not be read as the line's (it once left the first 4 triggers without a pose).
  Daemon daemon("fly_scan_x1", {}, 1.0);
  LineClient c = daemon.client();
  json r = command(c, "FlyScan", kScan);
  ASSERT_TRUE(r.value("ok", false)) << r.dump();
  EXPECT_EQ(wait_not_moving(c), "ON");
  const json scan = read_json(c, "fly_scan");
  ASSERT_EQ(scan["state"], "done") << scan.dump();
  EXPECT_EQ(scan["message"].get<std::string>().find("not in the recorder"), std::string::npos) << scan["message"];
  const json& rows = scan["rows"];
  ASSERT_EQ(rows.size(), 41u) << scan.dump();
  for (std::size_t k = 0; k < rows.size(); ++k) {
    ASSERT_TRUE(rows[k][3].is_number()) << "trigger " << k + 1 << " has no pose: " << scan["message"];
    EXPECT_NEAR(rows[k][3].get<double>(), 0.1 + 0.5 * double(k) / 40, 1e-3) << "trigger " << k + 1;
  }
}

TEST(FlyScan, ARunUpOutsideTheWorkspaceIsRefusedAndNothingMoves) {
  Daemon daemon("fly_scan_refused", {}, kTimeScale);
  LineClient c = daemon.client();
  const double z_before = read_value(c, "z");
  // z ends at 39.99 mm, its run-down beyond the axis' 40 mm.
  json r = command(c, "FlyScan", {{"axes", {{"z", {39.0, 39.99}}}}, {"intervals", 40}, {"time", 0.05}});
  ASSERT_FALSE(r.value("ok", true)) << r.dump();
  EXPECT_EQ(r["error"]["reason"], "OUT_OF_RANGE");
  EXPECT_NE(r["error"]["desc"].get<std::string>().find("run-down"), std::string::npos) << r.dump();
  EXPECT_EQ(state_of(c), "ON");
  EXPECT_NEAR(read_value(c, "z"), z_before, 1e-4);
  // Bad fields are named.
  r = command(c, "FlyScan", {{"axes", {{"q", {0, 1}}}}, {"intervals", 4}, {"time", 0.05}});
  EXPECT_NE(r["error"]["desc"].get<std::string>().find("'q' is not an axis"), std::string::npos) << r.dump();
  r = command(c, "FlyScan", {{"axes", {{"z", {0, 1}}}}, {"intervals", 4}, {"time", 0.05}, {"speed", 3}});
  EXPECT_NE(r["error"]["desc"].get<std::string>().find("'speed'"), std::string::npos) << r.dump();
}

TEST(FlyScan, StopDuringTheLineStopsOnTheLine) {
  Daemon daemon("fly_scan_stop", {}, 1.0);
  LineClient c = daemon.client();
  json r = command(c, "FlyScan", {{"axes", {{"z", {0.1, 0.6}}, {"x", {0.0, 0.3}}}}, {"intervals", 40}, {"time", 0.05}});
  ASSERT_TRUE(r.value("ok", false)) << r.dump();
  // Bounded wait for the line to run (its Status counts triggers).
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (std::chrono::steady_clock::now() < deadline) {
    json s = ask(c, {{"id", 12}, {"op", "read"}, {"attrs", {"Status"}}});
    const std::string status = s["values"]["Status"]["value"].get<std::string>();
    if (status.find("trigger 1") != std::string::npos) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  r = command(c, "Stop");
  ASSERT_TRUE(r.value("ok", false)) << r.dump();
  EXPECT_EQ(wait_not_moving(c), "ON");
  const json scan = read_json(c, "fly_scan");
  EXPECT_EQ(scan["state"], "stopped") << scan.dump();
  EXPECT_LT(scan["rows"].size(), 41u);
  // On the line x = 0.6 (z - 0.1) within the dynamic thresholds: where it stopped.
  const double x = read_value(c, "x"), z = read_value(c, "z");
  EXPECT_GT(z, 0.1);
  EXPECT_LT(z, 0.6);
  EXPECT_NEAR(x, 0.6 * (z - 0.1), 2e-3) << "x " << x << " z " << z;
}

// A trajectory through three points: one motion (no stop at the middle point), each
// point passed within the dynamic thresholds, as the move's report says.
TEST(Trajectory, ThroughThreePointsWithoutStopping) {
  Daemon daemon("trajectory", {}, kTimeScale);
  LineClient c = daemon.client();
  ASSERT_TRUE(command(c, "Record", {{"on", true}, {"clear", true}}).value("ok", false));
  const json points = json::array({{{"x", 0.2}, {"z", 0.1}}, {{"x", 0.0}, {"y", 0.2}, {"z", 0.2}}, {{"z", 0.3}}});
  json r = command(c, "Trajectory", {{"points", points}, {"speed", 0.5}});
  ASSERT_TRUE(r.value("ok", false)) << r.dump();
  const json vias = r["result"]["via_times_s"];
  ASSERT_EQ(vias.size(), 3u);
  EXPECT_EQ(wait_not_moving(c), "ON");
  const json move = read_json(c, "move");
  EXPECT_NE(move["result"].get<std::string>().find("move complete"), std::string::npos) << move.dump();
  const json thresholds = read_json(c, "thresholds")["dynamic"]["pose_um_urad"];
  const double resolution_um_urad[6] = {1, 1, 1, 1, 0.5, 0.5};  // config/m3.json
  ASSERT_EQ(move["via_points"].size(), 3u) << move.dump();
  for (const auto& via : move["via_points"]) {
    EXPECT_TRUE(via["passed"].get<bool>());
    for (int a = 0; a < 6; ++a) {
      EXPECT_LE(via["error_resolutions"][a].get<double>() * resolution_um_urad[a], thresholds[a].get<double>())
          << "axis " << a << " at t=" << via["time_s"];
    }
  }
  EXPECT_EQ(move["recoveries"], 0);
  std::printf("via points: %s\n", move["via_points"].dump().c_str());
  // No stop at the middle point: the platform's speed around it stays well above zero.
  json data = command(c, "RecordedData");
  const json& rows = data["result"]["rows"];
  const double middle = vias[0].get<double>();
  std::vector<std::pair<double, std::array<double, 3>>> near;
  for (const auto& row : rows) {
    if (row[1].is_null()) continue;
    const double t = row[1].get<double>();
    if (std::abs(t - middle) < 0.1) near.push_back({t, {row[2].get<double>(), row[3].get<double>(), row[4].get<double>()}});
  }
  ASSERT_GE(near.size(), 4u);
  for (std::size_t k = 1; k < near.size(); ++k) {
    const double dt = near[k].first - near[k - 1].first;
    if (dt < 0.004) continue;
    double d2 = 0;
    for (int a = 0; a < 3; ++a) d2 += std::pow(near[k].second[a] - near[k - 1].second[a], 2);
    EXPECT_GT(std::sqrt(d2) / dt, 0.05) << "mm/s near the middle point at t=" << near[k].first;
  }
  // The last point is where it ended.
  EXPECT_NEAR(read_value(c, "z"), 0.3, 2e-3);
  EXPECT_NEAR(read_value(c, "y"), 0.2, 2e-3);
  // Refusals name the point.
  r = command(c, "Trajectory", {{"points", json::array({{{"z", 0.1}}, {{"x", 30}}})}, {"speed", 0.5}});
  EXPECT_NE(r["error"]["desc"].get<std::string>().find("point 2"), std::string::npos) << r.dump();
  EXPECT_EQ(state_of(c), "ON");
}

// Issue 24, item 12: from (0, 0, 1) mm the C2 spline took the three points'
// path to y = -0.0948 mm (the points span 0..0.2), x = 0.2512 (0..0.2) and z = 0.0736
// (the lowest point 0.1). The recorded set point between two consecutive points stays
// within the interval they span; so does the estimate, within what the stepper plant
// adds (steps, counts, noise), and allowing for its lag behind the set point; with an
// overshoot_tolerance, within that.
constexpr double kEstimateLag_s = 0.2;  // s of plan time: more than the estimate lags by on the simulator

struct Beyond {
  double set_mm = 0, estimate_mm = 0;  // the largest, x, y, z
  double tracking_mm = 0;              // the largest |estimate - set point|, x, y, z
  int rows = 0;                        // rows between the first and the last point
};

// The recorded trajectory through `points` (one per via time) against the intervals of
// consecutive points, the first from where it started: the set point in the first row
// of the plan (the pose it planned from, within a static threshold of the one asked).
Beyond beyond_the_points(LineClient& c, const json& vias, const std::vector<std::array<double, 3>>& points) {
  Beyond out;
  const json data = command(c, "RecordedData");
  EXPECT_TRUE(data.value("ok", false)) << data.dump();
  std::vector<std::array<double, 3>> pose;
  for (const auto& row : data["result"]["rows"]) {
    if (row[1].is_null()) continue;
    if (pose.empty()) {
      pose.push_back({row[8].get<double>(), row[9].get<double>(), row[10].get<double>()});
      pose.insert(pose.end(), points.begin(), points.end());
    }
    const double t = row[1].get<double>();
    if (t > vias.back().get<double>()) continue;
    std::size_t k = 0;
    while (t > vias[k].get<double>()) ++k;  // between point k and point k + 1
    ++out.rows;
    // The estimate follows the set point some 50 ms late: just after a point it may
    // still be on the stretch before.
    const bool just_after = k > 0 && t - vias[k - 1].get<double>() < kEstimateLag_s;
    for (int a = 0; a < 3; ++a) {
      const auto interval = [&](std::size_t j) {
        return std::pair{std::min(pose[j][a], pose[j + 1][a]), std::max(pose[j][a], pose[j + 1][a])};
      };
      const auto beyond = [](double v, std::pair<double, double> i) {
        return std::max({0.0, v - i.second, i.first - v});
      };
      const auto [lo, hi] = interval(k);
      std::pair<double, double> either{lo, hi};
      if (just_after) either = {std::min(lo, interval(k - 1).first), std::max(hi, interval(k - 1).second)};
      out.set_mm = std::max(out.set_mm, beyond(row[8 + a].get<double>(), {lo, hi}));
      out.estimate_mm = std::max(out.estimate_mm, beyond(row[2 + a].get<double>(), either));
      out.tracking_mm = std::max(out.tracking_mm, std::abs(row[2 + a].get<double>() - row[8 + a].get<double>()));
    }
  }
  return out;
}

TEST(Trajectory, RecordedPathStaysWithinEachPairOfPoints) {
  Daemon daemon("trajectory_shape", {}, kTimeScale);
  LineClient c = daemon.client();
  ASSERT_TRUE(command(c, "MoveTo", {{"z", 1}}).value("ok", false));
  ASSERT_EQ(wait_not_moving(c), "ON");
  ASSERT_TRUE(command(c, "Record", {{"on", true}, {"clear", true}}).value("ok", false));
  const json points = json::array({{{"x", 0.2}, {"z", 0.1}}, {{"x", 0.0}, {"y", 0.2}, {"z", 0.2}}, {{"z", 0.3}}});
  json r = command(c, "Trajectory", {{"points", points}, {"speed", 0.5}});
  ASSERT_TRUE(r.value("ok", false)) << r.dump();
  const json vias = r["result"]["via_times_s"];  // plan times of points 1, 2, 3
  ASSERT_EQ(vias.size(), 3u);
  EXPECT_EQ(wait_not_moving(c), "ON");
  const double margin_mm = 3e-3;  // the estimate against the plan: steps, counts, noise
  const Beyond b = beyond_the_points(c, vias, {{0.2, 0, 0.1}, {0, 0.2, 0.2}, {0, 0.2, 0.3}});
  EXPECT_GT(b.rows, 100);
  EXPECT_LE(b.set_mm, 1e-9);
  EXPECT_LE(b.estimate_mm, margin_mm);
  std::printf(
      "%d rows: the set point at most %.3g mm beyond its points' interval, the estimate %.3g mm (tracking "
      "%.3g mm)\n",
      b.rows, b.set_mm, b.estimate_mm, b.tracking_mm);
  EXPECT_NEAR(read_value(c, "z"), 0.3, 2e-3);

  // A tolerance: refused below 0, naming the field; else the path passes the points by
  // no more than it (here back from (0, 0.2, 0.3) through the same points).
  r = command(c, "Trajectory", {{"points", points}, {"speed", 0.5}, {"overshoot_tolerance", -0.01}});
  EXPECT_FALSE(r.value("ok", true));
  EXPECT_NE(r.dump().find("overshoot_tolerance"), std::string::npos) << r.dump();
  EXPECT_EQ(state_of(c), "ON");
  ASSERT_TRUE(command(c, "Record", {{"on", true}, {"clear", true}}).value("ok", false));
  const double tolerance_mm = 0.005;  // the C2 spline would pass a point by 0.0126 mm here
  r = command(c, "Trajectory", {{"points", points}, {"speed", 0.5}, {"overshoot_tolerance", tolerance_mm}});
  ASSERT_TRUE(r.value("ok", false)) << r.dump();
  EXPECT_EQ(wait_not_moving(c), "ON");
  const Beyond t = beyond_the_points(c, r["result"]["via_times_s"], {{0.2, 0, 0.1}, {0, 0.2, 0.2}, {0, 0.2, 0.3}});
  EXPECT_GT(t.rows, 100);
  EXPECT_LE(t.set_mm, tolerance_mm + 1e-9);
  EXPECT_GT(t.set_mm, 0.5 * tolerance_mm);  // smoother: it uses what it was given
  // The estimate lags some 12 um behind the set point here and carries up to 2.5 um of
  // that past the set point's own excursion: 5 um over the tolerance.
  EXPECT_LE(t.estimate_mm, tolerance_mm + 5e-3);
  std::printf(
      "overshoot_tolerance %g mm: the set point at most %.3g mm beyond, the estimate %.3g mm (tracking %.3g mm)\n",
      tolerance_mm, t.set_mm, t.estimate_mm, t.tracking_mm);
}

TEST(Recorder, RecordsAndReturnsTheRowsAskedFor) {
  Daemon daemon("recorder", {}, kTimeScale);
  LineClient c = daemon.client();
  json r = command(c, "Record", {{"on", true}, {"clear", true}});
  ASSERT_TRUE(r.value("ok", false)) << r.dump();
  ASSERT_TRUE(ask(c, {{"id", 13}, {"op", "write"}, {"attr", "z"}, {"value", 0.2}}).value("ok", false));
  EXPECT_EQ(wait_not_moving(c), "ON");
  r = command(c, "Record", {{"on", false}});
  const double oldest = r["result"]["oldest"].get<double>(), newest = r["result"]["newest"].get<double>();
  const std::size_t count = r["result"]["rows"].get<std::size_t>();
  ASSERT_GT(count, 5u);  // the worker runs at 1 kHz of wall-clock time, fewer under heavy load
  json all = command(c, "RecordedData");
  ASSERT_EQ(all["result"]["rows"].size(), count);
  const double mid = 0.5 * (oldest + newest);
  json half = command(c, "RecordedData", {{"from", mid}, {"every", 3}});
  const auto& rows = half["result"]["rows"];
  ASSERT_FALSE(rows.empty());
  for (const auto& row : rows) EXPECT_GE(row[0].get<double>(), mid);
  std::size_t later = 0;
  for (const auto& row : all["result"]["rows"]) later += row[0].get<double>() >= mid;
  EXPECT_EQ(rows.size(), (later + 2) / 3);
  // The last row is at rest at the target: z within the static threshold.
  const auto& last = all["result"]["rows"].back();
  EXPECT_NEAR(last[4].get<double>(), 0.2, 2e-3);
  EXPECT_EQ(all["result"]["columns"].size(), last.size());
  // Bad requests change nothing.
  EXPECT_FALSE(command(c, "RecordedData", {{"every", 0}}).value("ok", true));
  EXPECT_FALSE(command(c, "RecordedData", {{"from", 5}, {"to", 1}}).value("ok", true));
  EXPECT_FALSE(command(c, "Record", {{"on", "yes"}}).value("ok", true));
}

}  // namespace
}  // namespace hexapod::test
