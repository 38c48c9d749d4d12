// The request path against Redis (a bench program, not a test): hexapodd on its
// simulator and Debian's redis-server, both started here as child processes on
// ephemeral ports of 127.0.0.1, are driven by the same client in the same run:
//  - JSON `read z` ({"op":"read","attrs":["z"]}) against Redis `GET z`, the key
//    holding a value as long as hexapodd's reply, so both send the same bytes;
//  - JSON `ping` against Redis `PING`.
// The client is one thread over epoll: each connection sends a request, waits for the
// whole reply, sends the next (closed loop, one request in flight per connection),
// --clients connections flat out, then one connection for the latency alone. Each
// side's CPU per request is its process's user + system time (/proc/PID/stat, all
// threads) over the window divided by the replies in it; its idle CPU (a second
// without clients) is reported beside it.
//
//   request_path_bench [--seconds 5] [--clients 64] [--rounds 1] [--ops read,ping]
//                      [--redis-server PATH] [--perf-record FILE] [--json FILE]
#include <CLI/CLI.hpp>
#include <algorithm>
#include <arpa/inet.h>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <sys/epoll.h>
#include <sys/socket.h>
#include <thread>
#include <unistd.h>
#include <vector>

#include "bench_support.hpp"

using namespace hexapod::test;
using namespace hexapod::bench;
using json = nlohmann::json;
using Clock = std::chrono::steady_clock;

