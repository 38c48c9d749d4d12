// galil-sim as a process: started on an ephemeral port, spoken to over TCP on
// 127.0.0.1 with bounded waits, stopped with SIGTERM.
#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "hexapod/protocol/galil_record.hpp"
#include "hexapod/protocol/galil_reply.hpp"

namespace {

const std::string kGalilSim = HEXAPOD_BINARY_DIR "/sim/galil-sim";
constexpr int kTimeoutMs = 5000;  // the spec's default client timeout

class Process {
 public:
  explicit Process(std::vector<std::string> args) {
    int out[2];
    if (pipe(out) != 0) return;
    pid_ = fork();
    if (pid_ == 0) {
      dup2(out[1], STDOUT_FILENO);
      close(out[0]);
      close(out[1]);
      std::vector<char*> argv;
      argv.push_back(const_cast<char*>(kGalilSim.c_str()));
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      execv(kGalilSim.c_str(), argv.data());
      _exit(127);
    }
    close(out[1]);
    stdout_ = out[0];
  }
  ~Process() {
    if (pid_ > 0 && !exited_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
    if (stdout_ >= 0) close(stdout_);
  }
  // One line of the child's stdout, within the timeout.
  std::optional<std::string> read_line() {
    std::string line;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(kTimeoutMs);
    while (std::chrono::steady_clock::now() < deadline) {
      pollfd p{stdout_, POLLIN, 0};
      if (poll(&p, 1, 100) <= 0) continue;
      char c;
      if (read(stdout_, &c, 1) != 1) return std::nullopt;
      if (c == '\n') return line;
      line.push_back(c);
    }
    return std::nullopt;
  }
  std::string read_all() {
    std::string text;
    char buffer[4096];
    for (int i = 0; i < 100; ++i) {
      pollfd p{stdout_, POLLIN, 0};
      if (poll(&p, 1, 100) <= 0) continue;
      const ssize_t n = read(stdout_, buffer, sizeof buffer);
      if (n <= 0) break;
      text.append(buffer, static_cast<std::size_t>(n));
    }
    return text;
  }
  // SIGTERM, then the exit status (or -1 when it did not exit in time).
  int terminate() {
    kill(pid_, SIGTERM);
    return wait_exit();
  }
  int wait_exit() {
    for (int i = 0; i < 100; ++i) {
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        exited_ = true;
        return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return -1;
  }
  bool started() const { return pid_ > 0 && stdout_ >= 0; }

 private:
  pid_t pid_ = -1;
  int stdout_ = -1;
  bool exited_ = false;
};

class Connection {
 public:
  explicit Connection(int port) {
    fd_ = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_port = htons(static_cast<std::uint16_t>(port));
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    connected_ = connect(fd_, reinterpret_cast<sockaddr*>(&address), sizeof address) == 0;
  }
  ~Connection() {
    if (fd_ >= 0) close(fd_);
  }
  bool connected() const { return connected_; }
  // The peer closed the connection (read returns 0) within the timeout.
  bool closed_by_peer() {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(kTimeoutMs);
    char buffer[4096];
    while (std::chrono::steady_clock::now() < deadline) {
      pollfd p{fd_, POLLIN, 0};
      if (poll(&p, 1, 50) <= 0) continue;
      const ssize_t n = recv(fd_, buffer, sizeof buffer, 0);
      if (n <= 0) return true;
    }
    return false;
  }
  // A text line (LF-ended) exchange, for the control port.
  std::string ask_text(const std::string& line) {
    const std::string bytes = line + "\n";
    if (::send(fd_, bytes.data(), bytes.size(), 0) != static_cast<ssize_t>(bytes.size())) return "<send failed>";
    std::string reply;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(kTimeoutMs);
    char c = 0;
    while (std::chrono::steady_clock::now() < deadline) {
      pollfd p{fd_, POLLIN, 0};
      if (poll(&p, 1, 50) <= 0) continue;
      if (recv(fd_, &c, 1, 0) != 1) return "<closed>";
      if (c == '\n') return reply;
      reply.push_back(c);
    }
    return "<timeout>";
  }
  void send(const std::string& line) {
    const std::string bytes = line + "\r";
    ASSERT_EQ(::send(fd_, bytes.data(), bytes.size(), 0), static_cast<ssize_t>(bytes.size()));
  }
  // Reads until `count` replies are complete (or the timeout).
  std::vector<hexapod::protocol::GalilReply> replies(std::size_t count) {
    std::vector<hexapod::protocol::GalilReply> out;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(kTimeoutMs);
    while (out.size() < count && std::chrono::steady_clock::now() < deadline) {
      while (auto r = reader.next()) out.push_back(*r);
      if (out.size() >= count) break;
      receive_some();
    }
    while (out.size() < count) {
      if (auto r = reader.next()) {
        out.push_back(*r);
      } else {
        break;
      }
    }
    return out;
  }
  // The text of one value reply to `query`.
  std::string ask(const std::string& query) {
    send(query);
    const auto r = replies(1);
    if (r.size() != 1 || r[0].kind != hexapod::protocol::GalilReply::Kind::value) return "<no value>";
    return std::string(r[0].trimmed());
  }
  // Raw bytes for `size` bytes or the timeout.
  std::string read_bytes(std::size_t size) {
    std::string bytes;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(kTimeoutMs);
    char buffer[4096];
    while (bytes.size() < size && std::chrono::steady_clock::now() < deadline) {
      pollfd p{fd_, POLLIN, 0};
      if (poll(&p, 1, 50) <= 0) continue;
      const ssize_t n = recv(fd_, buffer, std::min(sizeof buffer, size - bytes.size()), 0);
      if (n <= 0) break;
      bytes.append(buffer, static_cast<std::size_t>(n));
    }
    return bytes;
  }

  hexapod::protocol::GalilReplyReader reader;

 private:
  void receive_some() {
    pollfd p{fd_, POLLIN, 0};
    if (poll(&p, 1, 50) <= 0) return;
    char buffer[4096];
    const ssize_t n = recv(fd_, buffer, sizeof buffer, 0);
    if (n > 0) reader.feed(std::string_view(buffer, static_cast<std::size_t>(n)));
  }
  int fd_ = -1;
  bool connected_ = false;
};

int port_of(const std::string& line) {
  const auto colon = line.rfind(':');
  return colon == std::string::npos ? -1 : std::stoi(line.substr(colon + 1));
}

TEST(GalilSimProcess, HelpDocumentsEveryOption) {
  Process p({"--help"});
  ASSERT_TRUE(p.started());
  const std::string help = p.read_all();
  for (const char* option : {"--port", "--bind", "--config", "--seed", "--time-scale", "--start-homed", "--start-pose",
                             "--start-legs", "--factory-defaults", "--stall", "--missed-steps", "--slip",
                             "--broken-reverse-switch", "--broken-forward-switch", "--encoder-stopped",
                             "--screw-error-um", "--screw-period-mm", "--home-switch-mm", "--control-port"}) {
    EXPECT_NE(help.find(option), std::string::npos) << option;
  }
  EXPECT_EQ(p.wait_exit(), 0);
}

TEST(GalilSimProcess, BadConfigurationExitsWithAnError) {
  Process p({"--port", "0", "--config", "/nonexistent/m3.json"});
  ASSERT_TRUE(p.started());
  EXPECT_EQ(p.wait_exit(), 2);
}

TEST(GalilSimProcess, ServesTheDmcProtocolOnAnEphemeralPort) {
  Process p({"--port", "0", "--config", HEXAPOD_SOURCE_DIR "/config/m3.json", "--time-scale", "20"});
  ASSERT_TRUE(p.started());
  const auto line = p.read_line();
  ASSERT_TRUE(line);
  ASSERT_EQ(line->rfind("listening 127.0.0.1:", 0), 0u) << *line;
  const int port = port_of(*line);
  ASSERT_GT(port, 0);

  Connection c(port);
  ASSERT_TRUE(c.connected());
  EXPECT_EQ(c.ask("\x12\x16"), "DMC4080 Rev 1.3k");
  EXPECT_EQ(c.ask("WH"), "IHA");
  EXPECT_EQ(c.ask("QZ"), "8, 52, 26, 36");

  c.send("a=1;XX;b=2");
  auto compound = c.replies(3);
  ASSERT_EQ(compound.size(), 3u);
  EXPECT_EQ(compound[0].kind, hexapod::protocol::GalilReply::Kind::ok);
  EXPECT_EQ(compound[1].kind, hexapod::protocol::GalilReply::Kind::rejected);
  EXPECT_EQ(compound[2].kind, hexapod::protocol::GalilReply::Kind::ok);
  EXPECT_EQ(c.ask("TC1"), "1 Unrecognized command");

  // A move on axis A: 0.1 mm, 1000 counts; poll _BGA as a driver does.
  c.send("SPA=50000;PRA=20000;BGA");
  EXPECT_EQ(c.replies(3).size(), 3u);
  bool done = false;
  for (int i = 0; i < 100 && !done; ++i) {
    done = c.ask("MG _BGA") == "0.0000";
    if (!done) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_TRUE(done);
  EXPECT_EQ(c.ask("TPA"), "1000");
  EXPECT_EQ(c.ask("TDA"), "20000");
  EXPECT_EQ(c.ask("SCA"), "1");

  // QR: 370 binary bytes then ':'.
  c.reader.expect_binary(370);
  c.send("QR");
  auto qr = c.replies(1);
  ASSERT_EQ(qr.size(), 1u);
  ASSERT_EQ(qr[0].kind, hexapod::protocol::GalilReply::Kind::binary);
  const auto record = hexapod::protocol::decode_galil_record(qr[0].bytes);
  ASSERT_TRUE(record.ok());
  EXPECT_EQ(record.record.axes[0].motor_position, 1000);
  EXPECT_EQ(record.record.axes[0].reference_position, 20000);

  // Data records streamed to a second connection (handle B).
  Connection records(port);
  ASSERT_TRUE(records.connected());
  EXPECT_EQ(records.ask("WH"), "IHB");
  c.send("DR 20,1");
  EXPECT_EQ(c.replies(1).size(), 1u);
  const std::string stream = records.read_bytes(3 * 370);
  ASSERT_EQ(stream.size(), 3u * 370);
  for (int i = 0; i < 3; ++i) {
    const auto* bytes = reinterpret_cast<const std::uint8_t*>(stream.data()) + 370 * i;
    const auto decoded = hexapod::protocol::decode_galil_record(std::span(bytes, 370));
    ASSERT_TRUE(decoded.ok()) << i;
    EXPECT_EQ(decoded.record.axes[0].motor_position, 1000);
  }
  c.send("DR 0");
  EXPECT_EQ(c.replies(1).size(), 1u);

  EXPECT_EQ(p.terminate(), 0);
}

TEST(GalilSimProcess, StartOptionsAndFaultsShowThroughTheProtocol) {
  Process p({"--port", "0", "--config", HEXAPOD_SOURCE_DIR "/config/m3.json", "--start-homed", "--start-legs",
             "1,2,3,4,5,-47.6", "--broken-forward-switch", "2", "--time-scale", "20"});
  ASSERT_TRUE(p.started());
  const auto line = p.read_line();
  ASSERT_TRUE(line);
  Connection c(port_of(*line));
  ASSERT_TRUE(c.connected());
  EXPECT_EQ(c.ask("TP ABCDEF"), "10000, 20000, 30000, 40000, 50000,-476000");
  EXPECT_EQ(c.ask("MG _LRF"), "0.0000");  // beyond its reverse switch
  EXPECT_EQ(c.ask("MG _LFB"), "0.0000");  // broken wire
  EXPECT_EQ(c.ask("MG _LFA"), "1.0000");
  EXPECT_EQ(p.terminate(), 0);
}

TEST(GalilSimProcess, ControlPortInjectsFaultsReadsTruthAndDropsConnections) {
  Process p({"--port", "0", "--control-port", "0", "--config", HEXAPOD_SOURCE_DIR "/config/m3.json", "--start-homed",
             "--time-scale", "20"});
  ASSERT_TRUE(p.started());
  const auto listening = p.read_line();
  const auto control_line = p.read_line();
  ASSERT_TRUE(listening && control_line);
  ASSERT_EQ(control_line->rfind("control 127.0.0.1:", 0), 0u) << *control_line;
  Connection control(port_of(*control_line));
  ASSERT_TRUE(control.connected());
  Connection dmc(port_of(*listening));
  ASSERT_TRUE(dmc.connected());
  EXPECT_EQ(dmc.ask("WH"), "IHA");

  EXPECT_EQ(control.ask_text("fault 2 forward_wire"), "ok");
  EXPECT_EQ(dmc.ask("MG _LFB"), "0.0000");  // the broken wire reads as an open switch
  EXPECT_EQ(control.ask_text("faults"), "ok 2:forward_wire");
  EXPECT_EQ(control.ask_text("clear"), "ok");
  EXPECT_EQ(dmc.ask("MG _LFB"), "1.0000");
  const std::string truth = control.ask_text("truth");
  EXPECT_EQ(truth.rfind("ok pose ", 0), 0u) << truth;
  EXPECT_NE(truth.find(" legs 0.000000000 0.000000000 0.000000000 0.000000000 0.000000000 0.000000000"),
            std::string::npos)
      << truth;
  EXPECT_NE(control.ask_text("status").find(" open 1 accepted 1 "), std::string::npos);
  EXPECT_EQ(control.ask_text("frobnicate").rfind("error ", 0), 0u);

  // A dropped link: the DMC connection closes, its handle is free for the next one.
  EXPECT_EQ(control.ask_text("drop"), "ok dropped 1");
  EXPECT_TRUE(dmc.closed_by_peer());
  Connection again(port_of(*listening));
  ASSERT_TRUE(again.connected());
  EXPECT_EQ(again.ask("WH"), "IHA");
  const std::string status = control.ask_text("status");
  EXPECT_NE(status.find("open 1 accepted 2"), std::string::npos) << status;
  EXPECT_EQ(p.terminate(), 0);
}

}  // namespace
