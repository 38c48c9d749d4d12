// The clients against a hexapodd with access control (docs/security.md): loopback
// clients are observers, tokens made by the real hexapod-token give operator. The
// console without a token cannot move, with --token or HEXAPOD_TOKEN it can, a wrong
// token stops it with a message that does not show the token; the scan logs in,
// locks the device for its moves (another client's MoveTo gets LOCKED, its Stop is
// accepted and stops the scan) and leaves it unlocked.
#include <gtest/gtest.h>

#include <fstream>

#include "../integration/daemon_fixture.hpp"
#include "client_support.hpp"

namespace hexapod::test {
namespace {

constexpr double kStaticLinear = 1e-3;  // mm: the static threshold t1 (spec/m3-hexapod.md)
const auto kLimit = std::chrono::milliseconds(60000);
const std::string kWrongToken = "0123456789abcdef0123456789abcdef0123456789abcdef0123456789abcdef";

// A daemon whose loopback clients are observers, with two operator tokens.
struct GuardedDaemon {
  std::string alice;  // operator token
  std::string robot;  // operator token of the scan robot
  std::unique_ptr<Daemon> daemon;

  GuardedDaemon(const std::string& name, double time_scale = 20.0,
                const std::string& rules = R"([{"network": "127.0.0.1", "role": "observer"}])") {
    const std::string dir = scratch_dir(name);
    const std::string tokens = dir + "/tokens";
    alice = add_token(tokens, "alice", "operator");
    robot = add_token(tokens, "scan-robot", "operator");
    EXPECT_EQ(alice.size(), 64u);
    EXPECT_EQ(robot.size(), 64u);
    const std::string config = dir + "/hexapodd.json";
    std::ofstream(config) << R"({"server": {"bind": "127.0.0.1", "access": {"rules": )" << rules << R"(,
                                 "tokens_file": "tokens"}},
      "devices": [{"name": "sim/hexapod/m3", "hexapod": ")"
                          << source_path("config/m3.json") << R"(", "drive": {"type": "sim", "start_homed": true}}]})";
    daemon = std::make_unique<Daemon>(name, std::vector<std::string>{"--config", config}, time_scale, /*fresh=*/false);
  }
  Daemon& d() { return *daemon; }
  std::string port() const { return std::to_string(daemon->port); }

  // A raw protocol client logged in with `token`.
  LineClient operator_client(const std::string& token) {
    LineClient c = daemon->client();
    const json in = ask(c, {{"id", 1}, {"op", "login"}, {"token", token}});
    EXPECT_TRUE(in.value("ok", false)) << in.dump();
    return c;
  }
};

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

std::string console() { return client_path("hexapod-console"); }
std::string scanner() { return client_path("hexapod-scan"); }

TEST(ClientsAccess, TheConsoleWithoutATokenIsAnObserver) {
  GuardedDaemon g("clients_access_observer");
  const ProgramRun run = run_program(console(), {"--port", g.port(), "--no-history", "-k", "-c", "read z", "-c", "move z=0.3",
                                                 "-c", "lock"}, "", kLimit);
  EXPECT_EQ(run.status, 1) << run.out << run.err;
  EXPECT_TRUE(contains(run.out, "z = ")) << "an observer reads:\n" << run.out;
  EXPECT_TRUE(contains(run.err, "-c:2: ERROR PERMISSION_DENIED: command MoveTo needs the operator role")) << run.err;
  EXPECT_TRUE(contains(run.err, "-c:3: ERROR PERMISSION_DENIED")) << run.err;
  LineClient c = g.d().client();
  EXPECT_EQ(state_of(c), "ON");
  EXPECT_NEAR(read_value(c, "z"), 0.0, kStaticLinear);  // nothing moved
}

TEST(ClientsAccess, TheConsoleMovesWithATokenFromTheOptionOrTheEnvironment) {
  GuardedDaemon g("clients_access_console_token");
  ProgramRun run = run_program(console(), {"--port", g.port(), "--no-history", "--token", g.alice, "--sync", "-c", "move z=0.3",
                                           "-c", "stats"}, "", kLimit);
  ASSERT_EQ(run.status, 0) << run.out << run.err;
  EXPECT_TRUE(contains(run.out, "user = alice")) << run.out;
  EXPECT_TRUE(contains(run.out, "role = operator")) << run.out;
  LineClient c = g.d().client();
  EXPECT_NEAR(read_value(c, "z"), 0.3, kStaticLinear);

  run = run_program(console(), {"--port", g.port(), "--no-history", "--sync", "-c", "mvr z=-0.1"}, "", kLimit,
                    {{"HEXAPOD_TOKEN", g.alice}});
  ASSERT_EQ(run.status, 0) << run.out << run.err;
  EXPECT_NEAR(read_value(c, "z"), 0.2, kStaticLinear);
  EXPECT_FALSE(contains(run.out + run.err, g.alice));

  // --token wins over the environment.
  run = run_program(console(), {"--port", g.port(), "--no-history", "--token", g.alice, "-c", "ping"}, "", kLimit,
                    {{"HEXAPOD_TOKEN", kWrongToken}});
  EXPECT_EQ(run.status, 0) << run.out << run.err;
}