namespace {

enum class Wire { JsonLines, Resp };

// One side of a comparison: a server, and the request the client sends it.
struct Target {
  std::string server;   // "hexapodd" or "redis"
  std::string op;       // "read z", "GET z", "ping", "PING"
  int port = 0;
  int pid = 0;
  Wire wire = Wire::JsonLines;
  std::string request;  // bytes of one request, its terminator included
};

struct LoadResult {
  int clients = 0;
  std::uint64_t replies = 0;     // inside the window
  std::uint64_t failures = 0;    // replies that were not a success, or connections lost
  double seconds = 0;            // s, the window
  double cpu_seconds = 0;        // s, the server's CPU time inside the window
  double idle_cpu_per_s = 0;     // s/s, the server's CPU time without clients
  double p50_us = 0, p99_us = 0; // latency, request sent to reply whole
  double rate() const { return seconds > 0 ? static_cast<double>(replies) / seconds : 0; }
  double cpu_us_per_request() const { return replies ? 1e6 * cpu_seconds / static_cast<double>(replies) : 0; }
  // Less what the server spends without clients (hexapodd's simulator and estimator).
  double net_cpu_us_per_request() const {
    return replies ? 1e6 * (cpu_seconds - idle_cpu_per_s * seconds) / static_cast<double>(replies) : 0;
  }
};

// The length of the first whole reply in `in`, 0 while it is not whole yet.
std::size_t reply_length(Wire wire, std::string_view in) {
  if (wire == Wire::JsonLines) {
    const auto newline = in.find('\n');
    return newline == std::string_view::npos ? 0 : newline + 1;
  }
  const auto header_end = in.find("\r\n");
  if (header_end == std::string_view::npos) return 0;
  if (in[0] != '$') return header_end + 2;  // +PONG, -ERR, :1
  const long length = std::strtol(std::string(in.substr(1, header_end - 1)).c_str(), nullptr, 10);
  if (length < 0) return header_end + 2;  // $-1: no such key
  const std::size_t whole = header_end + 2 + static_cast<std::size_t>(length) + 2;
  return in.size() >= whole ? whole : 0;
}

bool reply_ok(Wire wire, std::string_view reply) {
  if (wire == Wire::JsonLines) return reply.find("\"ok\":true") != std::string_view::npos;
  return (reply[0] == '$' && reply.substr(0, 3) != "$-1") || reply[0] == '+';
}

int connect_to(int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (fd < 0 || ::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    if (fd >= 0) ::close(fd);
    return -1;
  }
  int one = 1;
  ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  return fd;
}

bool send_all(int fd, const std::string& bytes) {
  for (std::size_t sent = 0; sent < bytes.size();) {
    const ssize_t n = ::send(fd, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL);
    if (n <= 0) return false;
    sent += static_cast<std::size_t>(n);
  }
  return true;
}

struct Connection {
  int fd = -1;
  std::string in;
  Clock::time_point sent;
};

// The epoll client's state over one run: the window it counts in and what it counted.
struct Window {
  Clock::time_point opens, closes;
  bool open = false;
  std::vector<double> latencies_us;
  LoadResult result;
};

// Takes every whole reply of `c` out of its buffer, counts it, sends the next request.
bool serve_replies(const Target& target, Connection& c, Window& w) {
  for (std::size_t length; (length = reply_length(target.wire, c.in)) > 0;) {
    const auto now = Clock::now();
    const bool ok = reply_ok(target.wire, std::string_view(c.in).substr(0, length));
    c.in.erase(0, length);
    if (w.open && c.sent >= w.opens) {
      if (ok) {
        ++w.result.replies;
        w.latencies_us.push_back(std::chrono::duration<double, std::micro>(now - c.sent).count());
      } else {
        ++w.result.failures;
      }
    }
    c.sent = Clock::now();
    if (!send_all(c.fd, target.request)) return false;
  }
  return true;
}

LoadResult run_load(const Target& target, int clients, double warmup, double seconds) {
  Window w;
  w.result.clients = clients;
  const int epoll = ::epoll_create1(EPOLL_CLOEXEC);
  std::vector<Connection> connections(static_cast<std::size_t>(clients));
  for (std::size_t k = 0; k < connections.size(); ++k) {
    Connection& c = connections[k];
    c.fd = connect_to(target.port);
    if (c.fd < 0) {
      ++w.result.failures;
      continue;
    }
    epoll_event event{};
    event.events = EPOLLIN;
    event.data.u64 = k;
    ::epoll_ctl(epoll, EPOLL_CTL_ADD, c.fd, &event);
  }
  const auto start = Clock::now();
  w.opens = start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(warmup));
  w.closes = w.opens + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  for (Connection& c : connections) {
    c.sent = Clock::now();
    if (c.fd >= 0 && !send_all(c.fd, target.request)) ++w.result.failures;
  }
  double cpu_at_open = 0;
  std::vector<epoll_event> events(256);
  char chunk[65536];
  for (;;) {
    const auto now = Clock::now();
    if (!w.open && now >= w.opens) {
      w.open = true;
      w.opens = now;
      cpu_at_open = process_cpu_seconds(target.pid);
    }
    if (now >= w.closes) {
      w.result.cpu_seconds = process_cpu_seconds(target.pid) - cpu_at_open;
      w.result.seconds = std::chrono::duration<double>(now - w.opens).count();
      break;
    }
    const int ready = ::epoll_wait(epoll, events.data(), static_cast<int>(events.size()), 100);
    for (int e = 0; e < ready; ++e) {
      Connection& c = connections[events[static_cast<std::size_t>(e)].data.u64];
      const ssize_t n = ::recv(c.fd, chunk, sizeof chunk, MSG_DONTWAIT);
      if (n > 0) c.in.append(chunk, static_cast<std::size_t>(n));
      const bool lost = n == 0 || (n < 0 && errno != EAGAIN && errno != EINTR);
      if (lost || !serve_replies(target, c, w)) {
        ++w.result.failures;
        ::epoll_ctl(epoll, EPOLL_CTL_DEL, c.fd, nullptr);
      }
    }
  }
  for (Connection& c : connections)
    if (c.fd >= 0) ::close(c.fd);
  ::close(epoll);
  std::sort(w.latencies_us.begin(), w.latencies_us.end());
  w.result.p50_us = percentile_of(w.latencies_us, 0.5);
  w.result.p99_us = percentile_of(w.latencies_us, 0.99);
  return w.result;
}

double idle_cpu_per_s(int pid, double seconds) {
  const double before = process_cpu_seconds(pid);
  std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
  return (process_cpu_seconds(pid) - before) / seconds;
}

// A port of 127.0.0.1 free a moment ago, for a server that cannot be told to pick one.
int free_port() {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t size = sizeof addr;
  int port = 0;
  if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0 &&
      ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &size) == 0)
    port = ntohs(addr.sin_port);
  ::close(fd);
  return port;
}

