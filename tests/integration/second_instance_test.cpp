// A second hexapodd started by mistake on a running one's port, state directory or
// Galil controller exits 2 naming what is held, and disturbs nothing: the first
// one's move completes, its properties file is untouched, and the controller sees
// no new connection (a drive's first connection stops leftover motion).
// The controller keeps its own claim (hxown/hxbeat, galil_claim.hpp): a daemon that
// reaches it by another address (which the local lock file cannot see, nor a second
// host), or after the lock file was unlinked, reads the claim and exits 2 naming the
// owner, having sent nothing that moves (galil-sim's --log-commands says what it sent);
// a stale claim (its owner killed) is taken, logged; an owner whose claim was taken
// while it was frozen goes to FAULT naming the new owner and sends nothing that moves.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fmt/format.h>

#include <sys/socket.h>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "galil_sim_process.hpp"

namespace hexapod::test {
namespace {

using ::testing::HasSubstr;

std::string read_file(const std::string& path) {  // "" when missing
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// galil-sim, homed, in real time (a move lasts seconds), with its control port; also on
// 127.0.0.2 (one controller by two addresses), every command line logged with the
// address it came to.
struct HomedGalilSim : GalilSimProcess {
  explicit HomedGalilSim(const std::string& dir)
      : GalilSimProcess(dir + "/galil-sim.log",
                        {"--start-homed", "--time-scale", "1", "--also-bind", "127.0.0.2", "--log-commands"}) {}
  // DMC connections accepted since the emulator started (its control port's `status`).
  int accepted_connections() const {
    LineClient c;
    if (!c.connect(control_port)) return -1;
    const auto line = c.request("status");
    if (!line) return -1;
    const auto at = line->find(" accepted ");
    return at == std::string::npos ? -1 : std::stoi(line->substr(at + 10));
  }
  struct Command {
    std::string address;
    char handle = '?';
    std::string line;
  };
  // Every command line so far, in order ("galil-sim: command ADDRESS handle H: LINE").
  std::vector<Command> commands() const {
    std::vector<Command> out;
    std::istringstream in(read_file(log));
    const std::string prefix = "galil-sim: command ";
    for (std::string line; std::getline(in, line);) {
      if (line.rfind(prefix, 0) != 0) continue;
      std::istringstream fields(line.substr(prefix.size()));
      Command c;
      std::string word;
      fields >> c.address >> word >> c.handle;
      const auto colon = line.find(": ", prefix.size());
      if (colon == std::string::npos) continue;
      c.line = line.substr(colon + 2);
      out.push_back(c);
    }
    return out;
  }
  // The lines that came to `address`, from the `from`-th command on.
  std::vector<std::string> commands_to(const std::string& address, std::size_t from = 0) const {
    std::vector<std::string> lines;
    const auto all = commands();
    for (std::size_t i = from; i < all.size(); ++i)
      if (all[i].address == address) lines.push_back(all[i].line);
    return lines;
  }
};

// What a daemon that does not own the controller may send: identification and reads of
// the homed flag and the claim (and, once it owned it, the heartbeat that finds it lost).
bool sends_nothing_that_moves(const std::vector<std::string>& lines, std::string& first_other) {
  static const std::vector<std::string> allowed = {
      "^R^V", "QZ", "WH", "MG hxhomed", "MG hxown,hxbeat,TIME", "MG hxown", "MG hxhost", "TC1", "hxbeat=TIME;MG hxown"};
  for (const std::string& line : lines) {
    if (std::find(allowed.begin(), allowed.end(), line) != allowed.end()) continue;
    first_other = line;
    return false;
  }
  return true;
}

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

// --- the claim in the controller (issue 24, items 1 and 9) ---------------------------

const std::string kConfig = source_path("config/hexapodd.json");

void wait_for_state(LineClient& c, const std::string& wanted, std::chrono::milliseconds limit) {
  const auto until = std::chrono::steady_clock::now() + limit;
  while (state_of(c) != wanted && std::chrono::steady_clock::now() < until)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
}

// hexapodd.json's device on galil-sim at 127.0.0.1:PORT, claims stale after `stale_s`.
std::string galil_config(const std::string& dir, int port, double stale_s) {
  json config = json::parse(read_file(kConfig));
  json& device = config["devices"][0];
  device["hexapod"] = source_path("config/m3.json");
  device["drive"] = {{"type", "galil"}, {"host", "127.0.0.1"}, {"port", port}, {"claim_stale_s", stale_s}};
  const std::string path = dir + "/galil.json";
  std::ofstream(path) << config.dump(2);
  return path;
}

void expect_move_completed_without_replan(LineClient& c, const std::string& log) {
  EXPECT_EQ(state_of(c), "MOVING");
  EXPECT_EQ(wait_not_moving(c, std::chrono::milliseconds(30000)), "ON");
  const json status = ask(c, {{"id", 2}, {"op", "status"}});
  EXPECT_THAT(status.value("status", ""), HasSubstr("move complete")) << status.dump();
  EXPECT_NEAR(read_value(c, "z"), 2.0, 0.01);
  const std::string text = read_file(log);
  EXPECT_EQ(text.find("re-plan"), std::string::npos) << "the first move was disturbed: " << log;
  EXPECT_EQ(text.find("link re-established"), std::string::npos) << log;
}

TEST(ControllerClaim, ADaemonReachingTheControllerByAnotherAddressExitsTwoNamingTheOwner) {
  const std::string dir = scratch_dir("claim_two_addresses");
  HomedGalilSim sim(dir);
  ASSERT_GT(sim.port, 0);
  Daemon first("claim_two_addresses_first", {"--drive", "galil:127.0.0.1:" + std::to_string(sim.port)}, 1.0);
  LineClient c = first.client();
  wait_for_state(c, "ON", std::chrono::milliseconds(15000));
  ASSERT_EQ(state_of(c), "ON");
  ASSERT_TRUE(ask(c, {{"id", 1}, {"op", "command"}, {"name", "MoveTo"}, {"arg", {{"z", 2}}}}).value("ok", false));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // well into the move

  // Another address of the same controller: another lock file; the controller's claim holds.
  const SecondRun second =
      run_second(dir + "/second.log", {"--config", kConfig, "--port", "0", "--state-dir", dir + "/second_state",
                                       "--drive", "galil:127.0.0.2:" + std::to_string(sim.port)});
  EXPECT_EQ(second.exit_status, 2) << second.stderr_text;
  EXPECT_THAT(second.stderr_text,
              HasSubstr(fmt::format("hexapodd: the Galil controller 127.0.0.2:{} (of sim/hexapod/m3) is claimed by "
                                    "hexapodd pid {} on this host",
                                    sim.port, first.process->pid())));
  EXPECT_THAT(second.stderr_text, HasSubstr("nothing was sent that moves"));
  const auto sent = sim.commands_to("127.0.0.2");
  EXPECT_FALSE(sent.empty()) << "the second daemon read the claim on the controller";
  std::string other;
  EXPECT_TRUE(sends_nothing_that_moves(sent, other)) << "the second daemon sent '" << other << "'";
  expect_move_completed_without_replan(c, first.dir + "/hexapodd.log");
  EXPECT_THAT(
      read_file(first.dir + "/hexapodd.log"),
      HasSubstr(fmt::format("galil: claimed the controller as hexapodd pid {} on host ", first.process->pid())));

  // An orderly stop gives the claim back: the next daemon, by either address, need not wait.
  first.process->signal(SIGTERM);
  EXPECT_EQ(first.process->wait(std::chrono::milliseconds(10000)), 0);
  EXPECT_THAT(read_file(first.dir + "/hexapodd.log"), HasSubstr("galil: released the controller's claim"));
  Daemon next("claim_two_addresses_next", {"--drive", "galil:127.0.0.2:" + std::to_string(sim.port)}, 1.0);
  LineClient n = next.client();
  wait_for_state(n, "ON", std::chrono::milliseconds(15000));
  EXPECT_EQ(state_of(n), "ON");
  EXPECT_THAT(read_file(next.dir + "/hexapodd.log"), HasSubstr("; it was unclaimed"));
}

TEST(ControllerClaim, WithTheLockFileUnlinkedASecondDaemonStillExitsTwo) {
  const std::string dir = scratch_dir("claim_lock_unlinked");
  HomedGalilSim sim(dir);
  ASSERT_GT(sim.port, 0);
  const std::string drive = "galil:127.0.0.1:" + std::to_string(sim.port);
  Daemon first("claim_lock_unlinked_first", {"--drive", drive}, 1.0);
  LineClient c = first.client();
  wait_for_state(c, "ON", std::chrono::milliseconds(15000));
  ASSERT_EQ(state_of(c), "ON");
  ASSERT_TRUE(ask(c, {{"id", 1}, {"op", "command"}, {"name", "MoveTo"}, {"arg", {{"z", 2}}}}).value("ok", false));
  const std::vector<std::string> args = {"--config",           kConfig,   "--port", "0", "--state-dir",
                                         dir + "/other_state", "--drive", drive};
  // The lock file refuses first and says where it is; a tmp cleaner then removes it.
  const SecondRun locked = run_second(dir + "/locked.log", args);
  ASSERT_EQ(locked.exit_status, 2);
  const std::string held = fmt::format("is driven by hexapodd pid {} (", first.process->pid());
  const auto at = locked.stderr_text.find(held);
  ASSERT_NE(at, std::string::npos) << locked.stderr_text;
  const auto begin = at + held.size();
  const std::string lock_file = locked.stderr_text.substr(begin, locked.stderr_text.find(')', begin) - begin);
  ASSERT_TRUE(std::filesystem::remove(lock_file)) << lock_file;

  const auto before = sim.commands();
  std::set<char> first_handles;
  for (const auto& command : before) first_handles.insert(command.handle);
  const SecondRun second = run_second(dir + "/second.log", args);
  EXPECT_EQ(second.exit_status, 2) << second.stderr_text;
  EXPECT_THAT(second.stderr_text,
              HasSubstr(fmt::format("is claimed by hexapodd pid {} on this host", first.process->pid())));
  std::vector<std::string> sent;
  const auto after = sim.commands();
  for (std::size_t i = before.size(); i < after.size(); ++i)
    if (!first_handles.contains(after[i].handle)) sent.push_back(after[i].line);
  EXPECT_FALSE(sent.empty());
  std::string other;
  EXPECT_TRUE(sends_nothing_that_moves(sent, other)) << "the second daemon sent '" << other << "'";
  expect_move_completed_without_replan(c, first.dir + "/hexapodd.log");
}


// The first daemon on galil-sim by 127.0.0.1 (claims stale after 2 s), ON, then SIGKILLed:
// its claim stays on the controller, unreleased.
struct KilledOwner {
  std::string config;
  int pid = 0;
  KilledOwner(const std::string& name, const std::string& dir, int sim_port)
      : config(galil_config(dir, sim_port, 2.0)) {
    Daemon first(name, {"--config", config}, 1.0);
    LineClient c = first.client();
    wait_for_state(c, "ON", std::chrono::milliseconds(15000));
    EXPECT_EQ(state_of(c), "ON");
    pid = first.process->pid();
    first.process->signal(SIGKILL);
    EXPECT_TRUE(first.process->wait(std::chrono::milliseconds(5000)).has_value());
  }
};

TEST(ControllerClaim, AKilledDaemonOfAnotherHostHoldsItsClaimUntilStaleThenItIsTakenAndLogged) {
  const std::string dir = scratch_dir("claim_stale");
  HomedGalilSim sim(dir);
  ASSERT_GT(sim.port, 0);
  const KilledOwner killed("claim_stale_first", dir, sim.port);
  // Its claim as a daemon of another host would leave it (hxhost is the owner host's):
  // a pid that runs nothing here proves nothing there.
  ASSERT_EQ(raw_galil(sim.port, "hxhost=7"), ":");
  const std::string other = "galil:127.0.0.2:" + std::to_string(sim.port);
  const SecondRun too_early =
      run_second(dir + "/too_early.log",
                 {"--config", killed.config, "--port", "0", "--state-dir", dir + "/early_state", "--drive", other});
  EXPECT_EQ(too_early.exit_status, 2) << "within claim_stale_s the claim is live: " << too_early.stderr_text;
  EXPECT_THAT(too_early.stderr_text, HasSubstr(fmt::format("is claimed by hexapodd pid {} on this host", killed.pid)));

  std::this_thread::sleep_for(std::chrono::milliseconds(2500));  // past claim_stale_s (2 s)
  Daemon taker("claim_stale_taker", {"--config", killed.config, "--drive", other}, 1.0);
  LineClient c = taker.client();
  wait_for_state(c, "ON", std::chrono::milliseconds(15000));
  EXPECT_EQ(state_of(c), "ON");
  EXPECT_THAT(read_file(taker.dir + "/hexapodd.log"),
              HasSubstr(fmt::format("galil: took over the stale claim of hexapodd pid {} on this host", killed.pid)));
}

TEST(ControllerClaim, AKilledDaemonRestartedOnItsHostTakesItsClaimAtOnce) {
  // systemd restarts a crashed hexapodd after 2 s (RestartSec) and takes exit 2 as final:
  // the successor must not wait for the claim to go stale.
  const std::string dir = scratch_dir("claim_dead");
  HomedGalilSim sim(dir);
  ASSERT_GT(sim.port, 0);
  const KilledOwner killed("claim_dead_first", dir, sim.port);
  Daemon successor("claim_dead_successor",
                   {"--config", killed.config, "--drive", "galil:127.0.0.2:" + std::to_string(sim.port)}, 1.0);
  LineClient c = successor.client();
  wait_for_state(c, "ON", std::chrono::milliseconds(15000));
  EXPECT_EQ(state_of(c), "ON");
  EXPECT_THAT(read_file(successor.dir + "/hexapodd.log"),
              HasSubstr(fmt::format("galil: took over the claim of hexapodd pid {} on this host", killed.pid)));
}

TEST(ControllerClaim, AnOwnerWhoseClaimWasTakenWhileFrozenFaultsNamingTheNewOwnerAndSendsNothingThatMoves) {
  const std::string dir = scratch_dir("claim_frozen");
  HomedGalilSim sim(dir);
  ASSERT_GT(sim.port, 0);
  const std::string config = galil_config(dir, sim.port, 2.0);
  Daemon first("claim_frozen_first", {"--config", config}, 1.0);
  LineClient c = first.client();
  wait_for_state(c, "ON", std::chrono::milliseconds(15000));
  ASSERT_EQ(state_of(c), "ON");
  first.process->signal(SIGSTOP);
  std::this_thread::sleep_for(std::chrono::milliseconds(2500));  // its heartbeat stale
  Daemon second("claim_frozen_second", {"--config", config, "--drive", "galil:127.0.0.2:" + std::to_string(sim.port)},
                1.0);
  LineClient c2 = second.client();
  wait_for_state(c2, "ON", std::chrono::milliseconds(15000));
  ASSERT_EQ(state_of(c2), "ON");
  EXPECT_THAT(
      read_file(second.dir + "/hexapodd.log"),
      HasSubstr(fmt::format("galil: took over the stale claim of hexapodd pid {} on this host", first.process->pid())));
  const std::size_t before = sim.commands().size();
  first.process->signal(SIGCONT);
  wait_for_state(c, "FAULT", std::chrono::milliseconds(10000));
  EXPECT_EQ(state_of(c), "FAULT");
  const json status = ask(c, {{"id", 3}, {"op", "status"}});
  EXPECT_THAT(status.value("status", ""), HasSubstr(fmt::format("hexapodd pid {} on this host", second.process->pid())))
      << status.dump();
  // Init: the claim read again, refused again, nothing sent that moves.
  (void)ask(c, {{"id", 4}, {"op", "command"}, {"name", "Init"}});
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));  // reconnection attempts
  EXPECT_EQ(state_of(c), "FAULT");
  std::string other;
  const auto sent = sim.commands_to("127.0.0.1", before);
  EXPECT_FALSE(sent.empty());
  EXPECT_TRUE(sends_nothing_that_moves(sent, other)) << "the old owner sent '" << other << "'";
  EXPECT_EQ(state_of(c2), "ON") << "the new owner goes on undisturbed";
}

TEST(ControllerClaim, AClaimStaleTimeOutsideItsRangeIsRefusedNamingIt) {
  const std::string dir = scratch_dir("claim_config");
  const std::string config = galil_config(dir, 23, 1.0);
  const SecondRun checked = run_second(dir + "/check.log", {"--check-config", config});
  EXPECT_EQ(checked.exit_status, 1);
  ChildProcess daemon(hexapodd_path(), {"--config", config, "--port", "0", "--state-dir", dir + "/state"},
                      dir + "/run.log");
  EXPECT_EQ(daemon.wait(std::chrono::milliseconds(15000)), 2);
  EXPECT_THAT(read_file(dir + "/run.log"),
              HasSubstr("devices[0].drive.claim_stale_s: must be in [2, 3600] s (a claim's heartbeat comes at least "
                        "every second), got 1"));
}

}  // namespace
}  // namespace hexapod::test
