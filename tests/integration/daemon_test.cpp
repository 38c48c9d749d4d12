// hexapodd as a process on loopback, through both protocol forms.
#include <gtest/gtest.h>

#include <csignal>
#include <filesystem>
#include <fstream>

#include "daemon_fixture.hpp"

namespace hexapod::test {
namespace {

constexpr double kStaticLinear = 1e-3;  // mm, the thesis' static t1

TEST(Daemon, ReadsTheSixAxesAtHome) {
  Daemon d("read_home");
  LineClient c = d.client();
  json r = ask(c, {{"id", 1}, {"op", "read"}, {"device", "sim/hexapod/m3"}, {"attrs", {"z"}}});
  ASSERT_TRUE(r["ok"].get<bool>()) << r.dump();
  EXPECT_EQ(r["id"], 1);
  EXPECT_NEAR(r["values"]["z"]["value"].get<double>(), 0.0, kStaticLinear);
  EXPECT_EQ(r["values"]["z"]["quality"], "VALID");
  EXPECT_GT(r["values"]["z"]["time"].get<double>(), 1.7e9);
  r = ask(c, {{"id", 2}, {"op", "read"}, {"attrs", {"x", "y", "z", "theta", "phi", "psi", "leg_lengths", "homed", "State"}}});
  ASSERT_TRUE(r["ok"].get<bool>()) << r.dump();
  EXPECT_EQ(r["values"]["leg_lengths"]["value"].size(), 6u);
  EXPECT_NEAR(r["values"]["leg_lengths"]["value"][0].get<double>(), 754.0, 1e-3);
  EXPECT_EQ(r["values"]["State"]["value"], "ON");
}

TEST(Daemon, WriteMovesAndTheEstimateMatchesThePlantTruth) {
  Daemon d("write_move");
  LineClient c = d.client();
  json r = ask(c, {{"id", 2}, {"op", "write"}, {"attr", "z"}, {"value", 0.2}});
  ASSERT_TRUE(r["ok"].get<bool>()) << r.dump();
  EXPECT_EQ(r["id"], 2);
  EXPECT_EQ(state_of(c), "MOVING");
  ASSERT_EQ(wait_not_moving(c), "ON");
  r = ask(c, {{"id", 3}, {"op", "read"}, {"attrs", {"position", "sim_true_position"}}});
  ASSERT_TRUE(r["ok"].get<bool>());
  const json estimate = r["values"]["position"]["value"];
  const json truth = r["values"]["sim_true_position"]["value"];
  EXPECT_NEAR(estimate[2].get<double>(), 0.2, kStaticLinear);
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(estimate[a].get<double>(), truth[a].get<double>(), 1e-3) << a;
  for (int a = 3; a < 6; ++a) EXPECT_NEAR(estimate[a].get<double>(), truth[a].get<double>(), 1e-6 * 57.3) << a;
}

TEST(Daemon, MoveToStopMidMoveAndRefusedWritesWhileMoving) {
  Daemon d("stop_mid", {}, 5.0);
  LineClient c = d.client();
  json r = ask(c, {{"id", 4}, {"op", "command"}, {"name", "MoveTo"}, {"arg", {{"z", 3.0}, {"x", 1.0}}}});
  ASSERT_TRUE(r["ok"].get<bool>()) << r.dump();
  // A setting cannot change during a move (an axis write would retarget it: issue 26).
  r = ask(c, {{"id", 5}, {"op", "write"}, {"attr", "velocity"}, {"value", 0.1}});
  ASSERT_FALSE(r["ok"].get<bool>());
  EXPECT_EQ(r["error"]["reason"], "NOT_ALLOWED");
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  r = ask(c, {{"id", 6}, {"op", "command"}, {"name", "Stop"}});
  ASSERT_TRUE(r["ok"].get<bool>()) << r.dump();
  ASSERT_EQ(wait_not_moving(c), "ON");
  const double z = read_value(c, "z");
  const double x = read_value(c, "x");
  EXPECT_GT(z, 0.0);
  EXPECT_LT(z, 2.9);
  // Stopped on the straight line from home to (1, 0, 3): x = z / 3.
  EXPECT_NEAR(x, z / 3.0, 2e-3);
}

TEST(Daemon, SubscribersReceiveEventsWhileMoving) {
  Daemon d("events", {}, 2.0);
  LineClient watcher = d.client();
  json r = ask(watcher, {{"id", 7}, {"op", "subscribe"}, {"attr", "z"}, {"event", "periodic"}, {"period", 0.02}});
  ASSERT_TRUE(r["ok"].get<bool>()) << r.dump();
  LineClient mover = d.client();
  ASSERT_TRUE(ask(mover, {{"id", 8}, {"op", "write"}, {"attr", "z"}, {"value", 0.5}})["ok"].get<bool>());
  int events = 0;
  int changing = 0;
  double last = 0;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (std::chrono::steady_clock::now() < deadline && events < 400) {
    auto line = watcher.read_line(std::chrono::milliseconds(2000));
    if (!line) break;
    json e = json::parse(*line, nullptr, false);
    if (e.is_discarded() || !e.contains("event")) continue;
    ++events;
    if (e["quality"] == "CHANGING") ++changing;
    last = e["value"].get<double>();
    if (e["quality"] == "VALID" && std::abs(last - 0.5) < 1e-3 && changing > 0) break;
  }
  EXPECT_GT(events, 5);
  EXPECT_GT(changing, 0);
  EXPECT_NEAR(last, 0.5, 1e-3);
}

TEST(Daemon, CheckMoveOfUnreachablePosesGivesEveryReason) {
  Daemon d("checkmove");
  LineClient c = d.client();
  json r = ask(c, {{"id", 3}, {"op", "command"}, {"name", "CheckMove"}, {"arg", {{"z", 100}}}});
  ASSERT_TRUE(r["ok"].get<bool>()) << r.dump();
  EXPECT_FALSE(r["result"]["reachable"].get<bool>());
  EXPECT_NE(r["result"]["reasons"][0].get<std::string>().find("z = 100 mm is above the maximum 40 mm"), std::string::npos);
  r = ask(c, {{"id", 9}, {"op", "write"}, {"attr", "z"}, {"value", 100}});
  ASSERT_FALSE(r["ok"].get<bool>());
  EXPECT_EQ(r["error"]["reason"], "OUT_OF_RANGE");
  EXPECT_NE(r["error"]["desc"].get<std::string>().find("z = 100 mm is above the maximum 40 mm"), std::string::npos);
  EXPECT_EQ(state_of(c), "ON");
}

TEST(Daemon, BadInputGetsItsErrorAndLeavesOthersWorking) {
  Daemon d("bad_input");
  LineClient bad = d.client();
  LineClient good = d.client();
  auto reply = bad.request("{\"id\": 1, \"op\": ");
  ASSERT_TRUE(reply);
  EXPECT_NE(reply->find("BAD_REQUEST"), std::string::npos) << *reply;
  json r = ask(bad, {{"id", 2}, {"op", "read"}, {"attrs", {"nope"}}});
  EXPECT_EQ(r["error"]["reason"], "UNKNOWN_ATTRIBUTE") << r.dump();
  r = ask(bad, {{"id", 3}, {"op", "read"}, {"device", "no/such/device"}, {"attrs", {"z"}}});
  EXPECT_EQ(r["error"]["reason"], "UNKNOWN_DEVICE") << r.dump();
  r = ask(bad, {{"id", 4}, {"op", "write"}, {"attr", "z"}, {"value", "NaN"}});
  EXPECT_FALSE(r["ok"].get<bool>()) << r.dump();
  reply = bad.request("write z nan");
  ASSERT_TRUE(reply);
  EXPECT_EQ(reply->rfind("ERROR", 0), 0u) << *reply;
  ASSERT_TRUE(bad.send_line(std::string(100000, 'x')));
  reply = bad.read_line();
  ASSERT_TRUE(reply);
  EXPECT_NE(reply->find("LINE_TOO_LONG"), std::string::npos) << *reply;
  r = ask(bad, {{"id", 5}, {"op", "ping"}});
  EXPECT_TRUE(r["ok"].get<bool>()) << r.dump();
  r = ask(good, {{"id", 6}, {"op", "read"}, {"attrs", {"z"}}});
  EXPECT_TRUE(r["ok"].get<bool>()) << r.dump();
  EXPECT_EQ(state_of(good), "ON");
}

TEST(Daemon, TextConsoleSession) {
  Daemon d("console");
  LineClient c = d.client();
  auto reply = c.request("state");
  ASSERT_TRUE(reply);
  EXPECT_NE(reply->find("ON"), std::string::npos) << *reply;
  reply = c.request("move z=0.1");
  ASSERT_TRUE(reply);
  EXPECT_EQ(reply->rfind("ERROR", 0), std::string::npos) << *reply;
  ASSERT_EQ(wait_not_moving(c), "ON");
  reply = c.request("read z");
  ASSERT_TRUE(reply);
  EXPECT_NE(reply->find("0.1"), std::string::npos) << *reply;
  reply = c.request("move z=100");
  ASSERT_TRUE(reply);
  EXPECT_EQ(reply->rfind("ERROR OUT_OF_RANGE", 0), 0u) << *reply;
  reply = c.request("frobnicate");
  ASSERT_TRUE(reply);
  EXPECT_EQ(reply->rfind("ERROR", 0), 0u) << *reply;
}

TEST(Daemon, ManyClientsAtOnce) {
  Daemon d("many");
  std::vector<LineClient> clients;
  for (int i = 0; i < 40; ++i) clients.push_back(d.client());
  for (int round = 0; round < 5; ++round) {
    for (std::size_t i = 0; i < clients.size(); ++i)
      ASSERT_TRUE(clients[i].send_line(json{{"id", static_cast<int>(i)}, {"op", "read"}, {"attrs", {"z"}}}.dump()));
    for (std::size_t i = 0; i < clients.size(); ++i) {
      auto line = clients[i].read_line();
      ASSERT_TRUE(line) << "client " << i;
      json r = json::parse(*line);
      EXPECT_EQ(r["id"], static_cast<int>(i));
      EXPECT_TRUE(r["ok"].get<bool>());
    }
  }
}

TEST(Daemon, SigtermStopsInOrder) {
  Daemon d("sigterm", {}, 2.0);
  LineClient c = d.client();
  ASSERT_TRUE(ask(c, {{"id", 1}, {"op", "write"}, {"attr", "z"}, {"value", 3.0}})["ok"].get<bool>());
  d.process->signal(SIGTERM);
  auto status = d.process->wait(std::chrono::milliseconds(10000));
  ASSERT_TRUE(status.has_value());
  EXPECT_EQ(*status, 0);
}

TEST(Daemon, RestartRestoresProperties) {
  {
    Daemon d("restart");
    LineClient c = d.client();
    ASSERT_TRUE(ask(c, {{"id", 1}, {"op", "write"}, {"attr", "velocity"}, {"value", 0.45}})["ok"].get<bool>());
    d.process->signal(SIGTERM);
    ASSERT_TRUE(d.process->wait(std::chrono::milliseconds(10000)).has_value());
  }
  Daemon again("restart", {}, 20.0, /*fresh=*/false);
  LineClient c = again.client();
  EXPECT_DOUBLE_EQ(read_value(c, "velocity"), 0.45);
}

TEST(Daemon, RefusesABadConfigurationNamingTheField) {
  const std::string dir = scratch_dir("badconfig");
  const std::string file = dir + "/bad.json";
  std::ofstream(file) << R"({"server": {"port": 0}, "devices": [{"name": "sim/hexapod/m3", "hexapod": ")"
                      << source_path("config/m3.json") << R"(", "drive": {"type": "warp"}}]})";
  ChildProcess p(hexapodd_path(), {"--config", file, "--state-dir", dir}, dir + "/err.log");
  auto status = p.wait(std::chrono::milliseconds(10000));
  ASSERT_TRUE(status.has_value());
  EXPECT_EQ(*status, 2);
  std::ifstream log(dir + "/err.log");
  std::string text((std::istreambuf_iterator<char>(log)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("devices[0].drive.type"), std::string::npos) << text;
}

