// Hostile and broken input to hexapodd as a process (issue 9): a Galil controller
// that answers garbage, half a reply or too late; configuration files that are
// truncated or wrong; a properties file that cannot be written.
#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <csignal>
#include <fstream>
#include <functional>
#include <mutex>
#include <sstream>

#include <fmt/format.h>

#include "galil_sim_process.hpp"

namespace hexapod::test {
namespace {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

std::string galil_sim_binary() { return std::string(HEXAPOD_BINARY_DIR) + "/sim/galil-sim"; }

std::string file_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// Raw bytes as docs/galil.md says the daemon logs them: CR as \r, LF as \n, other
// control and non-ASCII bytes as \xNN, the rest as they are.
std::string logged_form(const std::string& bytes) {
  std::string out;
  for (unsigned char c : bytes) {
    if (c == '\r') out += "\\r";
    else if (c == '\n') out += "\\n";
    else if (c < 0x20 || c >= 0x7f) out += fmt::format("\\x{:02x}", c);
    else out += static_cast<char>(c);
  }
  return out;
}

int loopback_socket(int port_or_zero, int* bound_port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  int one = 1;
  ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(port_or_zero));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    ::close(fd);
    return -1;
  }
  socklen_t len = sizeof addr;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
  if (bound_port) *bound_port = ntohs(addr.sin_port);
  return fd;
}

// A port that was free a moment ago (the kernel's ephemeral choice).
int free_loopback_port() {
  int port = 0;
  const int fd = loopback_socket(0, &port);
  if (fd >= 0) ::close(fd);
  return port;
}

bool something_listens_on(int port) {
  LineClient probe;
  return probe.connect(port, milliseconds(200));
}

void send_all_bytes(int fd, const std::string& bytes) {
  std::size_t sent = 0;
  while (fd >= 0 && sent < bytes.size()) {
    const ssize_t n = ::send(fd, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL);
    if (n <= 0) return;
    sent += static_cast<std::size_t>(n);
  }
}

// ---- A controller that misbehaves on demand -----------------------------------

// A fake Galil controller on 127.0.0.1: a proxy in front of a real galil-sim, so
// that connecting and configuring see the emulator's true replies. On demand it
// answers every later command with noise, with the first half of the emulator's
// reply (and then nothing), or with the reply held back past the daemon's command
// timeout, or with bytes that have bit 7 set (unsolicited output, with CW1) as fast
// as the daemon takes them. One daemon connection at a time; each one gets its own
// emulator handle.
class FaultyController {
 public:
  enum class Mode { pass, garbage, half_reply, too_slow, flood };
  static constexpr auto kLateBy = milliseconds(1500);  // beyond the 1 s command timeout

  explicit FaultyController(int emulator_port) : emulator_port_(emulator_port) {
    listener_ = loopback_socket(0, &port_);
    ::listen(listener_, 4);
    // Noise: fixed seed, longer than a data record (370 bytes + ':'), and not
    // starting with '?' nor ending the record's place with ':', so that it cannot
    // pass for a rejection or a framed record.
    std::uint32_t x = 12345;
    for (int i = 0; i < 400; ++i) {
      x = x * 1103515245u + 12345u;
      noise_.push_back(static_cast<char>((x >> 16) & 0xff));
    }
    noise_[0] = '\x15';
    noise_[370] = '#';
    thread_ = std::thread([this] { run(); });
  }
  ~FaultyController() {
    stop_ = true;
    thread_.join();
    drop_connection();
    ::close(listener_);
  }

  int port() const { return port_; }
  void set_mode(Mode m) { mode_ = m; }
  const std::string& noise() const { return noise_; }
  // The first reply cut in half since the mode was set (what the daemon saw).
  std::string first_half_reply() const {
    std::lock_guard lock(mutex_);
    return first_half_;
  }
  int misbehaved_replies() const { return misbehaved_; }

