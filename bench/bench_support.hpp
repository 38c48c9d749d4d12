#pragma once
// What the daemon benchmarks share: the machine's load average, percentiles, a
// process's CPU time and memory from /proc, and hexapodd started on its simulator
// with room for many clients from one address.
#include <cstddef>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <unistd.h>
#include <vector>

#include "../tests/integration/process.hpp"

namespace hexapod::bench {

inline std::string first_line_of(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  return line;
}

// The p-quantile (0..1) of values sorted ascending; 0 for none.
inline double percentile_of(const std::vector<double>& sorted, double p) {
  if (sorted.empty()) return 0;
  return sorted[static_cast<std::size_t>(p * static_cast<double>(sorted.size() - 1))];
}

// User plus system CPU time of a process, all its threads, since it started (s):
// fields 14 and 15 of /proc/PID/stat, in clock ticks. Negative when unreadable.
inline double process_cpu_seconds(int pid) {
  std::string stat = first_line_of("/proc/" + std::to_string(pid) + "/stat");
  // The command name (field 2) is in parentheses and may hold spaces: count after it.
  const auto close = stat.rfind(')');
  if (close == std::string::npos) return -1;
  std::istringstream fields(stat.substr(close + 2));
  std::string field;
  unsigned long long utime = 0, stime = 0;
  for (int k = 3; k <= 15 && fields >> field; ++k) {
    if (k == 14) utime = std::stoull(field);
    if (k == 15) stime = std::stoull(field);
  }
  return static_cast<double>(utime + stime) / static_cast<double>(::sysconf(_SC_CLK_TCK));
}

// hexapodd as `make run` starts it (the built-in simulator, config/m3.json), on an
// ephemeral port of 127.0.0.1, its files in `dir`, allowing `max_per_address`
// connections from one address (every bench client comes from 127.0.0.1).
inline std::unique_ptr<test::ChildProcess> start_hexapodd(const std::string& dir, int max_per_address) {
  nlohmann::json config = nlohmann::json::parse(std::ifstream(HEXAPOD_SOURCE_DIR "/config/hexapodd.json"));
  config["devices"][0]["hexapod"] = HEXAPOD_SOURCE_DIR "/config/m3.json";
  config["server"]["max_sessions_per_address"] = max_per_address;
  const std::string config_file = dir + "/hexapodd.json";
  std::ofstream(config_file) << config.dump(2) << "\n";
  return std::make_unique<test::ChildProcess>(
      HEXAPOD_BINARY_DIR "/server/hexapodd",
      std::vector<std::string>{"--config", config_file, "--port", "0", "--state-dir", dir, "--log-level", "warn"},
      dir + "/hexapodd.log");
}

}  // namespace hexapod::bench
