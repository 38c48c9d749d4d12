// hexapodd as a systemd service (docs/operations.md, "As a service"): readiness over
// NOTIFY_SOCKET, SIGHUP reloading tokens and access rules while a move runs, journald
// lines, a rotated log file, --check-config. The test plays systemd's part: it owns the
// notification socket and sends the signals.
#include <gtest/gtest.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <cmath>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>

#include "daemon_fixture.hpp"

namespace hexapod::test {
namespace {

using namespace std::chrono_literals;

std::string file_text(const std::string& file) {
  std::ifstream in(file);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

std::size_t count_of(const std::string& text, const std::string& part) {
  std::size_t n = 0;
  for (auto at = text.find(part); at != std::string::npos; at = text.find(part, at + part.size())) ++n;
  return n;
}

// Polls `file` until it holds `part` at least `times` times (bounded).
bool wait_for_log(const std::string& file, const std::string& part, std::size_t times = 1,
                  std::chrono::milliseconds limit = 10000ms) {
  const auto deadline = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < deadline) {
    if (count_of(file_text(file), part) >= times) return true;
    std::this_thread::sleep_for(20ms);
  }
  return false;
}

// systemd's end of NOTIFY_SOCKET: a datagram socket in a fresh directory (a short path:
// sun_path holds 108 bytes), named in the environment of the children started meanwhile.
class NotifySocket {
 public:
  NotifySocket() {
    char dir[] = "/tmp/hexapodd-notify-XXXXXX";
    if (::mkdtemp(dir) == nullptr) return;
    dir_ = dir;
    path_ = dir_ + "/notify";
    fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_un address{};
    address.sun_family = AF_UNIX;
    std::snprintf(address.sun_path, sizeof address.sun_path, "%s", path_.c_str());
    if (::bind(fd_, reinterpret_cast<sockaddr*>(&address), sizeof address) != 0) {
      ::close(fd_);
      fd_ = -1;
    }
    ::setenv("NOTIFY_SOCKET", path_.c_str(), 1);
  }
  ~NotifySocket() {
    ::unsetenv("NOTIFY_SOCKET");
    if (fd_ >= 0) ::close(fd_);
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
  bool ok() const { return fd_ >= 0; }
  // The next message, or nothing after `timeout`.
  std::optional<std::string> receive(std::chrono::milliseconds timeout) {
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(timeout.count())) != 1) return std::nullopt;
    char buffer[4096];
    const ssize_t n = ::recv(fd_, buffer, sizeof buffer, 0);
    if (n <= 0) return std::nullopt;
    return std::string(buffer, static_cast<std::size_t>(n));
  }

 private:
  std::string dir_, path_;
  int fd_ = -1;
};

// A daemon configuration like config/hexapodd.json with an "access" section.
std::string config_with_access(const std::string& dir, const std::string& access) {
  const std::string file = dir + "/hexapodd.json";
  std::ofstream(file) << R"({"server": {"bind": "127.0.0.1", "access": )" << access << R"(},
    "devices": [{"name": "sim/hexapod/m3", "hexapod": ")" << source_path("config/m3.json")
                      << R"(", "drive": {"type": "sim", "start_homed": true}}]})";
  return file;
}

// Waits for READY=1 (skipping what an earlier daemon sent, its STOPPING=1): from
// then on the daemon handles SIGHUP and SIGTERM.
bool wait_ready(NotifySocket& notify) {
  for (int i = 0; i < 10; ++i) {
    const auto message = notify.receive(15000ms);
    if (!message) return false;
    if (message->rfind("READY=1\n", 0) == 0) return true;
  }
  return false;
}

json login(LineClient& c, const std::string& token) { return ask(c, {{"id", 7}, {"op", "login"}, {"token", token}}); }