std::string file_text(const std::string& file) {
  std::ifstream in(file);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// A daemon configuration like config/hexapodd.json with an "access" section.
std::string config_with_access(const std::string& dir, const std::string& access) {
  const std::string file = dir + "/hexapodd.json";
  std::ofstream(file) << R"({"server": {"bind": "127.0.0.1", "access": )" << access << R"(},
    "devices": [{"name": "sim/hexapod/m3", "hexapod": ")" << source_path("config/m3.json")
                      << R"(", "drive": {"type": "sim", "start_homed": true}}]})";
  return file;
}

TEST(DaemonAccess, RefusesToListenBeyondLoopbackWithoutAnAccessList) {
  const std::string dir = scratch_dir("open-bind");
  ChildProcess p(hexapodd_path(), {"--config", source_path("config/hexapodd.json"), "--state-dir", dir, "--bind",
                                   "0.0.0.0", "--port", "0"},
                 dir + "/err.log");
  EXPECT_FALSE(p.wait_for("listening", std::chrono::milliseconds(10000)).has_value());
  EXPECT_EQ(p.wait(std::chrono::milliseconds(10000)), 2);
  const std::string log = file_text(dir + "/err.log");
  EXPECT_NE(log.find("listening on 0.0.0.0 (not loopback) needs an access list"), std::string::npos) << log;
}

