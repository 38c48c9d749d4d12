// hexapodd under load (a bench program, not a test): starts the daemon on its
// simulator and runs, all at once, for --seconds:
//  - readers: clients each on its own connection and thread, blocking
//    request/reply reads of x, y, z as fast as they can;
//  - subscribers: periodic events of z every --period s (1 kHz by default);
//  - one client that subscribes the same way and then never reads its socket
//    (small SO_RCVBUF, so its kernel buffers fill at once): the "hog";
//  - a mover that keeps commanding MoveTo z = 2 mm and back, waiting for each
//    move to end, so the load is measured during moves.
// It reports request latency and rate, events delivered and dropped per
// subscriber, the hog's dropped events and queue, and the daemon's memory
// (VmRSS, VmHWM). The same load runs twice, each time on a fresh daemon: without
// the hog, then with it; the ratios show whether the hog slows the others or
// makes the daemon grow.
//
//   load_bench [--seconds 10] [--rounds 1] [--readers 64] [--subscribers 16]
//              [--hog-attrs z] [--only without|with] [--json FILE]
#include <CLI/CLI.hpp>
#include <algorithm>
#include <arpa/inet.h>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <netinet/in.h>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <sys/socket.h>
#include <thread>
#include <unistd.h>
#include <vector>

#include "bench_support.hpp"

using namespace hexapod::test;
using hexapod::bench::first_line_of;
using hexapod::bench::percentile_of;
using json = nlohmann::json;
using Clock = std::chrono::steady_clock;

namespace {

struct LoadSettings {
  double seconds = 10;         // s, length of the measured window
  double warmup = 1;           // s, every client running before the window opens
  int readers = 64;
  int subscribers = 16;
  double period = 0.001;       // s, periodic event period of the subscribers and the hog
  int hog_receive_buffer = 4096;  // bytes asked for the hog's SO_RCVBUF (Linux doubles it)
  std::vector<std::string> hog_attrs = {"z"};  // the hog's subscription; more attributes fill its buffers faster
  double move_z = 2;           // mm, the mover goes between z = 0 and this
  // Without the hog, run in its place a client with the same subscription that
  // does read: the two phases then differ only in whether that client reads.
  bool reading_twin = false;
};

struct Memory {
  long rss_kb = 0;  // VmRSS
  long hwm_kb = 0;  // VmHWM: the peak resident set since the daemon started
};

Memory daemon_memory(int pid) {
  Memory m;
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(status, line)) {
    std::istringstream fields(line);
    std::string key;
    long kb = 0;
    fields >> key >> kb;
    if (key == "VmRSS:") m.rss_kb = kb;
    if (key == "VmHWM:") m.hwm_kb = kb;
  }
  return m;
}

// Bytes the kernel holds for one loopback connection, from /proc/net/tcp: the
// sender's unacknowledged or unsent bytes (tx_queue) of the socket bound to
// `local_port` talking to `remote_port`, and the receiver's unread bytes (rx_queue)
// of the opposite socket.
struct KernelBacklog {
  long daemon_send_queue = 0;  // bytes, the daemon's socket to the hog
  long hog_receive_queue = 0;  // bytes, the hog's own socket
};

KernelBacklog kernel_backlog(int daemon_port, int hog_port) {
  KernelBacklog backlog;
  std::ifstream table("/proc/net/tcp");
  std::string line;
  std::getline(table, line);  // header
  while (std::getline(table, line)) {
    std::istringstream fields(line);
    std::string slot, local, remote, state, queues;
    fields >> slot >> local >> remote >> state >> queues;
    const auto port_of = [](const std::string& address) {
      const auto colon = address.find(':');
      return colon == std::string::npos ? -1 : static_cast<int>(std::stol(address.substr(colon + 1), nullptr, 16));
    };
    const auto colon = queues.find(':');
    if (colon == std::string::npos) continue;
    const long tx = std::stol(queues.substr(0, colon), nullptr, 16);
    const long rx = std::stol(queues.substr(colon + 1), nullptr, 16);
    if (port_of(local) == daemon_port && port_of(remote) == hog_port) backlog.daemon_send_queue = tx;
    if (port_of(local) == hog_port && port_of(remote) == daemon_port) backlog.hog_receive_queue = rx;
  }
  return backlog;
}

json ask_json(LineClient& c, const json& request, std::chrono::milliseconds timeout = std::chrono::milliseconds(5000)) {
  auto line = c.request(request.dump(), timeout);
  return line ? json::parse(*line, nullptr, false) : json();
}