 private:
  void run() {
    std::string from_daemon;
    while (!stop_) {
      pollfd fds[3] = {{listener_, POLLIN, 0}, {daemon_, POLLIN, 0}, {emulator_, POLLIN, 0}};
      ::poll(fds, 3, flooding_ ? 1 : 10);  // fds of -1 are ignored
      for (int k = 0; flooding_ && daemon_ >= 0 && k < 16; ++k)
        if (::send(daemon_, flood_.data(), flood_.size(), MSG_NOSIGNAL | MSG_DONTWAIT) <= 0) break;
      if (!delayed_.empty() && Clock::now() >= release_at_) {
        send_all_bytes(daemon_, delayed_);
        delayed_.clear();
      }
      if (fds[0].revents & POLLIN) {
        const int accepted = ::accept4(listener_, nullptr, nullptr, SOCK_CLOEXEC);
        if (accepted >= 0) {
          drop_connection();
          from_daemon.clear();
          daemon_ = accepted;
          LineClient upstream;
          if (upstream.connect(emulator_port_, milliseconds(2000))) {
            emulator_ = ::dup(upstream.fd());
          }
          continue;  // the fds polled above belong to the previous pair
        }
      }
      char chunk[4096];
      if (daemon_ >= 0 && (fds[1].revents & (POLLIN | POLLHUP | POLLERR))) {
        const ssize_t n = ::recv(daemon_, chunk, sizeof chunk, 0);
        if (n <= 0) {
          drop_connection();
          continue;
        }
        from_daemon.append(chunk, static_cast<std::size_t>(n));
        for (auto cr = from_daemon.find('\r'); cr != std::string::npos; cr = from_daemon.find('\r')) {
          on_command(from_daemon.substr(0, cr + 1));
          from_daemon.erase(0, cr + 1);
        }
      }
      if (emulator_ >= 0 && (fds[2].revents & (POLLIN | POLLHUP | POLLERR))) {
        const ssize_t n = ::recv(emulator_, chunk, sizeof chunk, 0);
        if (n <= 0) {
          drop_connection();
          continue;
        }
        on_reply(std::string(chunk, static_cast<std::size_t>(n)));
      }
    }
  }

  void on_command(const std::string& command) {
    switch (mode_.load()) {
      case Mode::pass: send_all_bytes(emulator_, command); return;
      case Mode::garbage:
        ++misbehaved_;
        send_all_bytes(daemon_, noise_);
        return;
      case Mode::half_reply: cut_next_ = true; break;
      case Mode::too_slow: delay_next_ = true; break;
      case Mode::flood:
        ++misbehaved_;
        flooding_ = true;
        return;
    }
    send_all_bytes(emulator_, command);
  }

  void on_reply(const std::string& reply) {
    if (muted_) return;
    if (cut_next_) {
      cut_next_ = false;
      muted_ = true;  // the rest never comes
      ++misbehaved_;
      const std::string half = reply.substr(0, reply.size() / 2);
      {
        std::lock_guard lock(mutex_);
        if (first_half_.empty()) first_half_ = half;
      }
      send_all_bytes(daemon_, half);
      return;
    }
    if (delay_next_ || !delayed_.empty()) {
      if (delay_next_) {
        ++misbehaved_;
        release_at_ = Clock::now() + kLateBy;
      }
      delay_next_ = false;
      delayed_ += reply;
      return;
    }
    send_all_bytes(daemon_, reply);
  }

  void drop_connection() {
    if (daemon_ >= 0) ::close(daemon_);
    if (emulator_ >= 0) ::close(emulator_);
    daemon_ = emulator_ = -1;
    cut_next_ = delay_next_ = muted_ = flooding_ = false;
    delayed_.clear();
  }

  int emulator_port_;
  int listener_ = -1;
  int port_ = 0;
  std::string noise_;
  std::atomic<Mode> mode_{Mode::pass};
  std::atomic<bool> stop_{false};
  std::atomic<int> misbehaved_{0};
  mutable std::mutex mutex_;
  std::string first_half_;
  // Owned by the proxy thread:
  int daemon_ = -1;
  int emulator_ = -1;
  bool cut_next_ = false;
  bool delay_next_ = false;
  bool muted_ = false;
  bool flooding_ = false;
  const std::string flood_ = std::string(1 << 16, '\xff');
  std::string delayed_;
  Clock::time_point release_at_{};
  std::thread thread_;
};