TEST(Service, ReadyIsSentOnceThePortIsServedAndTheDeviceReportedItsState) {
  NotifySocket notify;
  ASSERT_TRUE(notify.ok());
  const std::string dir = scratch_dir("notify");
  ChildProcess p(hexapodd_path(),
                 {"--config", source_path("config/hexapodd.json"), "--port", "0", "--state-dir", dir, "--time-scale", "20"},
                 dir + "/hexapodd.log");
  // The first message is READY: nothing is announced before.
  const auto ready = notify.receive(15000ms);
  ASSERT_TRUE(ready.has_value()) << file_text(dir + "/hexapodd.log");
  EXPECT_EQ(ready->rfind("READY=1\n", 0), 0u) << *ready;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(*ready, m, std::regex("STATUS=listening on 127\\.0\\.0\\.1:([0-9]+); sim/hexapod/m3 ON")))
      << *ready;
  // At READY the port is served: a client connects and is answered at once.
  LineClient c;
  ASSERT_TRUE(c.connect(std::stoi(m[1].str()), 2000ms));
  EXPECT_EQ(c.request("state", 2000ms).value_or(""), "ON");

  p.signal(SIGHUP);
  const auto reloading = notify.receive(5000ms);
  ASSERT_TRUE(reloading.has_value());
  EXPECT_EQ(reloading->rfind("RELOADING=1\nMONOTONIC_USEC=", 0), 0u) << *reloading;
  const auto reloaded = notify.receive(5000ms);
  ASSERT_TRUE(reloaded.has_value());
  EXPECT_NE(reloaded->find("READY=1\nSTATUS=listening on 127.0.0.1:" + m[1].str()), std::string::npos) << *reloaded;
  EXPECT_NE(reloaded->find("access reloaded: rules unchanged; tokens unchanged"), std::string::npos) << *reloaded;

  p.signal(SIGTERM);
  const auto stopping = notify.receive(5000ms);
  ASSERT_TRUE(stopping.has_value());
  EXPECT_EQ(stopping->rfind("STOPPING=1\n", 0), 0u) << *stopping;
  EXPECT_EQ(p.wait(10000ms), 0);
}

// The issue's case: a new token logs in while a move runs; a broken tokens file or
// configuration is refused and the rules in force stay.
TEST(Service, SighupReloadsTokensWhileAMoveRunsAndABrokenFileKeepsTheOldRules) {
  const std::string dir = scratch_dir("reload");
  const std::string tokens = dir + "/tokens";
  const std::string alice = add_token(tokens, "alice", "operator");
  const std::string config =
      config_with_access(dir, R"({"rules": [{"network": "127.0.0.0/8", "role": "observer"}], "tokens_file": "tokens"})");
  NotifySocket notify;
  Daemon d("reload", {"--config", config}, 1.0, /*fresh=*/false);
  ASSERT_TRUE(wait_ready(notify));
  const std::string log = d.dir + "/hexapodd.log";

  LineClient mover = d.client();
  ASSERT_TRUE(login(mover, alice)["ok"].get<bool>());
  const json moved = ask(mover, {{"id", 1}, {"op", "command"}, {"name", "MoveTo"}, {"arg", {{"z", 3.0}}}});
  ASSERT_TRUE(moved["ok"].get<bool>()) << moved.dump();
  ASSERT_EQ(state_of(mover), "MOVING");

  LineClient early = d.client();
  const std::string bob = add_token(tokens, "bob", "operator");
  EXPECT_FALSE(login(early, bob)["ok"].get<bool>());  // not before the reload
  d.process->signal(SIGHUP);
  ASSERT_TRUE(wait_for_log(log, "reloaded the access rules and tokens")) << file_text(log);
  EXPECT_NE(file_text(log).find("rules unchanged; tokens: +bob (operator)"), std::string::npos) << file_text(log);

  LineClient newcomer = d.client();
  const json in = login(newcomer, bob);
  ASSERT_TRUE(in["ok"].get<bool>()) << in.dump();
  EXPECT_EQ(in["role"], "operator");
  EXPECT_TRUE(login(early, bob)["ok"].get<bool>());  // a connection open across the reload logs in too
  EXPECT_EQ(state_of(mover), "MOVING");              // the move goes on, its connection too

  // A broken tokens file: refused, bob and alice still log in.
  std::ofstream(tokens, std::ios::app) << "carol wizard 1234\n";
  d.process->signal(SIGHUP);
  ASSERT_TRUE(wait_for_log(log, "reload refused, the access rules in force stay")) << file_text(log);
  EXPECT_NE(file_text(log).find("line 3"), std::string::npos) << file_text(log);
  LineClient third = d.client();
  EXPECT_TRUE(login(third, bob)["ok"].get<bool>());
  LineClient fourth = d.client();
  EXPECT_TRUE(login(fourth, alice)["ok"].get<bool>());

  // A configuration that no longer parses: refused the same way.
  std::ofstream(config) << "{\"server\": {\"access\": ";
  d.process->signal(SIGHUP);
  ASSERT_TRUE(wait_for_log(log, "reload refused, the access rules in force stay", 2)) << file_text(log);
  LineClient fifth = d.client();
  EXPECT_TRUE(login(fifth, bob)["ok"].get<bool>());
  EXPECT_EQ(state_of(mover), "MOVING") << "the move ended before the reloads did: make it longer";

  // Every connection is still there, and the move ended where it was sent.
  EXPECT_NE(state_of(early), "?");
  EXPECT_EQ(wait_not_moving(mover), "ON");
  EXPECT_NEAR(read_value(mover, "z"), 3.0, 1e-3);
  EXPECT_NE(file_text(log).find("move complete"), std::string::npos);
  EXPECT_EQ(file_text(log).find(bob), std::string::npos);  // tokens never reach the log
}