TEST(ClientsAccess, AWrongTokenStopsTheConsoleAndIsNeverShown) {
  GuardedDaemon g("clients_access_console_wrong");
  ProgramRun run = run_program(console(), {"--port", g.port(), "--no-history", "--token", kWrongToken, "-c", "read z"}, "",
                               kLimit);
  EXPECT_EQ(run.status, 2) << run.out << run.err;
  EXPECT_EQ(run.out, "");  // nothing ran
  EXPECT_TRUE(contains(run.err, "hexapod-console: 127.0.0.1:" + g.port() +
                                    " refused the token of --token: PERMISSION_DENIED: unknown token"))
      << run.err;
  EXPECT_FALSE(contains(run.err, kWrongToken));

  run = run_program(console(), {"--port", g.port(), "--no-history", "-c", "read z"}, "", kLimit, {{"HEXAPOD_TOKEN", kWrongToken}});
  EXPECT_EQ(run.status, 2) << run.out << run.err;
  EXPECT_TRUE(contains(run.err, "refused the token of HEXAPOD_TOKEN: PERMISSION_DENIED")) << run.err;
  EXPECT_FALSE(contains(run.err, kWrongToken));

  // The help shows no token, not even the one in the environment.
  run = run_program(console(), {"--help"}, "", kLimit, {{"HEXAPOD_TOKEN", g.alice}});
  EXPECT_EQ(run.status, 0);
  EXPECT_TRUE(contains(run.out, "--token")) << run.out;
  EXPECT_FALSE(contains(run.out + run.err, g.alice));

  // A login typed in a script is echoed without its token.
  run = run_program(console(), {"--port", g.port(), "--no-history", "--echo", "-c", "login " + g.alice, "-c", "lock", "-c",
                                "unlock"}, "", kLimit);
  EXPECT_EQ(run.status, 0) << run.out << run.err;
  EXPECT_TRUE(contains(run.out, "> login ****\nlogged in as alice (operator)\n")) << run.out;
  EXPECT_TRUE(contains(run.out, "locked sim/hexapod/m3")) << run.out;
  EXPECT_FALSE(contains(run.out + run.err, g.alice));
  const std::string log = read_text(g.d().dir + "/hexapodd.log");
  EXPECT_FALSE(contains(log, g.alice));
  EXPECT_FALSE(contains(log, kWrongToken));
}

TEST(ClientsAccess, TheConsoleShowsWhoHoldsALock) {
  GuardedDaemon g("clients_access_console_locked");
  LineClient holder = g.operator_client(g.robot);
  ASSERT_TRUE(ask(holder, {{"id", 2}, {"op", "lock"}})["ok"].get<bool>());
  ProgramRun run = run_program(console(), {"--port", g.port(), "--no-history", "--token", g.alice, "-c", "move z=0.3"}, "", kLimit);
  EXPECT_EQ(run.status, 1) << run.out << run.err;
  EXPECT_TRUE(contains(run.err, "-c:1: ERROR LOCKED: command MoveTo: sim/hexapod/m3 is locked by scan-robot (operator)"))
      << run.err;
  // Stop is still accepted from another operator.
  run = run_program(console(), {"--port", g.port(), "--no-history", "--token", g.alice, "-c", "stop"}, "", kLimit);
  EXPECT_EQ(run.status, 0) << run.out << run.err;
  EXPECT_NEAR(read_value(holder, "z"), 0.0, kStaticLinear);
}