// galil-sim at a pose away from home, homed, then the fake controller in front of
// it, then hexapodd connected through the fake one.
struct HostileRig {
  std::string dir;
  std::unique_ptr<ChildProcess> emulator;
  int emulator_port = 0;
  std::unique_ptr<FaultyController> controller;
  std::unique_ptr<Daemon> daemon;

  explicit HostileRig(const std::string& name) {
    dir = scratch_dir(name);
    emulator = std::make_unique<ChildProcess>(
        galil_sim_binary(),
        std::vector<std::string>{"--port", "0", "--config", source_path("config/m3.json"), "--start-homed",
                                 "--start-pose", "0.5,-0.3,1.2,0.01,0,0.02"},
        dir + "/galil-sim.log");
    emulator_port = listening_port(*emulator, milliseconds(10000)).value_or(0);
    EXPECT_GT(emulator_port, 0) << "galil-sim did not print its port";
    // Homed in this power cycle, as the controller's own variable says.
    EXPECT_EQ(raw_galil(emulator_port, "hxhomed=1"), ":");
    controller = std::make_unique<FaultyController>(emulator_port);
    daemon = std::make_unique<Daemon>(name + "_daemon",
                                      std::vector<std::string>{"--drive", "galil:127.0.0.1:" + std::to_string(controller->port())},
                                      1.0);
  }
  std::string log() const { return file_text(daemon->dir + "/hexapodd.log"); }
};

const std::vector<std::string> kPositionAttributes = {"x", "y", "z", "theta", "phi", "psi", "position",
                                                      "leg_lengths", "leg_deltas"};

json read_positions(LineClient& c) {
  json out = json::object();
  for (const auto& a : kPositionAttributes) {
    json r = ask(c, {{"id", 30}, {"op", "read"}, {"attrs", {a}}});
    out[a] = r.value("ok", false) ? r["values"][a] : json{{"error", r["error"]}};
  }
  return out;
}