std::string find_in_path(const std::string& program) {
  if (program.find('/') != std::string::npos) return program;
  const char* path = std::getenv("PATH");
  std::string_view dirs = path ? path : "/usr/bin:/bin";
  while (!dirs.empty()) {
    const auto colon = dirs.find(':');
    const std::filesystem::path candidate = std::filesystem::path(std::string(dirs.substr(0, colon))) / program;
    if (::access(candidate.c_str(), X_OK) == 0) return candidate.string();
    dirs = colon == std::string_view::npos ? std::string_view() : dirs.substr(colon + 1);
  }
  return "";
}

// The two servers of the run, started and ready; failure says why not.
struct Servers {
  std::unique_ptr<ChildProcess> hexapodd, redis;
  int hexapodd_port = 0, redis_port = 0;
  std::string read_reply;  // hexapodd's reply to `read z`, Redis' value of z
  std::string failure;
};

bool start_hexapodd_side(Servers& s, const std::string& dir) {
  s.hexapodd = start_hexapodd(dir, 256);
  const auto port = listening_port(*s.hexapodd, std::chrono::milliseconds(15000));
  if (!port) {
    s.failure = "hexapodd did not start; see " + dir + "/hexapodd.log";
    return false;
  }
  s.hexapodd_port = *port;
  LineClient control;
  if (!control.connect(*port)) {
    s.failure = "cannot connect to hexapodd";
    return false;
  }
  // The reading of a started simulator is VALID once its first pose estimate is in.
  const auto deadline = Clock::now() + std::chrono::seconds(15);
  while (Clock::now() < deadline) {
    const auto reply = control.request(R"({"id":1,"op":"read","attrs":["z"]})");
    if (reply && reply->find("\"quality\":\"VALID\"") != std::string::npos) {
      s.read_reply = *reply;
      return true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  s.failure = "hexapodd's z never became VALID";
  return false;
}

bool start_redis_side(Servers& s, const std::string& program, const std::string& dir) {
  for (int attempt = 0; attempt < 3 && s.redis_port == 0; ++attempt) {
    const int port = free_port();
    s.redis = std::make_unique<ChildProcess>(
        program, std::vector<std::string>{"--port", std::to_string(port), "--bind", "127.0.0.1", "--save", "",
                                          "--appendonly", "no", "--daemonize", "no", "--dir", dir, "--logfile", ""},
        dir + "/redis.log");
    if (s.redis->wait_for("Ready to accept connections", std::chrono::milliseconds(5000))) s.redis_port = port;
  }
  if (s.redis_port == 0) {
    s.failure = "redis-server (" + program + ") did not start; see " + dir + "/redis.log";
    return false;
  }
  LineClient control;
  const std::string& value = s.read_reply;
  if (!control.connect(s.redis_port) ||
      !control.send_raw("*3\r\n$3\r\nSET\r\n$1\r\nz\r\n$" + std::to_string(value.size()) + "\r\n" + value + "\r\n")) {
    s.failure = "cannot talk to redis-server";
    return false;
  }
  const auto ok = control.read_line(std::chrono::milliseconds(5000));
  if (!ok || ok->rfind("+OK", 0) != 0) {
    s.failure = "redis-server did not take SET z";
    return false;
  }
  return true;
}

struct Pair {
  Target hexapodd, redis;
};

std::vector<Pair> pairs_of(const Servers& s, const std::vector<std::string>& ops) {
  std::vector<Pair> pairs;
  const int hp = s.hexapodd_port, hpid = s.hexapodd->pid(), rp = s.redis_port, rpid = s.redis->pid();
  for (const auto& op : ops) {
    if (op == "read")
      pairs.push_back({{"hexapodd", "read z", hp, hpid, Wire::JsonLines, "{\"id\":1,\"op\":\"read\",\"attrs\":[\"z\"]}\n"},
                       {"redis", "GET z", rp, rpid, Wire::Resp, "*2\r\n$3\r\nGET\r\n$1\r\nz\r\n"}});
    if (op == "ping")
      pairs.push_back({{"hexapodd", "ping", hp, hpid, Wire::JsonLines, "{\"id\":1,\"op\":\"ping\"}\n"},
                       {"redis", "PING", rp, rpid, Wire::Resp, "*1\r\n$4\r\nPING\r\n"}});
  }
  return pairs;
}

struct Settings {
  double seconds = 5;       // s, each window
  double warmup = 1;        // s, clients running before the window opens
  double idle_seconds = 1;  // s, the idle CPU sample before each side
  int clients = 64;
  int rounds = 1;
  std::vector<std::string> ops = {"read", "ping"};
  std::string redis_server = "redis-server";
  std::string perf_record;  // perf.data of hexapodd during its first read window with --clients
};

struct Measured {
  int round = 0;
  Target target;
  LoadResult many, one;
};

// `perf record` of hexapodd for `seconds`, while the caller's load runs; call graphs
// from DWARF, as the release build keeps no frame pointers.
std::unique_ptr<ChildProcess> start_perf(const Settings& settings, int pid, double seconds) {
  const std::string perf = find_in_path("perf");
  if (perf.empty()) return nullptr;
  return std::make_unique<ChildProcess>(
      perf, std::vector<std::string>{"record", "--call-graph", "dwarf,16384", "-q", "-p", std::to_string(pid), "-o", settings.perf_record, "--",
                                     "sleep", std::to_string(seconds)});
}

Measured measure(const Settings& settings, const Target& target, int round, bool profile) {
  Measured m{round, target, {}, {}};
  const double idle = idle_cpu_per_s(target.pid, settings.idle_seconds);
  auto perf = profile ? start_perf(settings, target.pid, settings.warmup + settings.seconds) : nullptr;
  m.many = run_load(target, settings.clients, settings.warmup, settings.seconds);
  if (perf) perf->wait(std::chrono::milliseconds(30000));
  m.one = run_load(target, 1, settings.warmup, settings.seconds);
  m.many.idle_cpu_per_s = m.one.idle_cpu_per_s = idle;
  return m;
}

json to_json(const LoadResult& r) {
  return {{"clients", r.clients}, {"replies", r.replies}, {"failures", r.failures}, {"seconds", r.seconds},
          {"requests_per_s", r.rate()}, {"latency_us", {{"p50", r.p50_us}, {"p99", r.p99_us}}},
          {"cpu_s", r.cpu_seconds}, {"cpu_us_per_request", r.cpu_us_per_request()},
          {"net_cpu_us_per_request", r.net_cpu_us_per_request()}, {"idle_cpu_per_s", r.idle_cpu_per_s}};
}

void print_results(const Settings& settings, const std::vector<Measured>& all) {
  std::printf("| round | server | op | clients | requests/s | latency p50 | p99 | server CPU/request | less idle | failures |\n"
              "|---|---|---|---|---|---|---|---|---|---|\n");
  for (const auto& m : all)
    for (const LoadResult* r : {&m.many, &m.one})
      std::printf("| %d | %s | %s | %d | %.0f | %.1f us | %.1f us | %.2f us | %.2f us | %llu |\n", m.round,
                  m.target.server.c_str(), m.target.op.c_str(), r->clients, r->rate(), r->p50_us, r->p99_us,
                  r->cpu_us_per_request(), r->net_cpu_us_per_request(), static_cast<unsigned long long>(r->failures));
  std::printf("\nhexapodd / redis, each round (req/s with %d clients; CPU per request with %d; p50 with 1):\n\n"
              "| round | ops | requests/s | CPU/request | latency p50, 1 client |\n|---|---|---|---|---|\n",
              settings.clients, settings.clients);
  for (std::size_t a = 0; a < all.size(); ++a)
    for (std::size_t b = 0; b < all.size(); ++b) {
      const Measured& h = all[a];
      const Measured& r = all[b];
      if (h.round != r.round || h.target.server != "hexapodd" || r.target.server != "redis") continue;
      if ((h.target.op == "ping") != (r.target.op == "PING")) continue;
      const auto q = [](double x, double y) { return y > 0 ? x / y : 0; };
      std::printf("| %d | %s / %s | %.2f | %.2f | %.2f |\n", h.round, h.target.op.c_str(), r.target.op.c_str(),
                  q(h.many.rate(), r.many.rate()), q(h.many.cpu_us_per_request(), r.many.cpu_us_per_request()),
                  q(h.one.p50_us, r.one.p50_us));
    }
  std::printf("\nidle CPU without clients (s per s): ");
  for (const auto& m : all) std::printf("%s %.3f; ", m.target.server.c_str(), m.many.idle_cpu_per_s);
  std::printf("\n");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"request_path_bench: hexapodd's JSON read and ping against Redis GET and PING, same client, same run"};
  Settings settings;
  std::string json_file;
  app.add_option("--seconds", settings.seconds, "length of each measured window (s)")->capture_default_str();
  app.add_option("--warmup", settings.warmup, "clients running before each window opens (s)")->capture_default_str();
  app.add_option("--clients", settings.clients, "connections flat out in the throughput run")->capture_default_str();
  app.add_option("--rounds", settings.rounds, "repetitions, every second one with Redis first")->check(CLI::Range(1, 100));
  app.add_option("--ops", settings.ops, "which comparisons: read (read z / GET z), ping (ping / PING)")
      ->delimiter(',')
      ->check(CLI::IsMember({"read", "ping"}));
  app.add_option("--redis-server", settings.redis_server, "the redis-server program")->capture_default_str();
  app.add_option("--perf-record", settings.perf_record,
                 "write `perf record --call-graph dwarf` of hexapodd during its first read window to this file");
  app.add_option("--json", json_file, "also write the results as JSON to this file ('-': standard output)");
  CLI11_PARSE(app, argc, argv);

  const std::string dir = scratch_dir("request_path_bench");
  const std::string redis = find_in_path(settings.redis_server);
  if (redis.empty()) {
    std::fprintf(stderr, "no %s: install Debian's redis-server (apt-get install redis-server)\n",
                 settings.redis_server.c_str());
    return 1;
  }
  Servers servers;
  if (!start_hexapodd_side(servers, dir) || !start_redis_side(servers, redis, dir)) {
    std::fprintf(stderr, "%s\n", servers.failure.c_str());
    return 1;
  }
  std::printf("## The request path: hexapodd against Redis, %d clients flat out and 1 client, %.0f s windows\n\n",
              settings.clients, settings.seconds);
  std::printf("hexapodd pid %d on port %d; redis-server pid %d on port %d; %u CPUs\n", servers.hexapodd->pid(),
              servers.hexapodd_port, servers.redis->pid(), servers.redis_port, std::thread::hardware_concurrency());
  const std::string load_before = first_line_of("/proc/loadavg");
  std::printf("load average before: %s\n", load_before.c_str());
  std::fflush(stdout);
  std::vector<Measured> all;
  bool profiled = settings.perf_record.empty();
  for (int round = 1; round <= settings.rounds; ++round)
    for (const Pair& pair : pairs_of(servers, settings.ops)) {
      std::vector<const Target*> order = {&pair.hexapodd, &pair.redis};
      if (round % 2 == 0) std::reverse(order.begin(), order.end());
      for (const Target* target : order) {
        const bool profile = !profiled && target->server == "hexapodd" && target->op == "read z";
        profiled = profiled || profile;
        all.push_back(measure(settings, *target, round, profile));
      }
    }
  const std::string load_after = first_line_of("/proc/loadavg");
  std::printf("load average after: %s\n\n", load_after.c_str());
  print_results(settings, all);
  json out = {{"settings", {{"seconds", settings.seconds}, {"clients", settings.clients}, {"rounds", settings.rounds}}},
              {"load_before", load_before}, {"load_after", load_after}, {"runs", json::array()}};
  for (const auto& m : all)
    out["runs"].push_back({{"round", m.round}, {"server", m.target.server}, {"op", m.target.op},
                           {"many", to_json(m.many)}, {"one", to_json(m.one)}});
  if (json_file == "-") std::printf("%s\n", out.dump(2).c_str());
  else if (!json_file.empty()) std::ofstream(json_file) << out.dump(2) << "\n";
  servers.hexapodd->signal(SIGTERM);
  servers.redis->signal(SIGTERM);
  servers.hexapodd->wait(std::chrono::milliseconds(5000));
  servers.redis->wait(std::chrono::milliseconds(5000));
  bool ok = true;
  for (const auto& m : all) ok = ok && m.many.replies > 0 && m.one.replies > 0;
  return ok ? 0 : 1;
}
