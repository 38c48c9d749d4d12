// A dropped, frozen or reconnecting controller link and what it does to a moving
// platform (issue 24, items 3, 4 and 5): hexapodd and galil-sim as two processes on
// loopback, galil-sim in real time with its control port, the plant's truth from there.
#include <gtest/gtest.h>

#include <fmt/format.h>

#include <array>
#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <sstream>
#include <thread>

#include "galil_sim_process.hpp"

namespace hexapod::test {
namespace {

using Clock = std::chrono::steady_clock;

using Truth = GalilTruth;

struct LinkRig {
  std::string dir;
  std::unique_ptr<GalilSimProcess> sim;
  std::unique_ptr<Daemon> daemon;
  explicit LinkRig(const std::string& name) : dir(scratch_dir(name)) {
    sim = std::make_unique<GalilSimProcess>(dir + "/galil-sim.log");
    daemon = std::make_unique<Daemon>(name + "_daemon",
                                      std::vector<std::string>{"--drive", "galil:127.0.0.1:" + std::to_string(sim->port)},
                                      1.0);
  }
};

json command(LineClient& c, const std::string& name, json arg = nullptr,
             std::chrono::milliseconds timeout = std::chrono::milliseconds(10000)) {
  json request = {{"id", 70}, {"op", "command"}, {"name", name}};
  if (!arg.is_null()) request["arg"] = std::move(arg);
  return ask(c, request, timeout);
}

void write_attr(LineClient& c, const std::string& attr, double value) {
  const json r = ask(c, {{"id", 71}, {"op", "write"}, {"attr", attr}, {"value", value}});
  ASSERT_TRUE(r.value("ok", false)) << r.dump();
}

std::string state_now(LineClient& c) { return state_of(c); }

// Samples the truth every ~20 ms until the legs have stood still for 0.3 s (or the
// limit); returns every sample.
std::vector<Truth> truth_until_standing(const GalilSimProcess& sim, std::chrono::milliseconds limit) {
  std::vector<Truth> out;
  const auto deadline = Clock::now() + limit;
  while (Clock::now() < deadline) {
    if (auto t = sim.truth()) out.push_back(*t);
    if (out.size() > 16) {
      const Truth& now = out.back();
      const Truth& before = out[out.size() - 16];
      bool still = std::chrono::duration<double>(now.at - before.at).count() > 0.3;
      for (int i = 0; i < 6; ++i) still = still && std::abs(now.legs[i] - before.legs[i]) < 1e-6;
      if (still) return out;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return out;
}

// The largest leg deceleration (mm/s^2) in the samples: speeds over ~0.1 s, their drop
// over ~0.2 s (coarse, but it separates the configured 0.1 mm/s^2 from the controller's
// own 2 mm/s^2).
double largest_deceleration(const std::vector<Truth>& samples) {
  std::vector<std::pair<double, std::array<double, 6>>> speeds;  // (time s, mm/s)
  const auto t0 = samples.empty() ? Clock::now() : samples.front().at;
  auto seconds = [&](const Truth& t) { return std::chrono::duration<double>(t.at - t0).count(); };
  for (std::size_t i = 0, j = 0; i < samples.size(); ++i) {
    while (j < i && seconds(samples[i]) - seconds(samples[j]) > 0.1) ++j;
    if (j == 0 || seconds(samples[i]) - seconds(samples[j - 1]) < 0.09) continue;
    const Truth& a = samples[j - 1];
    const Truth& b = samples[i];
    const double dt = seconds(b) - seconds(a);
    std::array<double, 6> v{};
    for (int k = 0; k < 6; ++k) v[k] = (b.legs[k] - a.legs[k]) / dt;
    speeds.push_back({0.5 * (seconds(a) + seconds(b)), v});
  }
  double worst = 0;
  for (std::size_t i = 0; i < speeds.size(); ++i)
    for (std::size_t j = i + 1; j < speeds.size(); ++j) {
      const double dt = speeds[j].first - speeds[i].first;
      if (dt < 0.2) continue;
      for (int k = 0; k < 6; ++k) {
        // A slowing leg only: |v| falling.
        const double drop = std::abs(speeds[i].second[k]) - std::abs(speeds[j].second[k]);
        worst = std::max(worst, drop / dt);
      }
      break;  // the first pair at least 0.2 s apart
    }
  return worst;
}

constexpr double kDynamicLinear = 100e-3;                 // mm (config/m3.json)
constexpr double kDynamicAngular = 139.6e-6 * 180 / M_PI;  // deg

TEST(GalilLink, ADroppedLinkStopsTheLegsOnTheirLineWithinTheConfiguredDeceleration) {
  LinkRig rig("galil_link_drop_line");
  LineClient c = rig.daemon->client();
  ASSERT_EQ(state_now(c), "ON");
  write_attr(c, "acceleration", 0.1);
  const json move = command(c, "MoveTo", {{"theta", 1.5}});
  ASSERT_TRUE(move.value("ok", false)) << move.dump();
  std::this_thread::sleep_for(std::chrono::milliseconds(1800));
  ASSERT_EQ(rig.sim->control("drop").rfind("ok dropped", 0), 0u);
  const auto samples = truth_until_standing(*rig.sim, std::chrono::milliseconds(30000));
  ASSERT_FALSE(samples.empty());
  const Truth& rest = samples.back();
  // A θ move from zero: every other axis on the line stays at zero.
  for (int a : {0, 1, 2}) EXPECT_LT(std::abs(rest.pose[a]), kDynamicLinear) << "axis " << a << " off the line";
  for (int a : {4, 5}) EXPECT_LT(std::abs(rest.pose[a]), kDynamicAngular) << "axis " << a << " off the line";
  EXPECT_GT(rest.pose[3], 0.001) << "the move had begun";
  EXPECT_LT(rest.pose[3], 1.5) << "the move was stopped, not completed";
  const double deceleration = largest_deceleration(samples);
  EXPECT_LT(deceleration, 0.2) << "the legs braked harder than the configured 0.1 mm/s^2";
  // The daemon comes back by itself and says where the platform came to rest.
  std::string state = state_now(c);
  for (int i = 0; i < 200 && state != "ON"; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    state = state_now(c);
  }
  ASSERT_EQ(state, "ON") << ask(c, {{"id", 73}, {"op", "read"}, {"attrs", {"Status"}}}).dump();
  const json status = ask(c, {{"id", 72}, {"op", "read"}, {"attrs", {"Status"}}});
  const std::string text = status["values"]["Status"]["value"].get<std::string>();
  EXPECT_NE(text.find("off the straight line"), std::string::npos) << text;
}

TEST(GalilLink, ADroppedLinkIsNoticedAtOnceAndAStopThenReconnectsAndStops) {
  LinkRig rig("galil_link_drop_stop");
  LineClient c = rig.daemon->client();
  ASSERT_EQ(state_now(c), "ON");
  ASSERT_TRUE(command(c, "MoveTo", {{"z", 10}}).value("ok", false));
  std::this_thread::sleep_for(std::chrono::milliseconds(800));
  ASSERT_EQ(rig.sim->control("drop").rfind("ok dropped", 0), 0u);
  const auto dropped = Clock::now();
  // A Stop at once: it reconnects and stops; it is not refused for the closed link.
  const json stop = command(c, "Stop");
  EXPECT_TRUE(stop.value("ok", false)) << stop.dump();
  const auto samples = truth_until_standing(*rig.sim, std::chrono::milliseconds(15000));
  ASSERT_GE(samples.size(), 2u);
  const double stood_after = std::chrono::duration<double>(samples.back().at - dropped).count() - 0.3;
  // A z move at the configured 2 mm/s^2 from at most 1.6 mm/s stops in 0.8 s; the
  // broken daemon ran on 0.65 s more before the Stop's own attempt, and 2.5 s without.
  EXPECT_LT(stood_after, 1.5) << "the legs stood " << stood_after << " s after the drop";
}

TEST(GalilLink, ALostLinkIsNoticedWithinAFewRecordPeriods) {
  LinkRig rig("galil_link_noticed");
  LineClient c = rig.daemon->client();
  ASSERT_EQ(state_now(c), "ON");
  ASSERT_TRUE(command(c, "MoveTo", {{"z", 10}}).value("ok", false));
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  ASSERT_EQ(rig.sim->control("drop").rfind("ok dropped", 0), 0u);
  const auto dropped = Clock::now();
  std::string state = state_now(c);
  while (state == "MOVING" && Clock::now() - dropped < std::chrono::seconds(5)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    state = state_now(c);
  }
  const double noticed = std::chrono::duration<double>(Clock::now() - dropped).count();
  EXPECT_EQ(state, "FAULT");
  // The records come every 2 ms: a few periods and the worker's cycle, against 1 s (the
  // record timeout) before.
  EXPECT_LT(noticed, 0.5) << "the dropped link was noticed after " << noticed << " s";
}

TEST(GalilLink, AStopOrAbortDuringAReconnectionIsAnsweredAtOnceAndAnAbortCutsTheBrakingShort) {
  LinkRig rig("galil_link_reconnect_stop");
  LineClient c = rig.daemon->client();
  ASSERT_EQ(state_now(c), "ON");
  write_attr(c, "acceleration", 0.06);  // the least allowed: 0.0512
  ASSERT_TRUE(command(c, "MoveTo", {{"z", 10}}).value("ok", false));
  std::this_thread::sleep_for(std::chrono::milliseconds(4000));  // legs at about 0.2 mm/s by now
  ASSERT_EQ(rig.sim->control("drop").rfind("ok dropped", 0), 0u);
  // The reconnection finds the cam running and brakes it at 0.06 mm/s^2 (seconds): a Stop
  // meanwhile has nothing to wait for.
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  auto asked = Clock::now();
  const json stop = command(c, "Stop");
  const double stop_s = std::chrono::duration<double>(Clock::now() - asked).count();
  EXPECT_TRUE(stop.value("ok", false)) << stop.dump();
  EXPECT_LT(stop_s, 0.3) << "Stop answered after " << stop_s << " s";
  const auto before = rig.sim->truth();
  ASSERT_TRUE(before.has_value());
  asked = Clock::now();
  const json abort = command(c, "Abort");
  const double abort_s = std::chrono::duration<double>(Clock::now() - asked).count();
  EXPECT_TRUE(abort.value("ok", false)) << abort.dump();
  EXPECT_LT(abort_s, 0.3) << "Abort answered after " << abort_s << " s";
  const auto samples = truth_until_standing(*rig.sim, std::chrono::milliseconds(10000));
  ASSERT_FALSE(samples.empty());
  // Still braking at ~0.15 mm/s when aborted: an Abort stops the legs at once (one
  // round trip), the braking would have gone on for seconds and 0.2 mm.
  EXPECT_LT(std::abs(samples.back().pose[2] - before->pose[2]), 0.02) << "z travelled on after the Abort";
}

TEST(GalilLink, AStopAgainstAFrozenControllerDoesNotWaitBehindTheDrivesOwnAttempt) {
  LinkRig rig("galil_link_frozen_stop");
  LineClient c = rig.daemon->client();
  ASSERT_EQ(state_now(c), "ON");
  rig.sim->process->signal(SIGSTOP);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // the worker is in its 1 s wait by now
  const auto asked = Clock::now();
  const json stop = command(c, "Stop");
  const double stop_s = std::chrono::duration<double>(Clock::now() - asked).count();
  rig.sim->process->signal(SIGCONT);
  // Nothing reaches a frozen controller: the Stop says so after its own short bound
  // (0.15 s), not behind the worker's 1 s attempt and then a 1 s one of its own (2 s).
  EXPECT_LT(stop_s, 0.6) << "Stop answered after " << stop_s << " s: " << stop.dump();
  std::string state = state_now(c);
  for (int i = 0; i < 300 && state != "ON"; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    state = state_now(c);
  }
  EXPECT_EQ(state, "ON") << "the device recovers once the controller answers again";
}

TEST(GalilLink, ReadsOfAFrozenControllersDeviceDoNotWaitBehindTheDrivesReconnection) {
  LinkRig rig("galil_link_frozen_reads");
  LineClient c = rig.daemon->client();
  ASSERT_EQ(state_now(c), "ON");
  rig.sim->process->signal(SIGSTOP);
  // The worker's reconnection attempts hold the drive's lock for the connection's 1 s
  // bound each; `homed` and `State` are answered under the device's mutex meanwhile.
  double slowest = 0;
  const auto until = Clock::now() + std::chrono::seconds(4);
  while (Clock::now() < until) {
    const auto asked = Clock::now();
    const json r = ask(c, {{"id", 74}, {"op", "read"}, {"attrs", {"homed", "State"}}});
    slowest = std::max(slowest, std::chrono::duration<double>(Clock::now() - asked).count());
    EXPECT_TRUE(r.value("ok", false)) << r.dump();
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  rig.sim->process->signal(SIGCONT);
  // Before: up to the 1 s connection bound behind each attempt.
  EXPECT_LT(slowest, 0.5) << "a read waited " << slowest << " s";
}

// Issue 25: no drive call made under the device's mutex waits behind the worker's
// reconnection to a frozen controller. Off is accepted in FAULT and reaches the drive
// under that mutex; while it (or anything else) waited there for the drive's lock and
// then made a connection attempt of its own, every read and a Stop's reply waited too.
// Reads of every attribute and Stops, timed for 5 s against a frozen controller while a
// second client sends `meanwhile` again and again.
void reads_and_stops_do_not_wait_behind(const char* meanwhile, const char* rig_name) {
  LinkRig rig(rig_name);
  LineClient c = rig.daemon->client();
  ASSERT_EQ(state_now(c), "ON");
  const json listed = ask(c, {{"id", 75}, {"op", "list"}});
  ASSERT_EQ(listed["devices"].size(), 1u) << listed.dump();
  const std::vector<std::string> attributes = listed["devices"][0]["attributes"].get<std::vector<std::string>>();
  ASSERT_GT(attributes.size(), 20u) << listed.dump();
  rig.sim->process->signal(SIGSTOP);
  // Detected within the 1 s record timeout; from then on the worker's reconnection
  // attempts hold the drive's lock for the 1 s connection bound each.
  std::string state = state_now(c);
  for (int i = 0; i < 100 && state != "FAULT"; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    state = state_now(c);
  }
  ASSERT_EQ(state, "FAULT");
  // A second client sends the command meanwhile, again and again (it may be refused:
  // the link is down; it must not hold the device behind the network).
  std::atomic<bool> done{false};
  std::thread commander([&] {
    LineClient other = rig.daemon->client();
    while (!done.load()) {
      (void)command(other, meanwhile);
      std::this_thread::sleep_for(std::chrono::milliseconds(30));
    }
  });
  double slowest_read = 0, slowest_stop = 0;
  std::string slowest_name;
  const auto until = Clock::now() + std::chrono::seconds(5);
  while (Clock::now() < until) {
    for (const std::string& name : attributes) {
      const auto asked = Clock::now();
      const json r = ask(c, {{"id", 76}, {"op", "read"}, {"attrs", {name}}});
      const double took = std::chrono::duration<double>(Clock::now() - asked).count();
      EXPECT_TRUE(r.contains("values")) << name << ": " << r.dump();
      if (took > slowest_read) slowest_read = took, slowest_name = name;
    }
    const auto asked = Clock::now();
    (void)command(c, "Stop");  // answered (refused: the link is down), not necessarily ok
    slowest_stop = std::max(slowest_stop, std::chrono::duration<double>(Clock::now() - asked).count());
  }
  done = true;
  commander.join();
  rig.sim->process->signal(SIGCONT);
  std::printf("slowest read %.3f s (%s), slowest Stop %.3f s\n", slowest_read, slowest_name.c_str(), slowest_stop);
  // Before: a read waited up to 2 s (Off waited for the drive's lock behind the worker's
  // attempt, then made its own, under the device's mutex). A Stop makes a connection
  // attempt of its own (its exchanges bounded by 150 ms): that, and no more.
  EXPECT_LT(slowest_read, 0.2) << "reading " << slowest_name << " took " << slowest_read << " s, " << meanwhile
                                << " meanwhile";
  EXPECT_LT(slowest_stop, 0.4) << "a Stop took " << slowest_stop << " s, " << meanwhile << " meanwhile";
}

TEST(GalilLink, ReadsOfEveryAttributeAndAStopDoNotWaitBehindAReconnectionOrACommandMeanwhile) {
  reads_and_stops_do_not_wait_behind("Off", "galil_link_lock_order");
}

// Issue 25: a move sent as the controller froze waited under the device's mutex for the
// drive's lock, which the worker held through an exchange waiting out its 1 s timeout
// (the claim's heartbeat, every 0.25 s), and it held the gate that orders motion starts
// and stops meanwhile: a Stop sent after it waited with it.
TEST(GalilLink, AStopAfterAMoveToAControllerThatJustFrozeDoesNotWaitBehindTheMovesStart) {
  LinkRig rig("galil_link_frozen_start");
  LineClient c = rig.daemon->client();
  ASSERT_EQ(state_now(c), "ON");
  const auto before = rig.sim->truth();
  ASSERT_TRUE(before.has_value());
  rig.sim->process->signal(SIGSTOP);
  // The worker's wait for a record ends after 1 s; its heartbeat then waits 1 s more
  // with the drive's lock held, and the device is ON until that fails.
  std::this_thread::sleep_for(std::chrono::milliseconds(1250));
  json move;
  std::thread mover([&] {
    LineClient m = rig.daemon->client();
    move = command(m, "MoveTo", {{"z", 1}});
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  const auto asked = Clock::now();
  const json stop = command(c, "Stop");
  const double stop_s = std::chrono::duration<double>(Clock::now() - asked).count();
  mover.join();
  rig.sim->process->signal(SIGCONT);
  std::printf("Stop answered after %.3f s: %s; the move: %s\n", stop_s, stop.dump().c_str(), move.dump().c_str());
  // Before: until the heartbeat's timeout, ~0.6 s.
  EXPECT_LT(stop_s, 0.3) << "Stop answered after " << stop_s << " s: " << stop.dump();
  // Nothing moves once the controller answers again: the Stop came after the move.
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  const auto after = rig.sim->truth();
  ASSERT_TRUE(after.has_value());
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(after->legs[i], before->legs[i], 1e-4) << "leg " << i + 1 << " moved";
}

}  // namespace
}  // namespace hexapod::test