bool same_numbers(const json& a, const json& b) {
  if (a.is_number() && b.is_number()) return std::abs(a.get<double>() - b.get<double>()) <= 1e-9;
  if (!a.is_array() || !b.is_array() || a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (!same_numbers(a[i], b[i])) return false;
  return true;
}

// Each position reading is refused, or INVALID with what the controller last sent
// before it went wrong (or null): never a value decoded from the bad bytes.
void expect_no_made_up_positions(LineClient& c, const json& before) {
  const json now = read_positions(c);
  for (const auto& a : kPositionAttributes) {
    const json& r = now[a];
    if (r.contains("error")) continue;
    EXPECT_EQ(r["quality"], "INVALID") << a << " is not marked INVALID while the controller cannot be read: " << r.dump();
    if (r["value"].is_null()) continue;
    EXPECT_TRUE(same_numbers(r["value"], before[a]["value"]))
        << a << " reads " << r.dump() << " but the controller last sent " << before[a].dump();
  }
}

std::string wait_for_state(LineClient& c, const std::string& wanted, milliseconds limit) {
  const auto deadline = Clock::now() + limit;
  std::string s = state_of(c);
  while (s != wanted && Clock::now() < deadline) {
    std::this_thread::sleep_for(milliseconds(20));
    s = state_of(c);
  }
  return s;
}

std::string status_of(LineClient& c) {
  json r = ask(c, {{"id", 31}, {"op", "read"}, {"attrs", {"Status"}}});
  return r.value("ok", false) ? r["values"]["Status"]["value"].get<std::string>() : r.dump();
}

std::size_t count_of(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (auto at = text.find(what); at != std::string::npos; at = text.find(what, at + what.size())) ++n;
  return n;
}

constexpr const char* kReconnected = "link re-established";

// Waits until the drive has reconnected once more than `before` times. An Init sent
// while the device's worker still holds the failed result of a read begun before
// the controller recovered would be followed by that stale FAULT (HexapodDevice
// applies a failed read whatever commands came since: reported to the lead).
void wait_for_reconnection(const HostileRig& rig, std::size_t before) {
  const auto deadline = Clock::now() + milliseconds(15000);
  while (count_of(rig.log(), kReconnected) <= before && Clock::now() < deadline)
    std::this_thread::sleep_for(milliseconds(50));
  EXPECT_GT(count_of(rig.log(), kReconnected), before) << "the drive did not reconnect:\n" << rig.log();
}

// The common course: connect and configure through the fake controller, misbehave,
// FAULT with the reason, the bytes in the log, nothing made up, the daemon still
// answering, Init refused while it lasts and recovering once it ends.
void misbehave_and_recover(const std::string& name, FaultyController::Mode mode, const std::string& reason_in_status,
                           const std::function<std::string(const FaultyController&)>& bytes_in_log) {
  HostileRig rig(name);
  LineClient c = rig.daemon->client();
  ASSERT_EQ(wait_for_state(c, "ON", milliseconds(5000)), "ON") << status_of(c);
  const json before = read_positions(c);
  ASSERT_TRUE(same_numbers(before["z"]["value"], json(1.2)) || std::abs(before["z"]["value"].get<double>() - 1.2) < 1e-3)
      << before.dump();  // the emulator's pose comes through the proxy

  rig.controller->set_mode(mode);
  // Detected within the command timeout (1 s) and a margin.
  ASSERT_EQ(wait_for_state(c, "FAULT", milliseconds(8000)), "FAULT") << status_of(c);
  EXPECT_GT(rig.controller->misbehaved_replies(), 0);
  const std::string status = status_of(c);
  EXPECT_NE(status.find(reason_in_status), std::string::npos) << status;
  EXPECT_NE(status.find("Init"), std::string::npos) << status;  // says what to do

  // The log has the bytes in printable form (it is flushed at info and above).
  const std::string expected = bytes_in_log(*rig.controller);
  const auto log_deadline = Clock::now() + milliseconds(3000);
  while (rig.log().find(expected) == std::string::npos && Clock::now() < log_deadline)
    std::this_thread::sleep_for(milliseconds(50));
  EXPECT_NE(rig.log().find(expected), std::string::npos) << "log lacks '" << expected << "':\n" << rig.log();

  expect_no_made_up_positions(c, before);

  // Other requests are still answered, on this connection and on a new one.
  LineClient other = rig.daemon->client();
  EXPECT_TRUE(ask(other, {{"id", 32}, {"op", "ping"}})["ok"].get<bool>());
  EXPECT_EQ(state_of(other), "FAULT");
  json refused = ask(other, {{"id", 33}, {"op", "write"}, {"attr", "z"}, {"value", 1.0}});
  EXPECT_FALSE(refused["ok"].get<bool>()) << refused.dump();
  EXPECT_EQ(refused["error"]["reason"], "NOT_ALLOWED") << refused.dump();

  // Init while the controller still misbehaves: refused with a reason, still FAULT.
  json init = ask(c, {{"id", 34}, {"op", "command"}, {"name", "Init"}}, milliseconds(15000));
  EXPECT_FALSE(init["ok"].get<bool>()) << init.dump();
  EXPECT_EQ(init["error"]["reason"], "DRIVE_ERROR") << init.dump();
  EXPECT_EQ(state_of(c), "FAULT");
  expect_no_made_up_positions(c, before);

  // The controller behaves again. The drive reconnects by itself (with back-off) and
  // the device stays in FAULT until Init; then the true pose is back. (Init is sent
  // once the drive has reconnected: see wait_for_reconnection.)
  const std::size_t reconnections = count_of(rig.log(), kReconnected);
  rig.controller->set_mode(FaultyController::Mode::pass);
  wait_for_reconnection(rig, reconnections);
  EXPECT_EQ(state_of(c), "FAULT");
  for (int i = 0; i < 20; ++i) {
    init = ask(c, {{"id", 35}, {"op", "command"}, {"name", "Init"}}, milliseconds(15000));
    if (init["ok"].get<bool>()) break;
    std::this_thread::sleep_for(milliseconds(200));
  }
  ASSERT_TRUE(init["ok"].get<bool>()) << init.dump();
  EXPECT_EQ(wait_for_state(c, "ON", milliseconds(3000)), "ON") << status_of(c);
  const json after = read_positions(c);
  for (const auto& a : {"x", "y", "z", "position"}) {
    EXPECT_EQ(after[a]["quality"], "VALID") << a << ": " << after[a].dump();
    const json& v = after[a]["value"];
    const json& b = before[a]["value"];
    if (v.is_number()) EXPECT_NEAR(v.get<double>(), b.get<double>(), 1e-6) << a;
    else
      for (std::size_t i = 0; i < b.size(); ++i) EXPECT_NEAR(v[i].get<double>(), b[i].get<double>(), 1e-6) << a << i;
  }
  EXPECT_TRUE(rig.daemon->process->running());
}

TEST(BrokenController, WithoutUdpTheRecordsArePolledOnTheCommandHandle) {
  // The proxy passes TCP only, as a firewall that drops UDP would: the drive finds no
  // UDP handle, says so once, and polls QR; the platform still moves.
  HostileRig rig("hostile_no_udp");
  LineClient c = rig.daemon->client();
  ASSERT_EQ(wait_for_state(c, "ON", milliseconds(5000)), "ON") << status_of(c);
  const std::string drive =
      ask(c, {{"id", 40}, {"op", "read"}, {"attrs", {"diagnostics"}}})["values"]["diagnostics"]["value"]["drive"].get<std::string>();
  EXPECT_NE(drive.find("records polled (QR): no UDP handle"), std::string::npos) << drive;
  EXPECT_EQ(count_of(rig.log(), "polling QR on the command handle instead of the DR stream"), 1u) << rig.log();
  ASSERT_TRUE(ask(c, {{"id", 41}, {"op", "command"}, {"name", "MoveTo"}, {"arg", {{"z", 1.0}}}})["ok"].get<bool>());
  EXPECT_EQ(wait_not_moving(c), "ON");
  EXPECT_NEAR(read_positions(c)["z"]["value"].get<double>(), 1.0, 1e-3);
}

TEST(BrokenController, GarbageGivesFaultWithTheBytesLogged) {
  misbehave_and_recover("hostile_garbage", FaultyController::Mode::garbage, "does not parse",
                        [](const FaultyController& f) { return logged_form(f.noise().substr(0, 24)); });
}

TEST(BrokenController, HalfAReplyGivesFaultWithThePartLogged) {
  misbehave_and_recover("hostile_half", FaultyController::Mode::half_reply, "partial",
                        [](const FaultyController& f) { return logged_form(f.first_half_reply().substr(0, 24)); });
}

TEST(BrokenController, ALateReplyGivesFaultAndIsNotTakenForTheNextOne) {
  misbehave_and_recover("hostile_slow", FaultyController::Mode::too_slow, "no reply to '",
                        [](const FaultyController&) { return std::string("within 1000 ms"); });
}

// Peak resident memory of a process (kB), from /proc.
long peak_memory_kb(int pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::stol(line.substr(6));
  return -1;
}

TEST(BrokenController, AFloodOfBytesGivesFaultAndDoesNotGrowTheDaemon) {
  long before_kb = 0;
  long after_kb = 0;
  {
    HostileRig rig("hostile_flood");
    LineClient c = rig.daemon->client();
    ASSERT_EQ(wait_for_state(c, "ON", milliseconds(5000)), "ON") << status_of(c);
    before_kb = peak_memory_kb(rig.daemon->process->pid());
    const json before = read_positions(c);
    rig.controller->set_mode(FaultyController::Mode::flood);
    ASSERT_EQ(wait_for_state(c, "FAULT", milliseconds(8000)), "FAULT") << status_of(c);
    EXPECT_NE(status_of(c).find("does not parse"), std::string::npos) << status_of(c);
    // The reconnections meet the flood on text commands (^R^V): each one is cut off
    // after a bounded number of bytes, not at the command timeout.
    const auto deadline = Clock::now() + milliseconds(8000);
    while (rig.log().find("bytes without a complete reply") == std::string::npos && Clock::now() < deadline)
      std::this_thread::sleep_for(milliseconds(50));
    EXPECT_NE(rig.log().find("bytes without a complete reply; unsolicited: \\x7f\\x7f"), std::string::npos) << rig.log();
    expect_no_made_up_positions(c, before);
    EXPECT_TRUE(ask(c, {{"id", 36}, {"op", "ping"}})["ok"].get<bool>());
    after_kb = peak_memory_kb(rig.daemon->process->pid());
    const std::size_t reconnections = count_of(rig.log(), kReconnected);
    rig.controller->set_mode(FaultyController::Mode::pass);
    wait_for_reconnection(rig, reconnections);
    json init;
    for (int i = 0; i < 20; ++i) {
      init = ask(c, {{"id", 37}, {"op", "command"}, {"name", "Init"}}, milliseconds(15000));
      if (init["ok"].get<bool>()) break;
      std::this_thread::sleep_for(milliseconds(200));
    }
    ASSERT_TRUE(init["ok"].get<bool>()) << init.dump();
    EXPECT_EQ(wait_for_state(c, "ON", milliseconds(3000)), "ON") << status_of(c);
  }
  // What one exchange may take in is bounded (64 KiB), far below this margin.
  EXPECT_LT(after_kb - before_kb, 32 * 1024) << "peak memory " << before_kb << " kB -> " << after_kb << " kB";
}

// ---- Configuration files ------------------------------------------------------

struct Refusal {
  std::optional<int> exit_status;
  std::string log;
  bool printed_listening = false;
  bool listened_after = false;
};

// hexapodd on `config_text`, asked to listen on a free port (from the file).
Refusal start_with_configuration(const std::string& name, const std::string& config_text, int port) {
  const std::string dir = scratch_dir(name);
  const std::string file = dir + "/hexapodd.json";
  std::ofstream(file) << config_text;
  ChildProcess p(hexapodd_path(), {"--config", file, "--state-dir", dir, "--port", std::to_string(port)}, dir + "/err.log");
  Refusal r;
  r.exit_status = p.wait(milliseconds(10000));
  r.printed_listening = p.wait_for("listening", milliseconds(100)).has_value();
  r.listened_after = something_listens_on(port);
  r.log = file_text(dir + "/err.log");
  return r;
}

std::string daemon_file(const std::string& hexapod, const std::string& drive) {
  return json::parse(R"({"server": {"bind": "127.0.0.1"}, "devices": [{"name": "sim/hexapod/m3", "hexapod": ")" + hexapod +
                     R"(", "drive": )" + drive + "}]}")
      .dump(2);
}

