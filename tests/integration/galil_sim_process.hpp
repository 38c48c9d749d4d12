#pragma once
// galil-sim as a process on an ephemeral port, with its control port (docs/galil.md,
// "galil-sim's control port"): the plant's truth, injected faults, a dropped link. By
// default homed and in real time, so that a move lasts seconds.
#include <gtest/gtest.h>

#include <sys/socket.h>

#include <array>
#include <optional>
#include <sstream>
#include <thread>

#include "daemon_fixture.hpp"

namespace hexapod::test {

// The plant's true pose (mm, deg, about the configured pivot) and leg length changes
// (mm), from the control port's `truth`, and when it was read.
struct GalilTruth {
  std::array<double, 6> pose{};
  std::array<double, 6> legs{};
  std::chrono::steady_clock::time_point at;
};

struct GalilSimProcess {
  std::unique_ptr<ChildProcess> process;
  std::string log;
  int port = 0;
  int control_port = 0;

  // `extra` follows --port 0 --control-port 0 --config config/m3.json.
  explicit GalilSimProcess(std::string log_path,
                           const std::vector<std::string>& extra = {"--start-homed", "--time-scale", "1"})
      : log(std::move(log_path)) {
    std::vector<std::string> args = {"--port", "0", "--control-port", "0", "--config", source_path("config/m3.json")};
    args.insert(args.end(), extra.begin(), extra.end());
    process = std::make_unique<ChildProcess>(std::string(HEXAPOD_BINARY_DIR) + "/sim/galil-sim", args, log);
    port = listening_port(*process, std::chrono::milliseconds(10000)).value_or(0);
    const auto control = process->wait_for("control ", std::chrono::milliseconds(5000));
    if (control) control_port = std::stoi(control->substr(control->rfind(':') + 1));
    EXPECT_GT(control_port, 0) << "galil-sim did not print its control port; see " << log;
  }

  // A control-port command's reply line ("" when there is none).
  std::string control(const std::string& line) const {
    LineClient c;
    if (!c.connect(control_port)) return "";
    return c.request(line).value_or("");
  }

  std::optional<GalilTruth> truth() const {
    std::istringstream in(control("truth"));
    std::string ok, pose_word, legs_word;
    GalilTruth t;
    in >> ok >> pose_word;
    for (double& v : t.pose) in >> v;
    in >> legs_word;
    for (double& v : t.legs) in >> v;
    if (!in || ok != "ok") return std::nullopt;
    t.at = std::chrono::steady_clock::now();
    return t;
  }
};

// A raw DMC command on a connection of its own (an engineer's terminal on the
// controller): the reply up to its ':' or '?', "" when none came within a second.
inline std::string raw_galil(int port, const std::string& command) {
  LineClient c;
  if (!c.connect(port)) return "";
  c.send_raw(command + "\r");
  std::string out;
  char buf[256];
  for (int i = 0; i < 100 && out.find(':') == std::string::npos && out.find('?') == std::string::npos; ++i) {
    const ssize_t n = ::recv(c.fd(), buf, sizeof buf, MSG_DONTWAIT);
    if (n > 0)
      out.append(buf, static_cast<std::size_t>(n));
    else
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return out;
}

}  // namespace hexapod::test