TEST(ClientsAccess, AScanWithLockHoldsTheDeviceAndAnotherClientsStopEndsIt) {
  GuardedDaemon g("clients_access_scan_lock", 5.0);
  LineClient other = g.operator_client(g.alice);
  const std::string spec = g.d().dir + "/locked.spec";
  // The first point is 3 mm away: a move long enough to be seen and stopped.
  ChildProcess scan(scanner(), {"--port", g.port(), "--token", g.robot, "--lock", "--progress", "lines", "-o", spec, "ascan",
                                "z", "3", "3.5", "1", "0.1"},
                    g.d().dir + "/scan.err");
  ASSERT_TRUE(scan.wait_for("scan 1:", std::chrono::milliseconds(30000)).has_value()) << read_text(g.d().dir + "/scan.err");
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (state_of(other) != "MOVING" && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  ASSERT_EQ(state_of(other), "MOVING");

  const json state = ask(other, {{"id", 3}, {"op", "state"}});
  EXPECT_TRUE(contains(state.value("locked_by", ""), "scan-robot")) << state.dump();
  const json move = ask(other, {{"id", 4}, {"op", "command"}, {"name", "MoveTo"}, {"arg", {{"z", 0.0}}}});
  EXPECT_EQ(move["error"]["reason"], "LOCKED") << move.dump();
  EXPECT_TRUE(contains(move["error"].value("desc", ""), "locked by scan-robot (operator)")) << move.dump();
  const json stop = ask(other, {{"id", 5}, {"op", "command"}, {"name", "Stop"}});
  EXPECT_TRUE(stop.value("ok", false)) << stop.dump();

  const auto status = scan.wait(std::chrono::milliseconds(30000));
  ASSERT_TRUE(status.has_value());
  const std::string err = read_text(g.d().dir + "/scan.err");
  EXPECT_EQ(*status, 1) << err;
  EXPECT_TRUE(contains(err, "point 1 of 2 (z=3.000000): the move was stopped before it reached the point")) << err;
  EXPECT_FALSE(contains(err, g.robot));
  EXPECT_LT(read_value(other, "z"), 3.0 - kStaticLinear);  // stopped on the way

  // The lock ended with the scan: the other client moves, state names no holder.
  EXPECT_FALSE(ask(other, {{"id", 6}, {"op", "state"}}).contains("locked_by"));
  const json back = ask(other, {{"id", 7}, {"op", "command"}, {"name", "MoveTo"}, {"arg", {{"z", 0.0}}}});
  EXPECT_TRUE(back.value("ok", false)) << back.dump();
  EXPECT_EQ(wait_not_moving(other), "ON");

  // The data file says who scanned and that the device was locked; never the token.
  const std::string text = read_text(spec);
  EXPECT_TRUE(contains(text, "#C user scan-robot (operator), sim/hexapod/m3 locked for the scan")) << text;
  EXPECT_TRUE(contains(text, "#C point 1 (z=3.000000) failed: the move was stopped")) << text;
  EXPECT_FALSE(contains(text, g.robot));
}

TEST(ClientsAccess, AScanWithLockCompletesAndUnlocks) {
  GuardedDaemon g("clients_access_scan_done");
  const std::string spec = g.d().dir + "/done.spec";
  const ProgramRun run = run_program(scanner(), {"--port", g.port(), "--lock", "-o", spec, "dscan", "z", "-0.1", "0.1", "2", "0.05"},
                                     "", kLimit, {{"HEXAPOD_TOKEN", g.robot}});
  ASSERT_EQ(run.status, 0) << run.out << run.err;
  const SpecFile file = read_spec(spec);
  ASSERT_EQ(file.scans.size(), 1u);
  EXPECT_EQ(file.scans[0].rows.size(), 3u);
  LineClient other = g.operator_client(g.alice);
  EXPECT_FALSE(ask(other, {{"id", 2}, {"op", "state"}}).contains("locked_by"));
  EXPECT_TRUE(ask(other, {{"id", 3}, {"op", "lock"}})["ok"].get<bool>());  // free to take
  const std::string log = read_text(g.d().dir + "/hexapodd.log");
  EXPECT_TRUE(contains(log, "scan-robot (operator) from 127.0.0.1")) << log;
  EXPECT_TRUE(contains(log, "unlocked sim/hexapod/m3")) << log;
}

TEST(ClientsAccess, AScanStopsBeforeMovingWhenTheLockIsTaken) {
  GuardedDaemon g("clients_access_scan_refused");
  LineClient holder = g.operator_client(g.alice);
  ASSERT_TRUE(ask(holder, {{"id", 2}, {"op", "lock"}})["ok"].get<bool>());
  const std::string spec = g.d().dir + "/refused.spec";
  ProgramRun run = run_program(scanner(), {"--port", g.port(), "--token", g.robot, "--lock", "-o", spec, "ascan", "z", "0",
                                           "0.2", "2", "0.05"}, "", kLimit);
  EXPECT_EQ(run.status, 3) << run.out << run.err;
  EXPECT_TRUE(contains(run.err, "hexapod-scan: cannot lock sim/hexapod/m3 for the scan: LOCKED: "))
      << run.err;
  EXPECT_TRUE(contains(run.err, "locked by alice (operator)")) << run.err;
  EXPECT_TRUE(contains(run.err, "Nothing was moved")) << run.err;
  EXPECT_FALSE(std::filesystem::exists(spec));
  EXPECT_NEAR(read_value(holder, "z"), 0.0, kStaticLinear);

  // Without --lock, the locked device refuses the first move: the scan stops there, saying who holds it.
  run = run_program(scanner(), {"--port", g.port(), "--token", g.robot, "-o", spec, "ascan", "z", "0", "0.2", "2", "0.05"}, "",
                    kLimit);
  EXPECT_EQ(run.status, 3) << run.out << run.err;
  EXPECT_TRUE(contains(run.err, "point 1 of 3 (z=0.000000) refused: LOCKED: command MoveTo: sim/hexapod/m3 is locked by "
                                "alice (operator)"))
      << run.err;
  EXPECT_TRUE(contains(run.err, "The scan stops before moving there")) << run.err;
  EXPECT_NEAR(read_value(holder, "z"), 0.0, kStaticLinear);
}

TEST(ClientsAccess, ALockTakenMidScanStopsTheScanWithTheHoldersName) {
  GuardedDaemon g("clients_access_scan_midway");
  LineClient other = g.operator_client(g.alice);
  const std::string spec = g.d().dir + "/midway.spec";
  ChildProcess scan(scanner(), {"--port", g.port(), "--token", g.robot, "--progress", "lines", "-o", spec, "ascan", "z", "0",
                                "0.4", "4", "0.5"},
                    g.d().dir + "/scan.err");
  ASSERT_TRUE(scan.wait_for("point 1/5", std::chrono::milliseconds(30000)).has_value()) << read_text(g.d().dir + "/scan.err");
  ASSERT_TRUE(ask(other, {{"id", 2}, {"op", "lock"}})["ok"].get<bool>());
  const auto status = scan.wait(std::chrono::milliseconds(30000));
  ASSERT_TRUE(status.has_value());
  const std::string err = read_text(g.d().dir + "/scan.err");
  EXPECT_EQ(*status, 3) << err;
  EXPECT_TRUE(contains(err, "refused: LOCKED: command MoveTo: sim/hexapod/m3 is locked by alice (operator)")) << err;
  const SpecFile file = read_spec(spec);
  ASSERT_EQ(file.scans.size(), 1u);
  EXPECT_GE(file.scans[0].rows.size(), 1u);
  EXPECT_LT(file.scans[0].rows.size(), 5u);
}

TEST(ClientsAccess, AWrongTokenStopsTheScanBeforeAnything) {
  GuardedDaemon g("clients_access_scan_wrong");
  const std::string spec = g.d().dir + "/wrong.spec";
  ProgramRun run = run_program(scanner(), {"--port", g.port(), "--token", kWrongToken, "--lock", "-o", spec, "ascan", "z", "0",
                                           "0.2", "2", "0.05"}, "", kLimit);
  EXPECT_EQ(run.status, 2) << run.out << run.err;
  EXPECT_TRUE(contains(run.err, "hexapod-scan: 127.0.0.1:" + g.port() +
                                    " refused the token of --token: PERMISSION_DENIED: unknown token"))
      << run.err;
  EXPECT_FALSE(contains(run.out + run.err, kWrongToken));
  EXPECT_FALSE(std::filesystem::exists(spec));
  // Without a token the scan is an observer's: checks pass, the first move is refused.
  run = run_program(scanner(), {"--port", g.port(), "ascan", "z", "0", "0.2", "2", "0.05"}, "", kLimit);
  EXPECT_EQ(run.status, 3) << run.out << run.err;
  EXPECT_TRUE(contains(run.err, "refused: PERMISSION_DENIED: command MoveTo needs the operator role")) << run.err;
}

TEST(ClientsAccess, AnAddressTheListDoesNotNameIsTurnedAwayWithTheReason) {
  GuardedDaemon g("clients_access_turned_away", 20.0, R"([{"network": "10.0.0.0/8", "role": "operator"}])");
  ProgramRun run = run_program(console(), {"--port", g.port(), "--no-history", "-c", "read z"}, "", kLimit);
  EXPECT_EQ(run.status, 2) << run.out << run.err;
  EXPECT_TRUE(contains(run.err, "hexapod-console: PERMISSION_DENIED: ")) << run.err;
  run = run_program(scanner(), {"--port", g.port(), "ascan", "z", "0", "0.2", "2", "0.05"}, "", kLimit);
  EXPECT_EQ(run.status, 2) << run.out << run.err;
  EXPECT_TRUE(contains(run.err, "hexapod-scan: PERMISSION_DENIED: ")) << run.err;
}

}  // namespace
}  // namespace hexapod::test