void expect_refused(const Refusal& r, const std::vector<std::string>& named) {
  ASSERT_TRUE(r.exit_status.has_value()) << "hexapodd still running on a bad configuration";
  EXPECT_NE(*r.exit_status, 0);
  EXPECT_EQ(*r.exit_status, 2) << r.log;  // the daemon's exit code for a refused configuration
  EXPECT_FALSE(r.printed_listening);
  EXPECT_FALSE(r.listened_after);
  EXPECT_NE(r.log.find("configuration refused"), std::string::npos) << r.log;
  for (const auto& n : named) EXPECT_NE(r.log.find(n), std::string::npos) << "'" << n << "' not named in:\n" << r.log;
}

TEST(BrokenConfiguration, ATruncatedFileIsRefused) {
  const std::string whole = daemon_file(source_path("config/m3.json"), R"({"type": "sim", "seed": 1})");
  // Cut where a disk filling up or an editor's crash would: mid-value.
  const std::string cut = whole.substr(0, whole.find("\"seed\"") + 9);
  const Refusal r = start_with_configuration("config_truncated", cut, free_loopback_port());
  expect_refused(r, {"hexapodd.json", "not valid JSON"});
}

TEST(BrokenConfiguration, AnEmptyFileIsRefused) {
  const Refusal r = start_with_configuration("config_empty", "", free_loopback_port());
  expect_refused(r, {"hexapodd.json", "not valid JSON"});
}