TEST(Service, JournalLinesCarryAPriorityAndNoTimestamp) {
  const std::string dir = scratch_dir("journal");
  const std::string config = config_with_access(dir, R"({"rules": [{"network": "127.0.0.0/8", "role": "observer"}]})");
  NotifySocket notify;
  {
    ChildProcess p(hexapodd_path(), {"--config", config, "--port", "0", "--state-dir", dir, "--log-format", "journal"},
                   dir + "/explicit.log");
    auto port = listening_port(p, 15000ms);
    ASSERT_TRUE(port.has_value());
    LineClient c;
    ASSERT_TRUE(c.connect(*port));
    EXPECT_EQ(ask(c, {{"id", 1}, {"op", "write"}, {"attr", "z"}, {"value", 1}})["error"]["reason"], "PERMISSION_DENIED");
    ASSERT_TRUE(wait_ready(notify));
    p.signal(SIGTERM);
    EXPECT_EQ(p.wait(10000ms), 0);
  }
  const std::string text = file_text(dir + "/explicit.log");
  EXPECT_NE(text.find("\n<6>listening on 127.0.0.1:"), std::string::npos) << text;
  EXPECT_NE(text.find("\n<4>connection 1 (anonymous (observer) from 127.0.0.1:"), std::string::npos) << text;
  EXPECT_EQ(text.find("[20"), std::string::npos) << text;  // no timestamp of its own
  EXPECT_EQ(text.find("\033["), std::string::npos) << text;  // no colours
  std::istringstream lines(text);
  for (std::string line; std::getline(lines, line);)
    EXPECT_TRUE(std::regex_match(line, std::regex("<[2-7]>.*"))) << line;

  // --log-format auto (the default) follows JOURNAL_STREAM when it names standard error.
  const std::string journal = dir + "/auto.log";
  std::ofstream(journal).close();
  struct stat info {};
  ASSERT_EQ(::stat(journal.c_str(), &info), 0);
  for (const bool matching : {true, false}) {
    const std::string stream = matching ? std::to_string(info.st_dev) + ":" + std::to_string(info.st_ino) : "1:1";
    ::setenv("JOURNAL_STREAM", stream.c_str(), 1);
    const std::string err = matching ? journal : dir + "/plain.log";
    ChildProcess p(hexapodd_path(), {"--config", config, "--port", "0", "--state-dir", dir}, err);
    ::unsetenv("JOURNAL_STREAM");
    ASSERT_TRUE(listening_port(p, 15000ms).has_value());
    ASSERT_TRUE(wait_ready(notify));
    p.signal(SIGTERM);
    EXPECT_EQ(p.wait(10000ms), 0);
    const std::string out = file_text(err);
    EXPECT_EQ(out.rfind("<6>", 0) == 0, matching) << out;
    EXPECT_EQ(out.find("[20") != std::string::npos, !matching) << out;
  }
}

