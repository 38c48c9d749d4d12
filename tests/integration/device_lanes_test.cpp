// Where device calls run (issue 24, items 2 and 7): one device's hung controller does
// not delay another device's Stop, and a move sent before a Stop never begins after it
// (docs/protocol.md, "Where device calls run").
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "galil_sim_process.hpp"

namespace hexapod::test {
namespace {

using Clock = std::chrono::steady_clock;
using ::testing::HasSubstr;

double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

std::string file_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// B's true pose (mm, deg); NaN when the control port does not answer.
std::array<double, 6> true_pose(const GalilSimProcess& sim) {
  std::array<double, 6> pose;
  pose.fill(std::nan(""));
  if (const auto t = sim.truth()) pose = t->pose;
  return pose;
}

json ask_device(LineClient& c, const std::string& device, json request) {
  request["device"] = device;
  return ask(c, request);
}

std::string state_of_device(LineClient& c, const std::string& device) {
  const json r = ask_device(c, device, {{"id", 900}, {"op", "read"}, {"attrs", {"State"}}});
  return r.value("ok", false) ? r["values"]["State"]["value"].get<std::string>() : "?";
}

std::string wait_for_state(LineClient& c, const std::string& device, const std::string& wanted,
                           std::chrono::milliseconds limit) {
  const auto deadline = Clock::now() + limit;
  std::string state = state_of_device(c, device);
  while (state != wanted && Clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    state = state_of_device(c, device);
  }
  return state;
}

TEST(DeviceLanes, AFrozenControllerDoesNotDelayAnotherDevicesStop) {
  // Issue 24 item 2: one daemon, two Galil devices. Device A's controller is frozen
  // (SIGSTOP) with reads and Stops queued on A, each of which holds its call for about
  // the command timeout (1 s): device B's Stop is answered at once and B stops at once.
  const std::string dir = scratch_dir("device_lanes_frozen");
  GalilSimProcess sim_a(dir + "/galil-sim-a.log");
  GalilSimProcess sim_b(dir + "/galil-sim-b.log");
  ASSERT_GT(sim_a.control_port, 0);
  ASSERT_GT(sim_b.control_port, 0);
  const std::string a = "test/hexapod/a";
  const std::string b = "test/hexapod/b";
  json config{{"server", {{"bind", "127.0.0.1"}, {"port", 0}, {"idle_timeout_s", 0}}}, {"devices", json::array()}};
  for (const auto& [name, sim] : {std::pair{a, &sim_a}, std::pair{b, &sim_b}})
    config["devices"].push_back({{"name", name},
                                 {"hexapod", source_path("config/m3.json")},
                                 {"estimate_rate_hz", 1000},
                                 {"drive", {{"type", "galil"}, {"host", "127.0.0.1"}, {"port", sim->port}, {"command_timeout_s", 1.0}}}});
  std::ofstream(dir + "/hexapodd.json") << config.dump(2);
  Daemon daemon("device_lanes_frozen_daemon", {"--config", dir + "/hexapodd.json"}, 1.0);
  ASSERT_GT(daemon.port, 0);
  LineClient c = daemon.client();
  ASSERT_EQ(wait_for_state(c, a, "ON", std::chrono::seconds(15)), "ON");
  ASSERT_EQ(wait_for_state(c, b, "ON", std::chrono::seconds(15)), "ON");

  const json moved = ask_device(c, b, {{"id", 1}, {"op", "command"}, {"name", "MoveTo"}, {"arg", {{"z", 3}}}});
  ASSERT_TRUE(moved.value("ok", false)) << moved.dump();
  sim_a.process->signal(SIGSTOP);
  // Queued on A from connections of their own, none of them answered while A is frozen.
  std::vector<LineClient> on_a;
  const std::vector<json> requests = {
      {{"id", 10}, {"op", "read"}, {"attrs", {"homed"}}},     {{"id", 11}, {"op", "read"}, {"attrs", {"diagnostics"}}},
      {{"id", 12}, {"op", "command"}, {"name", "Stop"}},      {{"id", 13}, {"op", "read"}, {"attrs", {"homed"}}},
      {{"id", 14}, {"op", "command"}, {"name", "Stop"}},      {{"id", 15}, {"op", "read"}, {"attrs", {"diagnostics"}}}};
  for (json request : requests) {
    on_a.push_back(daemon.client());
    request["device"] = a;
    ASSERT_TRUE(on_a.back().send_line(request.dump()));
  }
  // B moves on (its plant says so: no request to the daemon before the Stop, which
  // would itself queue behind A's calls); A's calls block.
  const std::array<double, 6> moving = true_pose(sim_b);
  std::this_thread::sleep_for(std::chrono::milliseconds(700));
  const std::array<double, 6> at_stop = true_pose(sim_b);
  ASSERT_GT(at_stop[2] - moving[2], 0.3) << "B is not moving";
  const auto sent = Clock::now();
  const json stopped = ask_device(c, b, {{"id", 2}, {"op", "command"}, {"name", "Stop"}});
  const double reply_s = seconds_since(sent);
  EXPECT_TRUE(stopped.value("ok", false)) << stopped.dump();
  EXPECT_LT(reply_s, 0.1) << "B's Stop waited behind A's frozen controller";
  EXPECT_EQ(wait_for_state(c, b, "ON", std::chrono::seconds(10)), "ON");
  // B at rest, where a prompt Stop leaves it: 0.9 mm/s braked at 2 mm/s^2 travels
  // 0.2 mm (the issue measured 1.6-3.5 mm behind a frozen A).
  const std::array<double, 6> rest = true_pose(sim_b);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const std::array<double, 6> later = true_pose(sim_b);
  ASSERT_TRUE(std::isfinite(at_stop[2]) && std::isfinite(rest[2])) << "B's galil-sim control port did not answer";
  EXPECT_NEAR(later[2], rest[2], 1e-4) << "B still moves";
  EXPECT_LT(rest[2] - at_stop[2], 0.4) << "B travelled on after its Stop";
  EXPECT_LT(rest[2], 2.5) << "B ran on towards its target";
  std::printf("B's Stop answered in %.4f s; B travelled %.3f mm after it was sent\n", reply_s, rest[2] - at_stop[2]);
  sim_a.process->signal(SIGCONT);
}

// hexapodd on the simulator in real time, estimating the pose at 1 Hz.
std::unique_ptr<Daemon> one_hz_daemon(const std::string& name) {
  const std::string dir = scratch_dir(name);
  std::ifstream in(source_path("config/hexapodd.json"));
  json config = json::parse(in);
  config["devices"][0]["hexapod"] = source_path("config/m3.json");
  config["devices"][0]["estimate_rate_hz"] = 1;
  std::ofstream(dir + "/hexapodd.json") << config.dump(2);
  auto daemon = std::make_unique<Daemon>(name + "_daemon", std::vector<std::string>{"--config", dir + "/hexapodd.json"}, 1.0);
  LineClient c = daemon->client();
  const auto ready_by = Clock::now() + std::chrono::seconds(10);
  while (state_of(c) != "ON" && Clock::now() < ready_by) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_EQ(state_of(c), "ON");
  return daemon;
}

double true_z(LineClient& c) {
  const json r = ask(c, {{"id", 4}, {"op", "read"}, {"attrs", {"sim_true_position"}}});
  return r["values"]["sim_true_position"]["value"][2].get<double>();
}

// Init just after a reading: the next one is about 1 s away. The log's size then.
std::size_t init_just_after_a_reading(LineClient& c, const Daemon& daemon) {
  const auto solves = [&] {
    const json r = ask(c, {{"id", 3}, {"op", "read"}, {"attrs", {"diagnostics"}}});
    return r["values"]["diagnostics"]["value"]["estimator"]["solves"].get<long>();
  };
  const long seen = solves();
  const auto reading_by = Clock::now() + std::chrono::seconds(3);
  while (solves() == seen && Clock::now() < reading_by) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  EXPECT_TRUE(ask(c, {{"id", 5}, {"op", "command"}, {"name", "Init"}}).value("ok", false));
  return file_text(daemon.dir + "/hexapodd.log").size();
}

// Nothing moved since the Init: the plant where it was, no MOVING in the log.
void expect_nothing_moved(LineClient& c, const Daemon& daemon, double z_before, std::size_t log_at_init) {
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // past the next reading
  EXPECT_EQ(state_of(c), "ON");
  EXPECT_NEAR(true_z(c), z_before, 1e-4) << "z moved";
  const std::string since_init = file_text(daemon.dir + "/hexapodd.log").substr(log_at_init);
  EXPECT_THAT(since_init, ::testing::Not(HasSubstr("MOVING"))) << since_init;
}

TEST(DeviceLanes, NoMoveSentBeforeAStopBeginsAfterIt) {
  // Issue 24 item 7: at a 1 Hz estimate rate, Init leaves the next reading up to 1 s
  // away; two clients each send a move meanwhile (both wait for that reading), then a
  // third sends Stop. The Stop is answered at once, neither move begins, nothing moves.
  auto daemon = one_hz_daemon("device_lanes_one_hz");
  LineClient c = daemon->client();
  for (int run = 0; run < 2; ++run) {
    SCOPED_TRACE("run " + std::to_string(run));
    const double z_before = true_z(c);
    const std::size_t log_at_init = init_just_after_a_reading(c, *daemon);
    LineClient mover_1 = daemon->client();
    LineClient mover_2 = daemon->client();
    ASSERT_TRUE(mover_1.send_line(json{{"id", 6}, {"op", "command"}, {"name", "MoveTo"}, {"arg", {{"z", z_before + 0.5}}}}.dump()));
    ASSERT_TRUE(mover_2.send_line(json{{"id", 7}, {"op", "write"}, {"attr", "z"}, {"value", z_before + 0.4}}.dump()));
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    LineClient stopper = daemon->client();
    const auto sent = Clock::now();
    const json stopped = ask(stopper, {{"id", 8}, {"op", "command"}, {"name", "Stop"}});
    const double reply_s = seconds_since(sent);
    EXPECT_TRUE(stopped.value("ok", false)) << stopped.dump();
    EXPECT_LT(reply_s, 0.1) << "the Stop queued behind the moves waiting after Init";
    std::printf("the Stop answered in %.4f s\n", reply_s);
    for (LineClient* mover : {&mover_1, &mover_2}) {
      const auto line = mover->read_line(std::chrono::milliseconds(5000));
      ASSERT_TRUE(line.has_value());
      const json reply = json::parse(*line);
      EXPECT_FALSE(reply.value("ok", true)) << "a move sent before the Stop began: " << *line;
      EXPECT_THAT(reply.dump(), HasSubstr("not begun")) << *line;
    }
    expect_nothing_moved(c, *daemon, z_before, log_at_init);
  }
}

TEST(DeviceLanes, AStopOnTheMoversOwnConnectionIsNotHeldBehindItsMove) {
  // The same on one connection (a console: `move`, then `stop` while the move waits
  // after Init): the Stop runs at once; the replies come in order.
  auto daemon = one_hz_daemon("device_lanes_own_connection");
  LineClient c = daemon->client();
  const double z_before = true_z(c);
  const std::size_t log_at_init = init_just_after_a_reading(c, *daemon);
  LineClient console = daemon->client();
  ASSERT_TRUE(console.send_line("move z=" + std::to_string(z_before + 0.5)));
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  const auto sent = Clock::now();
  ASSERT_TRUE(console.send_line("stop"));
  const auto move_reply = console.read_line(std::chrono::milliseconds(5000));
  const auto stop_reply = console.read_line(std::chrono::milliseconds(5000));
  const double reply_s = seconds_since(sent);
  ASSERT_TRUE(move_reply.has_value() && stop_reply.has_value());
  EXPECT_THAT(*move_reply, HasSubstr("not begun")) << "the move began after the Stop";
  EXPECT_THAT(*stop_reply, ::testing::Not(::testing::StartsWith("ERROR"))) << *stop_reply;
  EXPECT_LT(reply_s, 0.1) << "the Stop waited for its connection's move";
  std::printf("the Stop on the move's connection answered in %.4f s\n", reply_s);
  expect_nothing_moved(c, *daemon, z_before, log_at_init);
}

}  // namespace
}  // namespace hexapod::test
