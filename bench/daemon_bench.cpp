// hexapodd end to end (a bench program, not a test): starts the daemon on the
// simulator, then measures
//  - the state-estimate rate the forward-kinematics worker achieves,
//  - event latency: encoder sample (the event's own timestamp) to the client,
//  - request latency (median, 99th percentile) with N clients reading at once.
//
//   daemon_bench [--clients 1,8,32] [--seconds 3] [--drive galil:HOST:PORT]
#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <thread>

#include "../tests/integration/process.hpp"
#include "hexapod/devices/device.hpp"

using namespace hexapod::test;
using json = nlohmann::json;
using Clock = std::chrono::steady_clock;

namespace {

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(p * static_cast<double>(v.size() - 1))];
}

json ask(LineClient& c, const json& request) {
  auto line = c.request(request.dump());
  return line ? json::parse(*line, nullptr, false) : json();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"daemon_bench: estimate rate, event latency and request latency of hexapodd"};
  std::vector<int> client_counts = {1, 8, 32};
  double seconds = 3;
  std::string drive;
  app.add_option("--clients", client_counts, "numbers of concurrent readers to measure")->delimiter(',');
  app.add_option("--seconds", seconds, "duration of each measurement");
  app.add_option("--drive", drive, "pass --drive to hexapodd (default: its simulator)");
  CLI11_PARSE(app, argc, argv);

  const std::string dir = scratch_dir("daemon_bench");
  std::vector<std::string> args = {"--config", HEXAPOD_SOURCE_DIR "/config/hexapodd.json", "--port", "0",
                                   "--state-dir", dir, "--log-level", "warn"};
  if (!drive.empty()) args.insert(args.end(), {"--drive", drive});
  ChildProcess daemon(HEXAPOD_BINARY_DIR "/server/hexapodd", args, dir + "/hexapodd.log");
  auto port = listening_port(daemon, std::chrono::milliseconds(15000));
  if (!port) {
    std::fprintf(stderr, "hexapodd did not start; see %s/hexapodd.log\n", dir.c_str());
    return 1;
  }
  LineClient control;
  control.connect(*port);
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // let the rate settle
  json diag = ask(control, {{"op", "read"}, {"attrs", {"diagnostics"}}});
  const json est = diag["values"]["diagnostics"]["value"]["estimator"];
  std::printf("## hexapodd end to end\n\n");
  std::printf("state estimates: %.0f Hz achieved (configured 1000 Hz), forward kinematics %.2f us mean, %.1f us max, "
              "%llu solves, %llu failures\n\n",
              est["rate_hz"].get<double>(), est["mean_solve_us"].get<double>(), est["max_solve_us"].get<double>(),
              static_cast<unsigned long long>(est["solves"].get<std::uint64_t>()),
              static_cast<unsigned long long>(est["failures"].get<std::uint64_t>()));

  // Event latency during a move: every change of z (abs_change 0) while it runs.
  {
    LineClient watcher;
    watcher.connect(*port);
    ask(watcher, {{"op", "subscribe"}, {"attr", "z"}, {"event", "change"}, {"abs_change", 0.0}});
    ask(control, {{"op", "write"}, {"attr", "z"}, {"value", 1.0}});
    std::vector<double> latency;
    const auto deadline = Clock::now() + std::chrono::seconds(4);
    while (Clock::now() < deadline) {
      auto line = watcher.read_line(std::chrono::milliseconds(500));
      if (!line) break;
      const double received = hexapod::dev::wall_clock_now();
      json e = json::parse(*line, nullptr, false);
      if (e.is_discarded() || !e.contains("event")) continue;
      latency.push_back((received - e["time"].get<double>()) * 1e6);
    }
    std::printf("change events during a 1 mm move: %zu received, latency encoder sample -> client: median %.0f us, "
                "99th percentile %.0f us, max %.0f us\n\n",
                latency.size(), percentile(latency, 0.5), percentile(latency, 0.99),
                latency.empty() ? 0 : *std::max_element(latency.begin(), latency.end()));
    ask(control, {{"op", "write"}, {"attr", "z"}, {"value", 0.0}});
  }

  std::printf("| concurrent readers | requests/s (all) | latency median | 99th percentile |\n|---|---|---|---|\n");
  for (int n : client_counts) {
    std::vector<std::vector<double>> per(static_cast<std::size_t>(n));
    std::atomic<bool> go{true};
    std::vector<std::thread> threads;
    for (int k = 0; k < n; ++k) {
      threads.emplace_back([&, k] {
        LineClient c;
        if (!c.connect(*port)) return;
        const std::string request = json{{"id", k}, {"op", "read"}, {"attrs", {"x", "y", "z"}}}.dump();
        while (go.load()) {
          const auto t0 = Clock::now();
          if (!c.request(request)) return;
          per[static_cast<std::size_t>(k)].push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
        }
      });
    }
    std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
    go = false;
    for (auto& t : threads) t.join();
    std::vector<double> all;
    for (auto& v : per) all.insert(all.end(), v.begin(), v.end());
    std::printf("| %d | %.0f | %.0f us | %.0f us |\n", n, static_cast<double>(all.size()) / seconds, percentile(all, 0.5),
                percentile(all, 0.99));
  }
  daemon.signal(SIGTERM);
  daemon.wait(std::chrono::milliseconds(5000));
  return 0;
}