// The window every measuring thread looks at: counts only while it is open.
enum class Phase { Warmup, Measuring, Done };

struct SubscriberResult {
  std::uint64_t received = 0;        // events read by the client inside the window
  double max_gap_ms = 0;             // longest time between two events inside the window
  std::uint64_t server_sent = 0;     // the session's events_sent (whole connection)
  std::uint64_t server_dropped = 0;  // the session's events_dropped
  bool ok = false;
};

struct HogResult {
  bool subscribed = false;
  int receive_buffer = 0;            // bytes, SO_RCVBUF as the kernel set it
  std::uint64_t server_sent = 0;
  std::uint64_t server_dropped = 0;
  std::uint64_t queued = 0;          // lines waiting in the daemon when the window closed
  KernelBacklog kernel_peak;         // the largest seen during the window
  KernelBacklog kernel_end;          // when the window closed
  bool stats_ok = false;
};

struct MoverResult {
  int moves_done = 0;
  int moves_refused = 0;
  double mean_move_s = 0;
  std::string last_error;
};

struct PhaseResult {
  int round = 1;
  bool with_hog = false;
  bool ok = false;
  std::string failure;
  double seconds = 0;
  std::uint64_t requests = 0;
  std::uint64_t request_failures = 0;
  double request_rate = 0;  // requests/s, all readers
  double latency_p50_us = 0, latency_p99_us = 0, latency_max_us = 0;
  std::vector<SubscriberResult> subscribers;
  double events_mean = 0, events_min = 0, events_max = 0;  // per subscriber, inside the window
  std::uint64_t subscribers_dropped = 0;
  HogResult hog;
  MoverResult mover;
  Memory memory_start, memory_during_peak, memory_end, memory_after;
  std::uint64_t server_events_dropped = 0;
  int sessions_active = 0;
  std::uint64_t twin_received = 0;  // events the reading twin read (whole run), when there is one
};

// A raw client that subscribes and then never reads again.
class Hog {
 public:
  ~Hog() {
    if (fd_ >= 0) ::close(fd_);
  }
  bool connect(int port, int receive_buffer) {
    fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd_ < 0) return false;
    // Before connect, so the advertised window is small from the first byte.
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &receive_buffer, sizeof receive_buffer);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(static_cast<std::uint16_t>(port));
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::connect(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) return false;
    socklen_t size = sizeof receive_buffer_;
    ::getsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &receive_buffer_, &size);
    sockaddr_in local{};
    socklen_t local_size = sizeof local;
    if (::getsockname(fd_, reinterpret_cast<sockaddr*>(&local), &local_size) == 0) local_port_ = ntohs(local.sin_port);
    return true;
  }
  bool send_line(const std::string& line) {
    const std::string bytes = line + "\n";
    std::size_t sent = 0;
    while (sent < bytes.size()) {
      const ssize_t n = ::send(fd_, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL);
      if (n <= 0) return false;
      sent += static_cast<std::size_t>(n);
    }
    return true;
  }
  // Reads until a line containing `marker`; every other line is discarded.
  std::optional<std::string> read_until(const std::string& marker, std::chrono::milliseconds timeout) {
    const auto deadline = Clock::now() + timeout;
    timeval tv{0, 100000};
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    while (Clock::now() < deadline) {
      for (std::size_t newline; (newline = buffer_.find('\n')) != std::string::npos;) {
        std::string line = buffer_.substr(0, newline);
        buffer_.erase(0, newline + 1);
        if (line.find(marker) != std::string::npos) return line;
      }
      char chunk[65536];
      const ssize_t n = ::recv(fd_, chunk, sizeof chunk, 0);
      if (n == 0) return std::nullopt;
      if (n < 0) {
        if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) continue;
        return std::nullopt;
      }
      buffer_.append(chunk, static_cast<std::size_t>(n));
    }
    return std::nullopt;
  }
  int receive_buffer() const { return receive_buffer_; }
  int local_port() const { return local_port_; }

 private:
  int fd_ = -1;
  int receive_buffer_ = 0;
  int local_port_ = 0;
  std::string buffer_;
};

