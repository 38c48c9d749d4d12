// A second hexapodd started by mistake on a running one's port, state directory or
// Galil controller exits 2 naming what is held, and disturbs nothing: the first
// one's move completes, its properties file is untouched, and the controller sees
// no new connection (a drive's first connection stops leftover motion).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fmt/format.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "daemon_fixture.hpp"

namespace hexapod::test {
namespace {

using ::testing::HasSubstr;

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// galil-sim, homed, in real time (a move lasts seconds), with its control port.
struct HomedGalilSim {
  std::unique_ptr<ChildProcess> process;
  int port = 0;
  int control_port = 0;
  explicit HomedGalilSim(const std::string& dir) {
    process = std::make_unique<ChildProcess>(
        std::string(HEXAPOD_BINARY_DIR) + "/sim/galil-sim",
        std::vector<std::string>{"--port", "0", "--control-port", "0", "--config", source_path("config/m3.json"),
                                 "--start-homed", "--time-scale", "1"},
        dir + "/galil-sim.log");
    port = listening_port(*process, std::chrono::milliseconds(10000)).value_or(0);
    const auto control = process->wait_for("control ", std::chrono::milliseconds(5000));
    if (control) control_port = std::stoi(control->substr(control->rfind(':') + 1));
  }
  // DMC connections accepted since the emulator started (its control port's `status`).
  int accepted_connections() const {
    LineClient c;
    if (!c.connect(control_port)) return -1;
    const auto line = c.request("status");
    if (!line) return -1;
    const auto at = line->find(" accepted ");
    return at == std::string::npos ? -1 : std::stoi(line->substr(at + 10));
  }
};

struct SecondRun {
  std::optional<int> exit_status;
  std::string stderr_text;
};

SecondRun run_second(const std::string& log, std::vector<std::string> args) {
  ChildProcess second(hexapodd_path(), args, log);
  SecondRun run;
  run.exit_status = second.wait(std::chrono::milliseconds(15000));
  run.stderr_text = read_file(log);
  return run;
}

TEST(SecondInstance, ExitsTwoNamingWhatIsHeldAndDisturbsNothing) {
  const std::string dir = scratch_dir("second_instance");
  HomedGalilSim sim(dir);
  ASSERT_GT(sim.port, 0);
  ASSERT_GT(sim.control_port, 0);
  const std::string drive = "galil:127.0.0.1:" + std::to_string(sim.port);
  Daemon first("second_instance_first", {"--drive", drive}, 1.0);
  ASSERT_GT(first.port, 0);
  LineClient c = first.client();
  const auto ready_by = std::chrono::steady_clock::now() + std::chrono::seconds(15);
  while (state_of(c) != "ON" && std::chrono::steady_clock::now() < ready_by)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ASSERT_EQ(state_of(c), "ON");

  // A property written (the speed, unchanged) puts a properties file in the state directory.
  const double velocity = read_value(c, "velocity");
  ASSERT_TRUE(std::isfinite(velocity));
  ASSERT_TRUE(ask(c, {{"id", 1}, {"op", "write"}, {"attr", "velocity"}, {"value", velocity}}).value("ok", false));
  json moved = ask(c, {{"id", 1}, {"op", "command"}, {"name", "MoveTo"}, {"arg", {{"z", 2}}}});
  ASSERT_TRUE(moved.value("ok", false)) << moved.dump();
  const std::string properties = first.dir + "/sim_hexapod_m3.properties.json";
  ASSERT_TRUE(std::filesystem::exists(properties));
  const std::string properties_before = read_file(properties);
  const auto written_before = std::filesystem::last_write_time(properties);
  const int accepted_before = sim.accepted_connections();
  ASSERT_GE(accepted_before, 1);

  const std::string pid = std::to_string(first.process->pid());
  const std::string config = source_path("config/hexapodd.json");
  // (a) the same port
  const SecondRun same_port = run_second(dir + "/same_port.log", {"--config", config, "--port", std::to_string(first.port),
                                                                  "--state-dir", first.dir, "--drive", drive});
  EXPECT_EQ(same_port.exit_status, 2);
  EXPECT_THAT(same_port.stderr_text, HasSubstr(fmt::format("hexapodd: 127.0.0.1:{} is in use", first.port)));
  // (b) another port, the same state directory
  const SecondRun same_state = run_second(dir + "/same_state.log",
                                          {"--config", config, "--port", "0", "--state-dir", first.dir, "--drive", drive});
  EXPECT_EQ(same_state.exit_status, 2);
  EXPECT_THAT(same_state.stderr_text, HasSubstr(fmt::format("hexapodd: state directory {} is held by hexapodd pid {} ({}/hexapodd.lock)",
                                                            first.dir, pid, first.dir)));
  // (c) another port and state directory, the same controller
  const std::string other_dir = dir + "/other_state";
  const SecondRun same_controller = run_second(
      dir + "/same_controller.log", {"--config", config, "--port", "0", "--state-dir", other_dir, "--drive", drive});
  EXPECT_EQ(same_controller.exit_status, 2);
  EXPECT_THAT(same_controller.stderr_text,
              HasSubstr(fmt::format("hexapodd: the Galil controller 127.0.0.1:{} is driven by hexapodd pid {} (", sim.port, pid)));
  EXPECT_FALSE(std::filesystem::exists(other_dir + "/sim_hexapod_m3.properties.json"));

  // Nothing reached the controller, nothing was written, and the move goes on to its end.
  EXPECT_EQ(sim.accepted_connections(), accepted_before);
  EXPECT_EQ(read_file(properties), properties_before);
  EXPECT_EQ(std::filesystem::last_write_time(properties), written_before);
  EXPECT_EQ(state_of(c), "MOVING");  // the seconds came and went within the move
  EXPECT_EQ(wait_not_moving(c, std::chrono::milliseconds(30000)), "ON");
  const json status = ask(c, {{"id", 2}, {"op", "status"}});
  EXPECT_THAT(status.value("status", ""), HasSubstr("move complete")) << status.dump();
  EXPECT_NEAR(read_value(c, "z"), 2.0, 0.01);
}

}  // namespace
}  // namespace hexapod::test
