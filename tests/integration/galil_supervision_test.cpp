// Issue 24, items 6, 8 and 13 on the Galil path: hexapodd driving a galil-sim process
// in real time, the plant's truth and the faults from galil-sim's control port.
//  - 6: at an estimate rate of 1 Hz a stalled leg stops every leg before the platform
//    leaves its line (the worker reads and supervises at the supervision rate);
//  - 13: leg_errors during and after a Stop stay below the dynamic leg threshold;
//  - 8: a fly scan whose link drops mid-line ends `failed`, keeps the triggers known
//    to have fired (hexapod-scan's file holds them), and once the link is back takes
//    the edges the controller fired.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "galil_sim_process.hpp"

namespace hexapod::test {
namespace {

// A configuration of the M3 at `estimate_rate_hz` (the drive is given with --drive).
std::string config_at_rate(const std::string& dir, double estimate_rate_hz) {
  const std::string path = dir + "/m3_at_rate.json";
  std::ofstream(path) << json{{"description", "the M3 at a low estimate rate"},
                              {"server", {{"bind", "127.0.0.1"}, {"port", 5025}}},
                              {"devices",
                               {{{"name", "sim/hexapod/m3"},
                                 {"hexapod", source_path("config/m3.json")},
                                 {"estimate_rate_hz", estimate_rate_hz},
                                 {"drive", {{"type", "sim"}}}}}}}
                             .dump(2);
  return path;
}

struct Rig {
  std::string dir;
  std::unique_ptr<GalilSimProcess> sim;
  std::unique_ptr<Daemon> daemon;
  // `estimate_rate_hz` 0: config/hexapodd.json's (1 kHz).
  explicit Rig(const std::string& name, double estimate_rate_hz = 0) {
    dir = scratch_dir(name);
    sim = std::make_unique<GalilSimProcess>(dir + "/galil-sim.log");
    std::vector<std::string> args = {"--drive", "galil:127.0.0.1:" + std::to_string(sim->port)};
    if (estimate_rate_hz > 0) args.insert(args.end(), {"--config", config_at_rate(dir, estimate_rate_hz)});
    daemon = std::make_unique<Daemon>(name + "_daemon", args, 1.0);
  }
};

json command(LineClient& c, const std::string& name, const json& arg = nullptr) {
  json request{{"id", 20}, {"op", "command"}, {"name", name}};
  if (!arg.is_null()) request["arg"] = arg;
  return ask(c, request);
}

json read_attr(LineClient& c, const std::string& attr) {
  json r = ask(c, {{"id", 21}, {"op", "read"}, {"attrs", {attr}}});
  return r.value("ok", false) ? r["values"][attr]["value"] : json(nullptr);
}

std::string wait_state(LineClient& c, const std::string& wanted, std::chrono::seconds limit) {
  const auto deadline = std::chrono::steady_clock::now() + limit;
  std::string s = state_of(c);
  while (s != wanted && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    s = state_of(c);
  }
  return s;
}

// The dynamic thresholds of config/m3.json: pose in mm and deg, leg in um.
constexpr double kDynamicMm = 0.1;
constexpr double kDynamicDeg = 139.6e-6 * 180 / M_PI;
constexpr double kDynamicLegUm = 22;

TEST(GalilSupervision, AtAnEstimateRateOf1HzAStalledLegStopsEveryLegOnTheLine) {
  Rig rig("galil_stall_1hz", 1.0);
  LineClient c = rig.daemon->client();
  ASSERT_EQ(wait_state(c, "ON", std::chrono::seconds(15)), "ON") << read_attr(c, "Status");
  ASSERT_TRUE(command(c, "MoveTo", {{"z", 2.5}}).value("ok", false));
  std::this_thread::sleep_for(std::chrono::milliseconds(800));  // in the cruise
  ASSERT_EQ(rig.sim->control("fault 1 stall"), "ok");
  ASSERT_EQ(wait_state(c, "FAULT", std::chrono::seconds(10)), "FAULT") << read_attr(c, "Status");
  std::this_thread::sleep_for(std::chrono::milliseconds(200));  // the legs stand (AB stops them at once)
  const auto truth = rig.sim->truth();
  ASSERT_TRUE(truth.has_value()) << "galil-sim's control port did not answer truth";
  const std::array<double, 6>& t = truth->pose;
  EXPECT_GT(t[2], 0.3) << "the stall came in the cruise";
  std::printf("galil-sim at 1 Hz: true pose at FAULT x %.4f y %.4f z %.4f mm, theta %.1f phi %.1f psi %.1f urad\n", t[0],
              t[1], t[2], t[3] * M_PI / 180 * 1e6, t[4] * M_PI / 180 * 1e6, t[5] * M_PI / 180 * 1e6);
  const double limit[6] = {kDynamicMm, kDynamicMm, kDynamicMm, kDynamicDeg, kDynamicDeg, kDynamicDeg};
  for (int a : {0, 1, 3, 4, 5})
    EXPECT_LT(std::abs(t[a]), 1.05 * limit[a]) << "axis " << a << " left the straight line: " << t[a];
  EXPECT_NE(read_attr(c, "Status").get<std::string>().find("leg 1"), std::string::npos) << read_attr(c, "Status");
}

double worst_leg_error_um(LineClient& c) {
  const json v = read_attr(c, "leg_errors");
  double w = 0;
  for (const auto& x : v) w = std::max(w, std::abs(x.get<double>()));
  return w;
}

TEST(GalilSupervision, LegErrorsDuringAndAfterAStopStayBelowTheDynamicLegThreshold) {
  Rig rig("galil_stop_leg_errors");
  LineClient c = rig.daemon->client();
  ASSERT_EQ(wait_state(c, "ON", std::chrono::seconds(15)), "ON") << read_attr(c, "Status");
  ASSERT_TRUE(command(c, "MoveTo", {{"z", 2.5}}).value("ok", false));
  std::this_thread::sleep_for(std::chrono::milliseconds(800));
  ASSERT_EQ(state_of(c), "MOVING");
  ASSERT_TRUE(command(c, "Stop").value("ok", false));
  double largest = 0;
  int during = 0;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (state_of(c) == "MOVING" && std::chrono::steady_clock::now() < deadline) {
    largest = std::max(largest, worst_leg_error_um(c));
    ++during;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_EQ(state_of(c), "ON") << read_attr(c, "Status");
  EXPECT_GT(during, 10);
  for (int k = 0; k < 30; ++k) {
    largest = std::max(largest, worst_leg_error_um(c));
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  std::printf("galil-sim: largest |leg error| around a Stop %.3f um (threshold %.0f um)\n", largest, kDynamicLegUm);
  EXPECT_LT(largest, kDynamicLegUm);
}

// The data rows of hexapod-scan's CSV (scan,line,point,time,x,y,z,theta,phi,psi).
std::vector<std::vector<std::string>> csv_rows(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::vector<std::string>> rows;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#' || line.rfind("scan,", 0) == 0) continue;
    std::vector<std::string> cells;
    std::stringstream cells_in(line);
    std::string cell;
    while (std::getline(cells_in, cell, ',')) cells.push_back(cell);
    rows.push_back(cells);
  }
  return rows;
}

TEST(GalilSupervision, AFlyScanWhoseLinkDropsMidLineFailsAndKeepsTheTriggersFired) {
  Rig rig("galil_fly_drop");
  LineClient c = rig.daemon->client();
  ASSERT_EQ(wait_state(c, "ON", std::chrono::seconds(15)), "ON") << read_attr(c, "Status");
  const std::string csv = rig.dir + "/fly.csv";
  ChildProcess scan(std::string(HEXAPOD_BINARY_DIR) + "/clients/hexapod-scan",
                    {"--port", std::to_string(rig.daemon->port), "--progress", "lines", "-o", csv, "fly", "z", "0.1",
                     "0.6", "40", "0.05"},
                    rig.dir + "/hexapod-scan.err");
  // Half-way through the line (its Status counts the triggers), the cable is pulled.
  int fired_at_drop = 0;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (fired_at_drop < 20 && std::chrono::steady_clock::now() < deadline) {
    const json status = read_attr(c, "Status");
    const std::string text = status.is_string() ? status.get<std::string>() : "";
    if (const auto at = text.find("trigger "); at != std::string::npos) fired_at_drop = std::atoi(text.c_str() + at + 8);
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  ASSERT_GE(fired_at_drop, 20) << read_attr(c, "Status");
  ASSERT_EQ(rig.sim->control("drop").rfind("ok dropped", 0), 0u);

  const std::optional<int> scan_status = scan.wait(std::chrono::milliseconds(30000));
  ASSERT_TRUE(scan_status.has_value()) << "hexapod-scan did not end";
  EXPECT_EQ(*scan_status, 1) << "a failed line is a failure of the scan";
  // What the client wrote: the triggers known to have fired, on the line.
  const auto rows = csv_rows(csv);
  EXPECT_GE(rows.size(), static_cast<std::size_t>(fired_at_drop));
  EXPECT_LT(rows.size(), 41u);
  for (std::size_t k = 0; k < rows.size(); ++k) {
    ASSERT_EQ(rows[k].size(), 10u);
    EXPECT_NEAR(std::stod(rows[k][6]), 0.1 + 0.5 * double(k) / 40, 1e-3) << "trigger " << k + 1;
    EXPECT_NEAR(std::stod(rows[k][3]), 0.05 * double(k), 2e-3) << "trigger " << k + 1;
  }

  // The link comes back by itself; then the scan holds what the controller fired.
  ASSERT_EQ(wait_state(c, "ON", std::chrono::seconds(20)), "ON") << read_attr(c, "Status");
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  const json scan_result = read_attr(c, "fly_scan");
  EXPECT_EQ(scan_result["state"], "failed") << scan_result.dump();
  const std::string message = scan_result["message"].get<std::string>();
  EXPECT_NE(message.find("link to the controller was lost"), std::string::npos) << message;
  EXPECT_NE(message.find("as the controller reported"), std::string::npos) << message;
  const json& result_rows = scan_result["rows"];
  EXPECT_EQ(scan_result["triggers_fired"].get<std::size_t>(), result_rows.size());
  EXPECT_GE(result_rows.size(), rows.size()) << "the controller fired at least what was known";
  for (std::size_t k = 0; k < result_rows.size(); ++k) {
    EXPECT_NEAR(result_rows[k][0].get<double>(), 0.05 * double(k), 2e-3) << "trigger " << k + 1;
    if (k < rows.size()) {
      ASSERT_TRUE(result_rows[k][3].is_number()) << "trigger " << k + 1 << ": " << scan_result.dump();
      EXPECT_NEAR(result_rows[k][3].get<double>(), 0.1 + 0.5 * double(k) / 40, 1e-3) << "trigger " << k + 1;
    }
  }
  std::printf("fly scan dropped after %d triggers: %zu in the file, %zu fired by the controller\n", fired_at_drop,
              rows.size(), result_rows.size());
}

}  // namespace
}  // namespace hexapod::test