PhaseResult run_phase(const LoadSettings& settings, bool with_hog) {
  PhaseResult result;
  result.with_hog = with_hog;
  result.seconds = settings.seconds;
  const std::string dir = scratch_dir(with_hog ? "load_bench_with_hog" : "load_bench_without_hog");
  // The daemon of `make run`, but with room for every client of the bench on one
  // address: all of them connect from 127.0.0.1, beyond the default cap of 64.
  const auto daemon_process = hexapod::bench::start_hexapodd(dir, 256);
  ChildProcess& daemon = *daemon_process;
  const auto port_found = listening_port(daemon, std::chrono::milliseconds(15000));
  if (!port_found) {
    result.failure = "hexapodd did not start; see " + dir + "/hexapodd.log";
    return result;
  }
  const int port = *port_found;
  LineClient control;
  if (!control.connect(port)) {
    result.failure = "cannot connect to hexapodd";
    return result;
  }
  // The simulator starts homed; moves need a VALID pose estimate first.
  const auto valid_deadline = Clock::now() + std::chrono::seconds(15);
  while (Clock::now() < valid_deadline) {
    json r = ask_json(control, {{"op", "read"}, {"attrs", {"z"}}});
    if (r.value("ok", false) && r["values"]["z"].value("quality", "") == "VALID") break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  result.memory_start = daemon_memory(daemon.pid());

  std::atomic<Phase> phase{Phase::Warmup};
  std::atomic<int> ready{0};
  const int clients = settings.readers + settings.subscribers + 2;

  // Readers.
  std::vector<std::vector<double>> latencies(static_cast<std::size_t>(settings.readers));
  std::atomic<std::uint64_t> request_failures{0};
  std::vector<std::thread> threads;
  for (int k = 0; k < settings.readers; ++k) {
    threads.emplace_back([&, k] {
      auto& mine = latencies[static_cast<std::size_t>(k)];
      mine.reserve(1 << 16);
      LineClient c;
      const bool connected = c.connect(port);
      ++ready;
      if (!connected) {
        ++request_failures;
        return;
      }
      const std::string request = json{{"id", k}, {"op", "read"}, {"attrs", {"x", "y", "z"}}}.dump();
      for (Phase now; (now = phase.load()) != Phase::Done;) {
        const auto t0 = Clock::now();
        const auto reply = c.request(request);
        const auto t1 = Clock::now();
        if (!reply || reply->find("\"ok\":true") == std::string::npos) {
          ++request_failures;
          if (!reply) return;
          continue;
        }
        if (now == Phase::Measuring && phase.load() == Phase::Measuring)
          mine.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
      }
    });
  }

  // Subscribers.
  result.subscribers.resize(static_cast<std::size_t>(settings.subscribers));
  const json subscribe = {{"id", "sub"}, {"op", "subscribe"}, {"attr", "z"}, {"event", "periodic"}, {"period", settings.period}};
  for (int k = 0; k < settings.subscribers; ++k) {
    threads.emplace_back([&, k] {
      SubscriberResult& mine = result.subscribers[static_cast<std::size_t>(k)];
      LineClient c;
      const bool connected = c.connect(port);
      const json reply = connected ? ask_json(c, subscribe) : json();
      ++ready;
      if (!reply.is_object() || !reply.value("ok", false)) return;
      Clock::time_point last{};
      while (phase.load() != Phase::Done) {
        const auto line = c.read_line(std::chrono::milliseconds(200));
        if (!line) {
          if (!c.connected()) return;
          continue;
        }
        if (line->find("\"event\":\"periodic\"") == std::string::npos) continue;
        if (phase.load() != Phase::Measuring) continue;
        const auto now = Clock::now();
        if (mine.received > 0)
          mine.max_gap_ms = std::max(mine.max_gap_ms, std::chrono::duration<double, std::milli>(now - last).count());
        last = now;
        ++mine.received;
      }
      // The session's own counters; request() passes over the events still coming.
      const json stats = ask_json(c, {{"id", "stats"}, {"op", "stats"}});
      if (stats.value("ok", false)) {
        mine.server_sent = stats["session"]["events_sent"].get<std::uint64_t>();
        mine.server_dropped = stats["session"]["events_dropped"].get<std::uint64_t>();
        mine.ok = true;
      }
    });
  }

  // The hog: subscribes, reads the subscribe reply, then never reads until the end.
  // Or, without it and if asked, its reading twin.
  Hog hog;
  json hog_subscribe = subscribe;
  hog_subscribe.erase("attr");
  hog_subscribe["attrs"] = settings.hog_attrs;
  std::atomic<std::uint64_t> twin_received{0};
  if (!with_hog && settings.reading_twin) {
    threads.emplace_back([&] {
      LineClient c;
      const bool connected = c.connect(port);
      const json reply = connected ? ask_json(c, hog_subscribe) : json();
      ++ready;
      if (!reply.is_object() || !reply.value("ok", false)) return;
      while (phase.load() != Phase::Done) {
        const auto line = c.read_line(std::chrono::milliseconds(200));
        if (!line && !c.connected()) return;
        if (line) ++twin_received;
      }
    });
  } else {
    ++ready;
  }
  if (with_hog) {
    if (hog.connect(port, settings.hog_receive_buffer) && hog.send_line(hog_subscribe.dump())) {
      const auto reply = hog.read_until("\"id\":\"sub\"", std::chrono::milliseconds(5000));
      result.hog.subscribed = reply && reply->find("\"ok\":true") != std::string::npos;
    }
    result.hog.receive_buffer = hog.receive_buffer();
  }
  ++ready;

  // The mover.
  std::atomic<bool> mover_running{true};
  threads.emplace_back([&] {
    LineClient c;
    if (!c.connect(port)) return;
    double total = 0;
    for (double target = settings.move_z; mover_running.load(); target = target == 0 ? settings.move_z : 0) {
      const auto t0 = Clock::now();
      json reply = ask_json(c, {{"op", "command"}, {"name", "MoveTo"}, {"arg", {{"z", target}}}});
      if (!reply.value("ok", false)) {
        ++result.mover.moves_refused;
        result.mover.last_error = reply.is_object() ? reply.value("error", json()).dump() : "no reply";
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        continue;
      }
      // Wait for the end of the move (MOVING, then ON), whatever the phase: a move is never left running.
      std::string state = "MOVING";
      while (state == "MOVING") {
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
        json s = ask_json(c, {{"op", "state"}});
        if (!s.is_object()) break;
        state = s.value("state", "");
      }
      if (state != "ON") {
        result.mover.last_error = "move ended in state " + state;
        break;
      }
      ++result.mover.moves_done;
      total += std::chrono::duration<double>(Clock::now() - t0).count();
    }
    if (result.mover.moves_done > 0) result.mover.mean_move_s = total / result.mover.moves_done;
  });

  // Every client connected (and subscribed), then the warmup, then the window.
  const auto ready_deadline = Clock::now() + std::chrono::seconds(30);
  while (ready.load() < clients && Clock::now() < ready_deadline) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  std::this_thread::sleep_for(std::chrono::duration<double>(settings.warmup));
  phase = Phase::Measuring;
  const auto window_start = Clock::now();
  const auto window_end = window_start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(settings.seconds));
  while (Clock::now() < window_end) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    const Memory now = daemon_memory(daemon.pid());
    result.memory_during_peak.rss_kb = std::max(result.memory_during_peak.rss_kb, now.rss_kb);
    result.memory_during_peak.hwm_kb = std::max(result.memory_during_peak.hwm_kb, now.hwm_kb);
    if (with_hog) {
      const KernelBacklog backlog = kernel_backlog(port, hog.local_port());
      result.hog.kernel_peak.daemon_send_queue = std::max(result.hog.kernel_peak.daemon_send_queue, backlog.daemon_send_queue);
      result.hog.kernel_peak.hog_receive_queue = std::max(result.hog.kernel_peak.hog_receive_queue, backlog.hog_receive_queue);
    }
  }
  phase = Phase::Done;
  const double window = std::chrono::duration<double>(Clock::now() - window_start).count();
  result.seconds = window;
  result.memory_end = daemon_memory(daemon.pid());
  if (with_hog) result.hog.kernel_end = kernel_backlog(port, hog.local_port());

  // The hog's counters: it asks for stats, then reads through its backlog to the reply.
  if (with_hog && result.hog.subscribed && hog.send_line(json{{"id", "hog-stats"}, {"op", "stats"}}.dump())) {
    if (const auto line = hog.read_until("\"id\":\"hog-stats\"", std::chrono::milliseconds(10000))) {
      const json stats = json::parse(*line, nullptr, false);
      if (stats.is_object() && stats.value("ok", false)) {
        result.hog.server_sent = stats["session"]["events_sent"].get<std::uint64_t>();
        result.hog.server_dropped = stats["session"]["events_dropped"].get<std::uint64_t>();
        result.hog.queued = stats["session"]["queued"].get<std::uint64_t>();
        result.hog.stats_ok = true;
      }
    }
  }
  mover_running = false;
  for (auto& t : threads) t.join();
  const json server_stats = ask_json(control, {{"op", "stats"}});
  if (server_stats.value("ok", false)) {
    result.server_events_dropped = server_stats["server"]["events_dropped"].get<std::uint64_t>();
    result.sessions_active = server_stats["server"]["sessions_active"].get<int>();
  }

  result.twin_received = twin_received.load();
  std::vector<double> all;
  for (auto& v : latencies) all.insert(all.end(), v.begin(), v.end());
  std::sort(all.begin(), all.end());
  result.requests = all.size();
  result.request_failures = request_failures.load();
  result.request_rate = static_cast<double>(all.size()) / window;
  result.latency_p50_us = percentile_of(all, 0.5);
  result.latency_p99_us = percentile_of(all, 0.99);
  result.latency_max_us = all.empty() ? 0 : all.back();
  if (!result.subscribers.empty()) {
    double sum = 0;
    result.events_min = 1e300;
    for (const auto& s : result.subscribers) {
      const double n = static_cast<double>(s.received);
      sum += n;
      result.events_min = std::min(result.events_min, n);
      result.events_max = std::max(result.events_max, n);
      result.subscribers_dropped += s.server_dropped;
    }
    result.events_mean = sum / static_cast<double>(result.subscribers.size());
  }

  // Memory once every load client has gone (the control connection stays).
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  result.memory_after = daemon_memory(daemon.pid());
  daemon.signal(SIGTERM);
  daemon.wait(std::chrono::milliseconds(5000));
  result.ok = (settings.readers == 0 || result.requests > 0) && result.mover.moves_done > 0;
  if (!result.ok) result.failure = "no requests answered or no move completed; see " + dir + "/hexapodd.log";
  return result;
}