TEST(BrokenConfiguration, AWrongTypeDeepInTheDriveIsNamed) {
  {
    const Refusal r = start_with_configuration(
        "config_drive_type",
        daemon_file(source_path("config/m3.json"), R"({"type": "galil", "host": "127.0.0.1", "command_timeout_s": "fast"})"),
        free_loopback_port());
    expect_refused(r, {"devices[0].drive.command_timeout_s"});
  }
  {
    const Refusal r = start_with_configuration(
        "config_drive_pose",
        daemon_file(source_path("config/m3.json"), R"({"type": "sim", "start_pose_mm_deg": [0, 0, "1.5", 0, 0, 0]})"),
        free_loopback_port());
    expect_refused(r, {"devices[0].drive.start_pose_mm_deg"});
  }
  {
    const Refusal r = start_with_configuration(
        "config_drive_port", daemon_file(source_path("config/m3.json"), R"({"type": "galil", "port": 70000})"),
        free_loopback_port());
    expect_refused(r, {"devices[0].drive.port"});
  }
}

TEST(BrokenConfiguration, AMissingHexapodFileIsNamed) {
  const std::string missing = scratch_dir("config_missing_target") + "/no-such-m3.json";
  const Refusal r = start_with_configuration("config_missing_hexapod",
                                             daemon_file(missing, R"({"type": "sim"})"), free_loopback_port());
  expect_refused(r, {"devices[0].hexapod", "no-such-m3.json"});
}