TEST(DaemonAccess, RolesAndTokensFromTheConfiguration) {
  const std::string dir = scratch_dir("access");
  const std::string tokens = dir + "/tokens";
  const std::string alice = add_token(tokens, "alice", "operator");
  ASSERT_EQ(alice.size(), 64u);
  EXPECT_EQ(file_text(tokens).find(alice), std::string::npos);  // only its hash is kept
  const std::string config =
      config_with_access(dir, R"({"rules": [{"network": "127.0.0.0/8", "role": "observer"}], "tokens_file": "tokens"})");
  Daemon d("access", {"--config", config}, 20.0, /*fresh=*/false);
  LineClient c = d.client();
  EXPECT_TRUE(ask(c, {{"id", 1}, {"op", "read"}, {"attrs", {"z"}}})["ok"].get<bool>());
  const json refused = ask(c, {{"id", 2}, {"op", "command"}, {"name", "MoveTo"}, {"arg", {{"z", 0.5}}}});
  EXPECT_EQ(refused["error"]["reason"], "PERMISSION_DENIED") << refused.dump();
  EXPECT_EQ(state_of(c), "ON");  // nothing moved
  const json in = ask(c, {{"id", 3}, {"op", "login"}, {"token", alice}});
  ASSERT_TRUE(in["ok"].get<bool>()) << in.dump();
  EXPECT_EQ(in["role"], "operator");
  const json moved = ask(c, {{"id", 4}, {"op", "command"}, {"name", "MoveTo"}, {"arg", {{"z", 0.5}}}});
  EXPECT_TRUE(moved["ok"].get<bool>()) << moved.dump();
  const std::string log = file_text(d.dir + "/hexapodd.log");
  EXPECT_NE(log.find("command MoveTo refused: PERMISSION_DENIED"), std::string::npos) << log;
  EXPECT_EQ(log.find(alice), std::string::npos);
}

