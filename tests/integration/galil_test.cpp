// hexapodd driving galil-sim over TCP: two processes on loopback (issue 7).
#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <algorithm>
#include <csignal>
#include <fstream>
#include <sys/socket.h>
#include <unistd.h>

#include "galil_sim_process.hpp"

namespace hexapod::test {
namespace {

inline std::string galil_sim_path() { return std::string(HEXAPOD_BINARY_DIR) + "/sim/galil-sim"; }

struct GalilSim {
  std::unique_ptr<ChildProcess> process;
  int port = 0;
  GalilSim(const std::string& dir, std::vector<std::string> extra = {}, int fixed_port = 0, double time_scale = 20) {
    std::vector<std::string> args = {"--port", std::to_string(fixed_port), "--time-scale", std::to_string(time_scale)};
    if (std::find(extra.begin(), extra.end(), "--config") == extra.end()) extra.insert(extra.begin(), {"--config", source_path("config/m3.json")});
    args.insert(args.end(), extra.begin(), extra.end());
    process = std::make_unique<ChildProcess>(galil_sim_path(), args, dir + "/galil-sim.log");
    auto p = listening_port(*process, std::chrono::milliseconds(10000));
    EXPECT_TRUE(p.has_value()) << "galil-sim did not print its port";
    port = p.value_or(0);
  }
};


struct GalilRig {
  std::string dir;
  std::unique_ptr<GalilSim> sim;
  std::unique_ptr<Daemon> daemon;
  std::vector<std::string> daemon_extra;
  explicit GalilRig(const std::string& name, std::vector<std::string> sim_extra = {},
                    std::vector<std::string> daemon_args = {}, double sim_time_scale = 20)
      : daemon_extra(std::move(daemon_args)) {
    dir = scratch_dir(name);
    sim = std::make_unique<GalilSim>(dir, sim_extra, 0, sim_time_scale);
    start_daemon(name, true);
  }
  void start_daemon(const std::string& name, bool fresh) {
    std::vector<std::string> args = {"--drive", "galil:127.0.0.1:" + std::to_string(sim->port)};
    args.insert(args.end(), daemon_extra.begin(), daemon_extra.end());
    daemon = std::make_unique<Daemon>(name + "_daemon", args, 1.0, fresh);
  }
};

void home(LineClient& c) {
  json r = ask(c, {{"id", 1}, {"op", "command"}, {"name", "Home"}});
  ASSERT_TRUE(r["ok"].get<bool>()) << r.dump();
  ASSERT_EQ(wait_not_moving(c, std::chrono::milliseconds(60000)), "ON");
  EXPECT_EQ(ask(c, {{"id", 2}, {"op", "read"}, {"attrs", {"homed"}}})["values"]["homed"]["value"], true);
}

std::array<double, 6> position(LineClient& c) {
  json r = ask(c, {{"id", 3}, {"op", "read"}, {"attrs", {"position"}}});
  std::array<double, 6> p{};
  for (int a = 0; a < 6; ++a) p[a] = r["values"]["position"]["value"][a].get<double>();
  return p;
}

constexpr std::array<double, 6> kStatic = {1e-3, 1e-3, 1e-3, 57.3e-6, 28.65e-6, 28.65e-6};  // mm, deg

TEST(GalilDrive, RecordsComeAsADrStreamOnAUdpHandleOfItsOwn) {
  // Galil's DR wants a UDP handle (TC 133 on a TCP one); over Ethernet, unsolicited
  // output wants a handle other than the command handle (docs/galil.md).
  GalilRig rig("galil_udp");
  LineClient c = rig.daemon->client();
  const std::string drive =
      ask(c, {{"id", 4}, {"op", "read"}, {"attrs", {"diagnostics"}}})["values"]["diagnostics"]["value"]["drive"].get<std::string>();
  EXPECT_NE(drive.find("records streamed (DR) to UDP handle B"), std::string::npos) << drive;
  // The command handle is A, the stream's B: the controller says so too.
  EXPECT_NE(raw_galil(rig.sim->port, "CF ?").find("B"), std::string::npos) << "program messages go to handle B";
  home(c);
  ASSERT_TRUE(ask(c, {{"id", 5}, {"op", "command"}, {"name", "MoveTo"}, {"arg", {{"z", 0.3}}}})["ok"].get<bool>());
  EXPECT_EQ(wait_not_moving(c), "ON");
  EXPECT_NEAR(position(c)[2], 0.3, kStatic[2]);
}

TEST(GalilDrive, ProgramMessagesReachTheDaemonsLogOnTheirOwnHandle) {
  // CF names the drive's UDP handle: a program's MG goes there, not into the replies
  // on the command handle, and the daemon logs it.
  GalilRig rig("galil_messages");
  LineClient c = rig.daemon->client();
  // On one connection, each reply awaited (DL answers twice: at DL and at the '\').
  LineClient terminal;
  ASSERT_TRUE(terminal.connect(rig.sim->port));
  terminal.send_raw("DL\r#HI\rMG \"hello from thread 2\"\rEN\r\\XQ #HI,2\r");
  std::string replies;
  char buf[256];
  for (int i = 0; i < 500 && std::count(replies.begin(), replies.end(), ':') + std::count(replies.begin(), replies.end(), '?') < 3; ++i) {
    const ssize_t n = ::recv(terminal.fd(), buf, sizeof buf, MSG_DONTWAIT);
    if (n > 0) replies.append(buf, static_cast<std::size_t>(n));
    else ::usleep(10000);
  }
  EXPECT_EQ(replies, ":::") << "DL, its end, XQ";
  const std::string log = rig.daemon->dir + "/hexapodd.log";
  std::string text;
  for (int i = 0; i < 100 && text.find("program message: hello from thread 2") == std::string::npos; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    std::ifstream in(log);
    text.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  EXPECT_NE(text.find("program message: hello from thread 2"), std::string::npos) << text;
  EXPECT_EQ(state_of(c), "STANDBY") << "the message did not disturb the command handle";
}

TEST(GalilDrive, HomesThroughTheControllerAndRunsTheThesisMoves) {
  GalilRig rig("galil_moves");
  LineClient c = rig.daemon->client();
  EXPECT_EQ(state_of(c), "STANDBY");  // a fresh controller: not homed
  home(c);
  const std::array<std::array<double, 6>, 5> targets = {{{4, 0, 0, 0, 0, 0},
                                                         {0, 0, 4, 0, 0, 0},
                                                         {0, 0, 0, 0, 0, 1.5},
                                                         {0.1, 0.1, 0.1, 0, 0, 0},
                                                         {0, 0, 0, 0, 0, 0}}};
  for (const auto& t : targets) {
    json r = ask(c, {{"id", 4}, {"op", "command"}, {"name", "MoveTo"}, {"arg", t}});
    ASSERT_TRUE(r["ok"].get<bool>()) << r.dump();
    ASSERT_EQ(wait_not_moving(c), "ON");
    const auto p = position(c);
    for (int a = 0; a < 6; ++a) EXPECT_NEAR(p[a], t[a], kStatic[a]) << "axis " << a << " of " << json(t).dump();
  }
  json rate = ask(c, {{"id", 5}, {"op", "read"}, {"attrs", {"estimate_rate"}}});
  EXPECT_GT(rate["values"]["estimate_rate"]["value"].get<double>(), 100.0);
}

TEST(GalilDrive, StopAndAbortMidMove) {
  GalilRig rig("galil_stop");
  LineClient c = rig.daemon->client();
  home(c);
  for (const char* how : {"Stop", "Abort"}) {
    ASSERT_TRUE(ask(c, {{"id", 6}, {"op", "command"}, {"name", "MoveTo"}, {"arg", {{"z", 20}}}})["ok"].get<bool>());
    std::this_thread::sleep_for(std::chrono::milliseconds(150));
    json r = ask(c, {{"id", 7}, {"op", "command"}, {"name", how}});
    ASSERT_TRUE(r["ok"].get<bool>()) << r.dump();
    ASSERT_EQ(wait_not_moving(c), "ON") << how;
    const double z = read_value(c, "z");
    EXPECT_GT(z, 0.5) << how;
    EXPECT_LT(z, 19.0) << how;
    ASSERT_TRUE(ask(c, {{"id", 8}, {"op", "command"}, {"name", "MoveTo"}, {"arg", {{"z", 0}}}})["ok"].get<bool>());
    ASSERT_EQ(wait_not_moving(c), "ON");
  }
}

TEST(GalilDrive, ALimitHitStopsEverythingAndAllowsTheWayBack) {
  // The configuration puts leg 3's forward switch at +2.0 mm (stroke +1.9 mm); on the
  // emulated hexapod it sits at +1.7 mm, as a mis-adjusted switch would: a z move
  // that the daemon allows runs into it.
  const std::string dir = scratch_dir("galil_limit_config");
  std::ifstream in(source_path("config/m3.json"));
  json cfg = json::parse(in);
  cfg["legs"]["stroke_max_mm"][2] = 1.9;
  cfg["legs"]["forward_limit_switch_mm"][2] = 2.0;
  std::ofstream(dir + "/daemon.json") << cfg.dump(2);
  cfg["legs"]["stroke_max_mm"][2] = 1.6;
  cfg["legs"]["forward_limit_switch_mm"][2] = 1.7;
  std::ofstream(dir + "/hardware.json") << cfg.dump(2);
  GalilRig rig("galil_limit", {"--config", dir + "/hardware.json"}, {"--config", dir + "/daemon.json"});
  LineClient c = rig.daemon->client();
  home(c);
  ASSERT_TRUE(ask(c, {{"id", 9}, {"op", "command"}, {"name", "MoveTo"}, {"arg", {{"z", 1.9}}}})["ok"].get<bool>());
  EXPECT_EQ(wait_not_moving(c), "ALARM");
  json s = ask(c, {{"id", 10}, {"op", "read"}, {"attrs", {"Status"}}});
  EXPECT_NE(s["values"]["Status"]["value"].get<std::string>().find("leg 3 forward limit switch"), std::string::npos) << s.dump();
  json refused = ask(c, {{"id", 11}, {"op", "command"}, {"name", "MoveTo"}, {"arg", {{"z", 1.9}}}});
  EXPECT_FALSE(refused["ok"].get<bool>());
  ASSERT_TRUE(ask(c, {{"id", 12}, {"op", "command"}, {"name", "MoveTo"}, {"arg", {{"z", 0}}}})["ok"].get<bool>());
  EXPECT_EQ(wait_not_moving(c), "ON");
}

TEST(GalilDrive, APausedControllerGivesFaultThenRecoversAfterInit) {
  GalilRig rig("galil_pause");
  LineClient c = rig.daemon->client();
  home(c);
  ASSERT_TRUE(ask(c, {{"id", 13}, {"op", "command"}, {"name", "MoveTo"}, {"arg", {{"z", 10}}}})["ok"].get<bool>());
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  rig.sim->process->signal(SIGSTOP);
  // Detected within a bounded time: the command timeout (1 s) and a margin.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  std::string state = state_of(c);
  while (state != "FAULT" && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    state = state_of(c);
  }
  EXPECT_EQ(state, "FAULT");
  json moved = ask(c, {{"id", 14}, {"op", "write"}, {"attr", "z"}, {"value", 1}});
  EXPECT_FALSE(moved["ok"].get<bool>());
  rig.sim->process->signal(SIGCONT);
  // Init reconnects and re-reads the controller: the platform is still homed.
  json init;
  for (int i = 0; i < 50; ++i) {
    init = ask(c, {{"id", 15}, {"op", "command"}, {"name", "Init"}}, std::chrono::milliseconds(8000));
    if (init["ok"].get<bool>()) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  ASSERT_TRUE(init["ok"].get<bool>()) << init.dump();
  EXPECT_EQ(state_of(c), "ON");
  ASSERT_TRUE(ask(c, {{"id", 16}, {"op", "command"}, {"name", "MoveTo"}, {"arg", {{"z", 0}}}})["ok"].get<bool>());
  EXPECT_EQ(wait_not_moving(c), "ON");
  EXPECT_NEAR(read_value(c, "z"), 0.0, 1e-3);
}

TEST(GalilDrive, ADaemonRestartKeepsAHomedPlatform) {
  GalilRig rig("galil_restart");
  {
    LineClient c = rig.daemon->client();
    home(c);
    ASSERT_TRUE(ask(c, {{"id", 17}, {"op", "command"}, {"name", "MoveTo"}, {"arg", {{"z", 1.5}, {"y", 0.5}}}})["ok"].get<bool>());
    ASSERT_EQ(wait_not_moving(c), "ON");
  }
  rig.daemon->process->signal(SIGKILL);
  ASSERT_TRUE(rig.daemon->process->wait(std::chrono::milliseconds(5000)).has_value());
  rig.start_daemon("galil_restart", /*fresh=*/false);
  LineClient c = rig.daemon->client();
  EXPECT_EQ(state_of(c), "ON");
  EXPECT_EQ(ask(c, {{"id", 18}, {"op", "read"}, {"attrs", {"homed"}}})["values"]["homed"]["value"], true);
  EXPECT_NEAR(read_value(c, "z"), 1.5, 1e-3);
  EXPECT_NEAR(read_value(c, "y"), 0.5, 1e-3);
  // A killed daemon could not give its UDP handle back; its successor binds the port
  // kept in the state directory, is the same sender, and gets the same handle, so
  // restarts do not use up the controller's eight handles.
  const std::string drive =
      ask(c, {{"id", 19}, {"op", "read"}, {"attrs", {"diagnostics"}}})["values"]["diagnostics"]["value"]["drive"].get<std::string>();
  EXPECT_NE(drive.find("UDP handle B"), std::string::npos) << drive;
}

TEST(GalilDrive, AControllerRejectionComesBackWithItsTcText) {
  GalilRig rig("galil_reject");
  LineClient c = rig.daemon->client();
  home(c);
  // Someone turns the motors off at the controller; the next move's BG is refused.
  raw_galil(rig.sim->port, "MO ABCDEF");
  json r = ask(c, {{"id", 19}, {"op", "command"}, {"name", "MoveTo"}, {"arg", {{"z", 1}}}});
  ASSERT_FALSE(r["ok"].get<bool>()) << r.dump();
  EXPECT_EQ(r["error"]["reason"], "DRIVE_ERROR");
  EXPECT_NE(r["error"]["desc"].get<std::string>().find("TC1 20"), std::string::npos) << r.dump();
  EXPECT_NE(state_of(c), "MOVING");
}

// --- the safety issue on galil-sim ------------------------------------------------

json read_full(LineClient& c, const std::string& attr) {
  return ask(c, {{"id", 40}, {"op", "read"}, {"attrs", {attr}}})["values"][attr];
}

std::string wait_for_state(LineClient& c, const std::string& wanted, std::chrono::milliseconds limit) {
  const auto deadline = std::chrono::steady_clock::now() + limit;
  std::string state = state_of(c);
  while (state != wanted && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    state = state_of(c);
  }
  return state;
}

std::string file_text(const std::string& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

TEST(GalilSafety, AControllerStartedHomedIsHomedAndItsFlagIsReadWithoutARefusal) {
  GalilRig rig("galil_start_homed", {"--start-homed"});
  LineClient c = rig.daemon->client();
  EXPECT_EQ(state_of(c), "ON");
  EXPECT_EQ(read_full(c, "homed")["value"], true);
  EXPECT_EQ(file_text(rig.daemon->dir + "/hexapodd.log").find("rejected"), std::string::npos)
      << "reading the homed flag was refused: " << rig.daemon->dir << "/hexapodd.log";
}

TEST(GalilSafety, InitOnALiveLinkReReadsTheHomedFlagAndUnhomedPositionsAreInvalid) {
  GalilRig rig("galil_init_homed");
  LineClient c = rig.daemon->client();
  EXPECT_EQ(state_of(c), "STANDBY");
  EXPECT_EQ(read_full(c, "x")["quality"], "INVALID") << "the encoders count from power-up: x is unknown";
  EXPECT_EQ(read_full(c, "position")["quality"], "INVALID");
  // Someone homed the controller by hand (or another tool did): Init must see it.
  raw_galil(rig.sim->port, "hxhomed=1");
  json init = ask(c, {{"id", 41}, {"op", "command"}, {"name", "Init"}}, std::chrono::milliseconds(8000));
  ASSERT_TRUE(init["ok"].get<bool>()) << init.dump();
  EXPECT_EQ(state_of(c), "ON");
  EXPECT_EQ(read_full(c, "homed")["value"], true);
  EXPECT_EQ(read_full(c, "x")["quality"], "VALID");
}

TEST(GalilSafety, ASigtermMidMoveLeavesNoSetPointToMoveOtherAxesLater) {
  GalilRig rig("galil_stale_set_point");
  {
    LineClient c = rig.daemon->client();
    home(c);
    ASSERT_TRUE(ask(c, {{"id", 42}, {"op", "command"}, {"name", "MoveTo"}, {"arg", {{"z", 10}, {"y", -0.4}, {"phi", 0.25}}}})
                    ["ok"].get<bool>());
    // galil-sim runs at x20: the move takes about 0.6 s of wall-clock time.
    std::this_thread::sleep_for(std::chrono::milliseconds(150));
  }
  rig.daemon->process->signal(SIGTERM);
  ASSERT_TRUE(rig.daemon->process->wait(std::chrono::milliseconds(10000)).has_value());
  rig.start_daemon("galil_stale_set_point", /*fresh=*/false);
  LineClient c = rig.daemon->client();
  ASSERT_EQ(state_of(c), "ON");
  const auto before = position(c);
  ASSERT_GT(before[2], 0.01) << "the move should have been stopped part way";
  ASSERT_LT(before[2], 9.99);
  json r = ask(c, {{"id", 43}, {"op", "command"}, {"name", "MoveRelative"}, {"arg", {{"x", 0.001}}}});
  ASSERT_TRUE(r["ok"].get<bool>()) << r.dump();
  ASSERT_EQ(wait_not_moving(c), "ON");
  const auto after = position(c);
  EXPECT_NEAR(after[0], before[0] + 0.001, 2 * kStatic[0]);
  for (int a = 1; a < 6; ++a)
    EXPECT_NEAR(after[a], before[a], 2 * kStatic[a]) << "axis " << a << " moved, nobody asked it to";
}

TEST(GalilSafety, ALinkFaultKeepsItsFirstCauseAndClearsItselfOnceTheLinkIsBack) {
  GalilRig rig("galil_link_fault");
  LineClient c = rig.daemon->client();
  home(c);
  rig.sim->process->signal(SIGSTOP);
  ASSERT_EQ(wait_for_state(c, "FAULT", std::chrono::seconds(5)), "FAULT");
  const std::string cause = read_full(c, "Status")["value"].get<std::string>();
  EXPECT_EQ(read_full(c, "homed")["quality"], "INVALID") << "the homed flag cannot be read while the link is down";
  // A later failure (Stop with the link down) is refused, and does not hide the cause.
  json stop = ask(c, {{"id", 44}, {"op", "command"}, {"name", "Stop"}}, std::chrono::milliseconds(8000));
  EXPECT_FALSE(stop["ok"].get<bool>()) << stop.dump();
  EXPECT_EQ(read_full(c, "Status")["value"], cause);
  const json faults = read_full(c, "faults")["value"];
  ASSERT_GE(faults.size(), 2u) << faults.dump();
  EXPECT_EQ(faults[0]["cause"], cause);
  EXPECT_EQ(faults[0]["kind"], "link");
  rig.sim->process->signal(SIGCONT);
  // No Init: the link is back, the drive re-synchronised, the fault clears itself.
  ASSERT_EQ(wait_for_state(c, "ON", std::chrono::seconds(15)), "ON") << read_full(c, "Status").dump();
  const std::string now = read_full(c, "Status")["value"].get<std::string>();
  EXPECT_NE(now.find("link to the controller is back"), std::string::npos) << now;
  EXPECT_EQ(read_full(c, "homed")["value"], true);
  ASSERT_TRUE(ask(c, {{"id", 45}, {"op", "command"}, {"name", "MoveTo"}, {"arg", {{"z", 0.5}}}})["ok"].get<bool>());
  EXPECT_EQ(wait_not_moving(c), "ON");
}

}  // namespace
}  // namespace hexapod::test

// Issue 18 on the Galil path: the fly scan's pulses come from the controller's own
// program (docs/galil.md, "Trigger pulses"), their times from its clock.
namespace hexapod::test {
namespace {

TEST(GalilDrive, FlyScanPulsesTimedByTheController) {
  // The pose at each trigger is interpolated between the recorder's rows on either side
  // of it: at 20 times real time a busy host's estimate loop leaves 100 ms of
  // controller time between rows, more than the run-up before the first trigger.
  GalilRig rig("galil_fly", {}, {}, 4);
  LineClient c = rig.daemon->client();
  home(c);
  json r = ask(c, {{"id", 40}, {"op", "command"}, {"name", "FlyScan"},
                   {"arg", {{"axes", {{"z", {0.1, 0.6}}}}, {"intervals", 40}, {"time", 0.05}}}});
  ASSERT_TRUE(r["ok"].get<bool>()) << r.dump();
  ASSERT_EQ(wait_not_moving(c), "ON");
  json scan = ask(c, {{"id", 41}, {"op", "read"}, {"attrs", {"fly_scan"}}})["values"]["fly_scan"]["value"];
  ASSERT_EQ(scan["state"], "done") << scan.dump();
  const json& rows = scan["rows"];
  ASSERT_EQ(rows.size(), 41u) << scan.dump();
  for (std::size_t k = 0; k < rows.size(); ++k) {
    // The 1 um. The pose comes from the recorder at the edge's plan time: the
    // rows' plan clock and the edges both count from the sample BT ran in, so the host's
    // round trips (longer in the sanitizer build) do not come into it.
    ASSERT_TRUE(rows[k][3].is_number()) << "trigger " << k << " has no pose: " << scan.dump();
    EXPECT_NEAR(rows[k][3].get<double>(), 0.1 + 0.5 * double(k) / 40, 1e-3) << "trigger " << k;
    if (k > 0) {
      EXPECT_NEAR(rows[k][0].get<double>() - rows[k - 1][0].get<double>(), 0.05, 1e-3) << "trigger " << k;
    }
  }
}

}  // namespace
}  // namespace hexapod::test