json to_json(const PhaseResult& r) {
  json subs = json::array();
  for (const auto& s : r.subscribers)
    subs.push_back({{"received", s.received}, {"max_gap_ms", s.max_gap_ms}, {"events_sent", s.server_sent},
                    {"events_dropped", s.server_dropped}, {"stats_ok", s.ok}});
  auto memory = [](const Memory& m) { return json{{"vm_rss_kb", m.rss_kb}, {"vm_hwm_kb", m.hwm_kb}}; };
  return {{"round", r.round},
          {"with_hog", r.with_hog},
          {"ok", r.ok},
          {"failure", r.failure},
          {"seconds", r.seconds},
          {"requests", r.requests},
          {"request_failures", r.request_failures},
          {"request_rate", r.request_rate},
          {"latency_us", {{"p50", r.latency_p50_us}, {"p99", r.latency_p99_us}, {"max", r.latency_max_us}}},
          {"events_per_subscriber", {{"mean", r.events_mean}, {"min", r.events_min}, {"max", r.events_max}}},
          {"subscribers_dropped", r.subscribers_dropped},
          {"subscribers", subs},
          {"hog",
           {{"subscribed", r.hog.subscribed}, {"receive_buffer", r.hog.receive_buffer}, {"events_sent", r.hog.server_sent},
            {"events_dropped", r.hog.server_dropped}, {"queued", r.hog.queued}, {"stats_ok", r.hog.stats_ok},
            {"kernel_send_queue_peak", r.hog.kernel_peak.daemon_send_queue},
            {"kernel_send_queue_end", r.hog.kernel_end.daemon_send_queue},
            {"kernel_receive_queue_end", r.hog.kernel_end.hog_receive_queue}}},
          {"mover", {{"moves_done", r.mover.moves_done}, {"moves_refused", r.mover.moves_refused},
                     {"mean_move_s", r.mover.mean_move_s}, {"last_error", r.mover.last_error}}},
          {"memory", {{"start", memory(r.memory_start)}, {"during_peak", memory(r.memory_during_peak)},
                      {"end", memory(r.memory_end)}, {"after_clients_left", memory(r.memory_after)}}},
          {"server_events_dropped", r.server_events_dropped},
          {"reading_twin_received", r.twin_received}};
}

