// The stop lane over the real protocol (issue 25, item c): hexapodd with two devices, A
// on a galil-sim process that is frozen (SIGSTOP) and B on the built-in simulator. Two
// moves on A wait for the first reading after Init (up to 50 estimate periods) on A's
// ordinary lane; B's requests and A's Stop and Abort do not wait behind them.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <csignal>
#include <cstdio>
#include <fstream>

#include "galil_sim_process.hpp"

namespace hexapod::test {
namespace {

using Clock = std::chrono::steady_clock;
using ::testing::HasSubstr;

double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

json on(const std::string& device, json request) {
  request["device"] = device;
  return request;
}

std::string device_state(LineClient& c, const std::string& device) {
  const json r = ask(c, on(device, {{"id", 900}, {"op", "read"}, {"attrs", {"State"}}}));
  return r.value("ok", false) ? r["values"]["State"]["value"].get<std::string>() : "?";
}

bool reaches_state(LineClient& c, const std::string& device, const std::string& wanted, std::chrono::seconds limit) {
  const auto deadline = Clock::now() + limit;
  while (device_state(c, device) != wanted) {
    if (Clock::now() >= deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return true;
}

// Init just after one of the device's readings: at 1 Hz the next is about a second away.
void init_just_after_a_reading(LineClient& c, const std::string& device) {
  const auto solves = [&] {
    const json r = ask(c, on(device, {{"id", 3}, {"op", "read"}, {"attrs", {"diagnostics"}}}));
    return r["values"]["diagnostics"]["value"]["estimator"]["solves"].get<long>();
  };
  const long seen = solves();
  const auto reading_by = Clock::now() + std::chrono::seconds(3);
  while (solves() == seen && Clock::now() < reading_by) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  const json init = ask(c, on(device, {{"id", 5}, {"op", "command"}, {"name", "Init"}}));
  ASSERT_TRUE(init.value("ok", false)) << init.dump();
}

TEST(StopLane, StopAndAbortOfAFrozenControllerDoNotWaitBehindMovesWaitingAfterInit) {
  const std::string dir = scratch_dir("stop_lane_frozen");
  GalilSimProcess sim(dir + "/galil-sim.log");
  ASSERT_GT(sim.control_port, 0);
  const std::string a = "test/hexapod/galil";
  const std::string b = "test/hexapod/sim";
  json config{{"server", {{"bind", "127.0.0.1"}, {"port", 0}, {"idle_timeout_s", 0}}}, {"devices", json::array()}};
  config["devices"].push_back(
      {{"name", a},
       {"hexapod", source_path("config/m3.json")},
       {"estimate_rate_hz", 1},
       {"drive", {{"type", "galil"}, {"host", "127.0.0.1"}, {"port", sim.port}, {"command_timeout_s", 1.0}}}});
  config["devices"].push_back({{"name", b},
                               {"hexapod", source_path("config/m3.json")},
                               {"estimate_rate_hz", 1000},
                               {"drive", {{"type", "sim"}, {"time_scale", 1.0}, {"start_homed", true}, {"seed", 1}}}});
  std::ofstream(dir + "/hexapodd.json") << config.dump(2);
  Daemon daemon("stop_lane_frozen_daemon", {"--config", dir + "/hexapodd.json"}, 1.0);
  ASSERT_GT(daemon.port, 0);
  LineClient c = daemon.client();
  ASSERT_TRUE(reaches_state(c, a, "ON", std::chrono::seconds(15)));
  ASSERT_TRUE(reaches_state(c, b, "ON", std::chrono::seconds(15)));
  const auto truth_before = sim.truth();
  ASSERT_TRUE(truth_before.has_value());

  init_just_after_a_reading(c, a);
  sim.process->signal(SIGSTOP);
  // Two moves from connections of their own: the first waits for A's first reading
  // after Init (which the frozen controller never gives: up to 50 s at 1 Hz, or until
  // the read fails), the second waits behind it on A's ordinary lane.
  LineClient mover_1 = daemon.client();
  LineClient mover_2 = daemon.client();
  const double z = truth_before->pose[2];
  ASSERT_TRUE(
      mover_1.send_line(on(a, {{"id", 6}, {"op", "command"}, {"name", "MoveTo"}, {"arg", {{"z", z + 0.5}}}}).dump()));
  ASSERT_TRUE(mover_2.send_line(on(a, {{"id", 7}, {"op", "write"}, {"attr", "z"}, {"value", z + 0.4}}).dump()));
  std::this_thread::sleep_for(std::chrono::milliseconds(100));

  // Another device's requests have lanes of their own.
  LineClient reader = daemon.client();
  auto sent = Clock::now();
  const json read_b = ask(reader, on(b, {{"id", 8}, {"op", "read"}, {"attrs", {"z", "State"}}}));
  const double read_b_s = seconds_since(sent);
  EXPECT_TRUE(read_b.value("ok", false)) << read_b.dump();
  EXPECT_LT(read_b_s, 0.1) << "a read of B waited behind A's waiting moves";

  // A's Stop: its drive call goes to the frozen controller and gives up after its own
  // short bound (docs/galil.md), not after the moves' waits.
  LineClient stopper = daemon.client();
  sent = Clock::now();
  const json stopped = ask(stopper, on(a, {{"id", 9}, {"op", "command"}, {"name", "Stop"}}));
  const double stop_s = seconds_since(sent);
  EXPECT_EQ(stopped.value("id", 0), 9) << stopped.dump();
  EXPECT_LT(stop_s, 0.6) << "A's Stop waited behind the moves waiting after Init: " << stopped.dump();
  for (LineClient* mover : {&mover_1, &mover_2}) {
    const auto line = mover->read_line(std::chrono::milliseconds(5000));
    ASSERT_TRUE(line.has_value()) << "a move was not answered";
    EXPECT_THAT(*line, HasSubstr("not begun")) << "a move sent before the Stop began after it: " << *line;
  }
  // An Abort after the Stop closed the link to the frozen controller: its own urgent
  // reconnection is bounded by the short timeout too, and nothing else delays it.
  sent = Clock::now();
  const json aborted = ask(stopper, on(a, {{"id", 10}, {"op", "command"}, {"name", "Abort"}}));
  const double abort_s = seconds_since(sent);
  EXPECT_EQ(aborted.value("id", 0), 10) << aborted.dump();
  EXPECT_LT(abort_s, 0.6) << "A's Abort waited: " << aborted.dump();
  std::printf("frozen A: B's read %.4f s, A's Stop %.4f s (%s), A's Abort %.4f s (%s)\n", read_b_s, stop_s,
              stopped.value("ok", false) ? "ok" : stopped["error"].value("desc", "").c_str(), abort_s,
              aborted.value("ok", false) ? "ok" : aborted["error"].value("desc", "").c_str());

  sim.process->signal(SIGCONT);
  // Back: A recovers by itself (a link fault) or stays where it was; nothing moved.
  std::this_thread::sleep_for(std::chrono::milliseconds(3000));
  const auto truth_after = sim.truth();
  ASSERT_TRUE(truth_after.has_value());
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(truth_after->legs[i], truth_before->legs[i], 1e-4) << "leg " << i << " moved";
  EXPECT_THAT(device_state(c, a), ::testing::AnyOf("ON", "FAULT"));
}

}  // namespace
}  // namespace hexapod::test