TEST(DaemonAccess, ATokensFileOthersMayReadStopsTheStart) {
  const std::string dir = scratch_dir("open-tokens");
  const std::string tokens = dir + "/tokens";
  add_token(tokens, "alice", "operator");
  std::filesystem::permissions(tokens, std::filesystem::perms::group_read | std::filesystem::perms::others_read,
                               std::filesystem::perm_options::add);
  const std::string config = config_with_access(dir, R"({"rules": [{"network": "127.0.0.1", "role": "operator"}],
                                                         "tokens_file": "tokens"})");
  ChildProcess p(hexapodd_path(), {"--config", config, "--state-dir", dir, "--port", "0"}, dir + "/err.log");
  EXPECT_EQ(p.wait(std::chrono::milliseconds(10000)), 2);
  const std::string log = file_text(dir + "/err.log");
  EXPECT_NE(log.find("chmod 600 " + tokens), std::string::npos) << log;
}

// ---- server.http (docs/panel.md) -----------------------------------------------

// A daemon configuration like config/hexapodd.json with a "http" section in "server".
std::string config_with_http(const std::string& dir, const std::string& http) {
  const std::string file = dir + "/hexapodd.json";
  std::ofstream(file) << R"({"server": {"bind": "127.0.0.1", "port": 0, "http": )" << http << R"(},
    "devices": [{"name": "sim/hexapod/m3", "hexapod": ")" << source_path("config/m3.json")
                      << R"(", "drive": {"type": "sim", "start_homed": true}}]})";
  return file;
}