double ratio(double with, double without) { return without == 0 ? 0 : with / without; }

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"load_bench: hexapodd under many readers, 1 kHz subscribers, moves, and a client that never reads"};
  LoadSettings settings;
  std::string json_file;
  std::string only;
  int rounds = 1;
  app.add_option("--seconds", settings.seconds, "length of each measured window (s)")->capture_default_str();
  app.add_option("--readers", settings.readers, "clients reading x, y, z as fast as they can")->capture_default_str();
  app.add_option("--subscribers", settings.subscribers, "clients subscribed to periodic events of z")->capture_default_str();
  app.add_option("--period", settings.period, "period of the periodic events (s)")->capture_default_str();
  app.add_option("--hog-rcvbuf", settings.hog_receive_buffer, "SO_RCVBUF asked for the client that never reads (bytes)")
      ->capture_default_str();
  app.add_option("--hog-attrs", settings.hog_attrs, "attributes of the never-reading client's subscription")
      ->delimiter(',')
      ->capture_default_str();
  app.add_flag("--reading-twin", settings.reading_twin,
                 "without the client that never reads, run in its place one with the same subscription that reads");
  app.add_option("--only", only, "run one phase only: 'without' or 'with' (the client that never reads)")
      ->check(CLI::IsMember({"without", "with"}));
  app.add_option("--rounds", rounds, "pairs of phases, every second one in the other order")->check(CLI::Range(1, 100))->capture_default_str();
  app.add_option("--json", json_file, "also write the results as JSON to this file ('-': standard output)");
  CLI11_PARSE(app, argc, argv);

  const std::string load_before = first_line_of("/proc/loadavg");
  // Each round runs both phases on fresh daemons; odd rounds run them in the other
  // order, so a change of the machine's load during the run does not favour one.
  std::vector<PhaseResult> phases;
  for (int round = 0; round < rounds; ++round) {
    std::vector<bool> order;
    if (only != "with") order.push_back(false);
    if (only != "without") order.push_back(true);
    if (round % 2 == 1) std::reverse(order.begin(), order.end());
    for (const bool with_hog : order) {
      phases.push_back(run_phase(settings, with_hog));
      phases.back().round = round + 1;
    }
  }
  const std::string load_after = first_line_of("/proc/loadavg");

  std::printf("## hexapodd under load: %d readers, %d subscribers at %.0f Hz, moves of z 0 <-> %.0f mm, %.0f s windows\n\n",
              settings.readers, settings.subscribers, 1 / settings.period, settings.move_z, settings.seconds);
  std::printf("load average before: %s; after: %s\n", load_before.c_str(), load_after.c_str());
  std::printf("events/subscriber: read by the client inside the window; %.0f ticks of the period fit in it\n\n",
              settings.seconds / settings.period);
  std::printf("| round | client that never reads | requests/s | latency p50 | p99 | max | events/subscriber (mean, min, max) | "
              "subscribers' drops | hog: dropped, queued at end | moves | VmRSS start, peak, end, after (kB) | VmHWM end (kB) |\n"
              "|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (const auto& r : phases) {
    if (!r.ok) std::printf("(round %d, phase %s: %s)\n", r.round, r.with_hog ? "with" : "without", r.failure.c_str());
    std::string hog = "-";
    if (r.with_hog) hog = r.hog.stats_ok ? std::to_string(r.hog.server_dropped) + ", " + std::to_string(r.hog.queued) : "stats not read";
    std::printf("| %d | %s | %.0f | %.0f us | %.0f us | %.0f us | %.0f, %.0f, %.0f | %llu | %s | %d | %ld, %ld, %ld, %ld | %ld |\n",
                r.round, r.with_hog ? "with" : "without", r.request_rate, r.latency_p50_us, r.latency_p99_us,
                r.latency_max_us, r.events_mean, r.events_min, r.events_max,
                static_cast<unsigned long long>(r.subscribers_dropped), hog.c_str(), r.mover.moves_done,
                r.memory_start.rss_kb, r.memory_during_peak.rss_kb, r.memory_end.rss_kb, r.memory_after.rss_kb,
                r.memory_end.hwm_kb);
  }
  json out = {{"settings",
               {{"seconds", settings.seconds}, {"readers", settings.readers}, {"subscribers", settings.subscribers},
                {"period", settings.period}, {"hog_rcvbuf", settings.hog_receive_buffer}, {"hog_attrs", settings.hog_attrs},
                {"move_z", settings.move_z}, {"rounds", rounds},
                {"reading_twin", settings.reading_twin}}},
              {"load_before", load_before},
              {"load_after", load_after},
              {"phases", json::array()},
              {"ratios", json::array()}};
  for (const auto& r : phases) out["phases"].push_back(to_json(r));
  if (only.empty()) {
    std::printf("\nwith / without the client that never reads:\n\n"
                "| round | latency p50 | latency p99 | request rate | events/subscriber (mean) | (min) | VmRSS growth with, without |\n"
                "|---|---|---|---|---|---|---|\n");
    std::vector<double> p50s, p99s;
    for (int round = 1; round <= rounds; ++round) {
      const PhaseResult* without = nullptr;
      const PhaseResult* with = nullptr;
      for (const auto& r : phases)
        if (r.round == round) (r.with_hog ? with : without) = &r;
      if (!with || !without) continue;
      const long growth_without = without->memory_end.rss_kb - without->memory_start.rss_kb;
      const long growth_with = with->memory_end.rss_kb - with->memory_start.rss_kb;
      const json paired = {{"round", round},
                           {"latency_p50", ratio(with->latency_p50_us, without->latency_p50_us)},
                           {"latency_p99", ratio(with->latency_p99_us, without->latency_p99_us)},
                           {"request_rate", ratio(with->request_rate, without->request_rate)},
                           {"events_per_subscriber", ratio(with->events_mean, without->events_mean)},
                           {"events_per_subscriber_min", ratio(with->events_min, without->events_min)},
                           {"rss_growth_kb_with", growth_with},
                           {"rss_growth_kb_without", growth_without}};
      out["ratios"].push_back(paired);
      p50s.push_back(paired["latency_p50"].get<double>());
      p99s.push_back(paired["latency_p99"].get<double>());
      std::printf("| %d | %.2f | %.2f | %.2f | %.3f | %.3f | %+ld kB, %+ld kB |\n", round, paired["latency_p50"].get<double>(),
                  paired["latency_p99"].get<double>(), paired["request_rate"].get<double>(),
                  paired["events_per_subscriber"].get<double>(), paired["events_per_subscriber_min"].get<double>(),
                  growth_with, growth_without);
    }
    if (p50s.size() > 1) {
      std::sort(p50s.begin(), p50s.end());
      std::sort(p99s.begin(), p99s.end());
      const auto median = [](const std::vector<double>& sorted) {
        const std::size_t n = sorted.size();
        return n % 2 ? sorted[n / 2] : (sorted[n / 2 - 1] + sorted[n / 2]) / 2;
      };
      std::printf("\nmedian over %zu rounds: latency p50 ratio %.2f, p99 ratio %.2f\n", p50s.size(), median(p50s),
                  median(p99s));
    }
  }
  for (const auto& r : phases) {
    if (!r.with_hog) continue;
    std::string attrs;
    for (const auto& a : settings.hog_attrs) attrs += (attrs.empty() ? "" : ",") + a;
    std::printf("\nclient that never reads (round %d; %s): SO_RCVBUF %d bytes, %s; its session sent %llu events (into the kernel's "
                "buffers), dropped %llu, %llu lines queued in the daemon when the window closed; kernel: the daemon's "
                "send queue to it %ld bytes at the end (peak %ld), its own receive queue %ld bytes\n",
                r.round, attrs.c_str(), r.hog.receive_buffer, r.hog.subscribed ? "subscribed" : "NOT subscribed",
                static_cast<unsigned long long>(r.hog.server_sent), static_cast<unsigned long long>(r.hog.server_dropped),
                static_cast<unsigned long long>(r.hog.queued), r.hog.kernel_end.daemon_send_queue,
                r.hog.kernel_peak.daemon_send_queue, r.hog.kernel_end.hog_receive_queue);
  }
  for (const auto& r : phases)
    std::printf("mover (round %d, %s): %d moves of %.0f mm done, %.2f s each on average, %d refused%s%s\n",
                r.round, r.with_hog ? "with" : "without", r.mover.moves_done, settings.move_z, r.mover.mean_move_s,
                r.mover.moves_refused, r.mover.last_error.empty() ? "" : "; last error: ", r.mover.last_error.c_str());
  if (!json_file.empty()) {
    if (json_file == "-") {
      std::printf("%s\n", out.dump(2).c_str());
    } else {
      std::ofstream(json_file) << out.dump(2) << "\n";
    }
  }
  bool all_ok = true;
  for (const auto& r : phases) all_ok = all_ok && r.ok;
  return all_ok ? 0 : 1;
}