TEST(Service, TheLogFileIsRotatedBySize) {
  const std::string dir = scratch_dir("rotate");
  const std::string file = dir + "/hexapodd.log";
  NotifySocket notify;
  Daemon d("rotate", {"--log-file", file, "--log-file-size", "4096", "--log-files", "2"}, 20.0, /*fresh=*/false);
  ASSERT_TRUE(wait_ready(notify));
  LineClient c = d.client();
  for (int i = 0; i < 200; ++i)  // each refusal is a log line of about 200 bytes
    ASSERT_FALSE(ask(c, {{"id", i}, {"op", "read"}, {"attrs", {"no_such_attribute"}}})["ok"].get<bool>());
  d.process->signal(SIGTERM);
  EXPECT_EQ(d.process->wait(10000ms), 0);
  for (const char* name : {"hexapodd.log", "hexapodd.1.log", "hexapodd.2.log"}) {
    const auto path = std::filesystem::path(dir) / name;
    ASSERT_TRUE(std::filesystem::exists(path)) << path;
    EXPECT_LE(std::filesystem::file_size(path), 4096u) << path;
  }
  EXPECT_FALSE(std::filesystem::exists(std::filesystem::path(dir) / "hexapodd.3.log"));
  EXPECT_NE(file_text(file).find("hexapodd stopped"), std::string::npos);
}

TEST(Service, CheckConfigValidatesAndExitsWithoutStartingAnything) {
  const std::string dir = scratch_dir("check-config");
  const std::string state = dir + "/state";
  {
    ChildProcess p(hexapodd_path(), {"--check-config", source_path("config/hexapodd.json"), "--state-dir", state},
                   dir + "/good.log");
    const auto line = p.read_line(10000ms);
    EXPECT_EQ(p.wait(10000ms), 0);
    ASSERT_TRUE(line.has_value());
    EXPECT_NE(line->find("config/hexapodd.json: OK: 1 device (sim/hexapod/m3 on sim); listens on 127.0.0.1:5025; "
                         "loopback clients are operators; 0 tokens"),
              std::string::npos)
        << *line;
  }
  EXPECT_FALSE(std::filesystem::exists(state + "/hexapodd.lock"));  // no lock taken, nothing written

  const std::string bad = dir + "/bad.json";
  std::ofstream(bad) << R"({"server": {"port": 0}, "devices": [{"name": "sim/hexapod/m3", "hexapod": ")"
                     << source_path("config/m3.json") << R"(", "drive": {"type": "warp"}}]})";
  ChildProcess refused(hexapodd_path(), {"--check-config", bad, "--state-dir", state}, dir + "/bad.log");
  EXPECT_EQ(refused.wait(10000ms), 1);
  EXPECT_NE(file_text(dir + "/bad.log").find(bad + ": ERROR: "), std::string::npos) << file_text(dir + "/bad.log");
  EXPECT_NE(file_text(dir + "/bad.log").find("devices[0].drive.type"), std::string::npos);

  const std::string tokens = dir + "/tokens";
  add_token(tokens, "alice", "operator");
  ::chmod(tokens.c_str(), 0644);
  const std::string open_tokens = config_with_access(dir, R"({"rules": [{"network": "127.0.0.1", "role": "operator"}],
                                                              "tokens_file": "tokens"})");
  ChildProcess unsafe(hexapodd_path(), {"--check-config", open_tokens, "--state-dir", state}, dir + "/unsafe.log");
  EXPECT_EQ(unsafe.wait(10000ms), 1);
  EXPECT_NE(file_text(dir + "/unsafe.log").find("chmod 600 " + tokens), std::string::npos) << file_text(dir + "/unsafe.log");
}

}  // namespace
}  // namespace hexapod::test