TEST(DaemonHttp, TheHttpSectionServesThePanelAndSaysWhere) {
  const std::string dir = scratch_dir("http-section");
  const std::string config = config_with_http(dir, R"({"port": 0, "hosts": ["panel.beamline"]})");
  ChildProcess p(hexapodd_path(), {"--config", config, "--state-dir", dir}, dir + "/err.log");
  const auto panel = p.wait_for("hexapodd panel ", std::chrono::milliseconds(15000));
  ASSERT_TRUE(panel.has_value()) << file_text(dir + "/err.log");
  const std::string prefix = "hexapodd panel http://127.0.0.1:";
  ASSERT_EQ(panel->rfind(prefix, 0), 0u) << *panel;
  const int port = std::stoi(panel->substr(prefix.size()));
  EXPECT_GT(port, 0);
  EXPECT_EQ(panel->back(), '/');
  ASSERT_TRUE(p.wait_for("hexapodd listening on", std::chrono::milliseconds(15000)).has_value());
  for (const char* host : {"127.0.0.1", "panel.beamline"}) {  // a name of server.http.hosts is answered
    LineClient c;
    ASSERT_TRUE(c.connect(port));
    c.send_raw(std::string("GET / HTTP/1.1\r\nHost: ") + host + "\r\nConnection: close\r\n\r\n");
    EXPECT_EQ(c.read_line().value_or(""), "HTTP/1.1 200 OK") << host;
  }
  p.signal(SIGTERM);
  EXPECT_EQ(p.wait(std::chrono::milliseconds(15000)), 0);
}

TEST(DaemonHttp, ABadHttpFieldIsNamed) {
  const std::string dir = scratch_dir("http-bad");
  for (const auto& [http, expected] : std::vector<std::pair<std::string, std::string>>{
           {R"({"prot": 8025})", "server.http.prot: is not a known field (known: bind, hosts, max_connections, port)"},
           {R"({"port": 70000})", "server.http.port"},
           {R"({"hosts": "panel"})", "server.http.hosts: must be an array of host names"}}) {
    const std::string config = config_with_http(dir, http);
    ChildProcess p(hexapodd_path(), {"--config", config, "--state-dir", dir}, dir + "/err.log");
    EXPECT_EQ(p.wait(std::chrono::milliseconds(10000)), 2) << http;
    EXPECT_NE(file_text(dir + "/err.log").find(expected), std::string::npos) << http << ": " << file_text(dir + "/err.log");
  }
}

TEST(DaemonHttp, TheHttpPortBeyondLoopbackNeedsAnAccessList) {
  const std::string dir = scratch_dir("http-open");
  const std::string config = config_with_http(dir, R"({"bind": "0.0.0.0", "port": 0})");
  ChildProcess p(hexapodd_path(), {"--config", config, "--state-dir", dir}, dir + "/err.log");
  EXPECT_EQ(p.wait(std::chrono::milliseconds(10000)), 2);
  EXPECT_NE(file_text(dir + "/err.log").find("server.http: listening on 0.0.0.0 (not loopback) needs an access list"),
            std::string::npos)
      << file_text(dir + "/err.log");
  ChildProcess check(hexapodd_path(), {"--check-config", config, "--state-dir", dir}, dir + "/check.log");
  EXPECT_EQ(check.wait(std::chrono::milliseconds(10000)), 1);
}

}  // namespace
}  // namespace hexapod::test