TEST(BrokenConfiguration, ABrokenHexapodFileIsNamedWithItsField) {
  const std::string dir = scratch_dir("config_bad_hexapod_target");
  std::ifstream in(source_path("config/m3.json"));
  json hexapod = json::parse(in);
  hexapod["legs"]["backlash_um"][3] = "lots";
  std::ofstream(dir + "/m3.json") << hexapod.dump(2);
  const Refusal r = start_with_configuration("config_bad_hexapod", daemon_file(dir + "/m3.json", R"({"type": "sim"})"),
                                             free_loopback_port());
  expect_refused(r, {"devices[0].hexapod", "legs.backlash_um[3]"});
}

// ---- The properties file ------------------------------------------------------

json pivot_in(const std::string& properties_file) {
  json j = json::parse(file_text(properties_file), nullptr, false);
  // The pivot is kept as the object frame's origin (docs/frames.md).
  return j.is_object() && j.contains("object_frame") ? json({j["object_frame"][0], j["object_frame"][1], j["object_frame"][2]})
                                                     : json();
}

// Makes the next write of `file` fail: a read-only state directory, or, where the
// daemon's user writes through permissions (root), a directory standing where the
// store creates its temporary file. Returns how, for the messages.
std::string make_the_next_write_fail(const std::string& dir, const std::string& file) {
  ::chmod(dir.c_str(), 0555);
  const std::string probe = dir + "/write-probe";
  const int fd = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) return "a read-only state directory";
  ::close(fd);
  ::unlink(probe.c_str());
  ::chmod(dir.c_str(), 0755);
  std::filesystem::create_directory(file + ".tmp");
  return "a directory in place of " + file + ".tmp (permissions do not stop this user)";
}

void undo_the_failure(const std::string& dir, const std::string& file) {
  ::chmod(dir.c_str(), 0755);
  std::error_code ec;
  if (std::filesystem::is_directory(file + ".tmp", ec)) std::filesystem::remove(file + ".tmp", ec);
}

json set_pivot(LineClient& c, double z) {
  return ask(c, {{"id", 40}, {"op", "command"}, {"name", "SetPivot"}, {"arg", {0.0, 0.0, z}}});
}

// Two saves, then a change whose save fails, then a stop while saves still fail;
// what the client was told, what the disk holds, and what a restart reads.
struct FailedWrite {
  std::string how;             // how the write was made to fail
  std::string file;            // the properties file
  std::string saved;           // its text after the last good save
  std::string saved_backup;    // its .bak then
  json reply;                  // to the change that could not be saved
  std::string log;             // the daemon's log
  std::string file_after;      // the file after the failed save and the stop
  std::string backup_after;
  json pivot_after_restart;    // as the restarted daemon reads it
};

FailedWrite failed_write(const std::string& name) {
  FailedWrite out;
  std::string dir;
  {
    Daemon d(name);
    dir = d.dir;
    out.file = dir + "/sim_hexapod_m3.properties.json";
    LineClient c = d.client();
    EXPECT_TRUE(set_pivot(c, 10.0)["ok"].get<bool>());
    EXPECT_TRUE(set_pivot(c, 20.0)["ok"].get<bool>());
    out.saved = file_text(out.file);
    out.saved_backup = file_text(out.file + ".bak");
    out.how = make_the_next_write_fail(dir, out.file);
    out.reply = set_pivot(c, 30.0);
    EXPECT_TRUE(ask(c, {{"id", 41}, {"op", "ping"}})["ok"].get<bool>());  // still serving
    const auto deadline = Clock::now() + milliseconds(3000);
    while (file_text(dir + "/hexapodd.log").find("unchanged") == std::string::npos && Clock::now() < deadline)
      std::this_thread::sleep_for(milliseconds(50));
    d.process->signal(SIGTERM);
    EXPECT_TRUE(d.process->wait(milliseconds(10000)).has_value());
    out.log = file_text(dir + "/hexapodd.log");
    out.file_after = file_text(out.file);
    out.backup_after = file_text(out.file + ".bak");
  }
  undo_the_failure(dir, out.file);
  Daemon again(name, {}, 20.0, /*fresh=*/false);
  LineClient c = again.client();
  json r = ask(c, {{"id", 42}, {"op", "read"}, {"attrs", {"pivot"}}});
  out.pivot_after_restart = r.value("ok", false) ? r["values"]["pivot"]["value"] : r;
  return out;
}

TEST(PropertiesFile, AFailedWriteKeepsTheSavedFileAndARestartHasTheLastSavedValue) {
  const FailedWrite w = failed_write("props_failed_write");
  EXPECT_EQ(pivot_in(w.file), json({0.0, 0.0, 20.0}));
  // Both saved versions, the last and the one before, are as they were.
  EXPECT_EQ(json::parse(w.saved)["object_frame"], json({0.0, 0.0, 20.0, 0.0, 0.0, 0.0}));
  EXPECT_EQ(json::parse(w.saved_backup)["object_frame"], json({0.0, 0.0, 10.0, 0.0, 0.0, 0.0}));
  EXPECT_EQ(w.file_after, w.saved) << w.how;
  EXPECT_EQ(w.backup_after, w.saved_backup) << w.how;
  EXPECT_FALSE(std::filesystem::exists(w.file + ".tmp")) << "a temporary file was left behind";
  // The failure is logged, naming the file and saying that the old one stands.
  EXPECT_NE(w.log.find("sim_hexapod_m3.properties.json"), std::string::npos) << w.how << ":\n" << w.log;
  EXPECT_NE(w.log.find("unchanged"), std::string::npos) << w.how << ":\n" << w.log;
  EXPECT_EQ(w.pivot_after_restart, json({0.0, 0.0, 20.0})) << w.how;
}

// The client whose change could not be saved is told so, with the file named: the
// change is in force until the daemon stops, and the error says it was not saved.
TEST(PropertiesFile, AFailedWriteIsAnErrorToTheClientNamingTheFile) {
  const FailedWrite w = failed_write("props_failed_write_reply");
  EXPECT_FALSE(w.reply.value("ok", true)) << w.how << ": " << w.reply.dump();
  EXPECT_NE(w.reply.dump().find("sim_hexapod_m3.properties.json"), std::string::npos) << w.how << ": " << w.reply.dump();
  EXPECT_EQ(w.file_after, w.saved) << w.how;
  EXPECT_EQ(w.pivot_after_restart, json({0.0, 0.0, 20.0})) << w.how;
}

}  // namespace
}  // namespace hexapod::test
