#pragma once
// hexapodd started as a process on an ephemeral port, on the built-in simulator.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <algorithm>
#include <filesystem>
#include <thread>

#include "process.hpp"

namespace hexapod::test {

using nlohmann::json;

inline std::string hexapodd_path() { return std::string(HEXAPOD_BINARY_DIR) + "/server/hexapodd"; }
inline std::string source_path(const std::string& relative) { return std::string(HEXAPOD_SOURCE_DIR) + "/" + relative; }

struct Daemon {
  std::unique_ptr<ChildProcess> process;
  int port = 0;
  std::string dir;

  // Extra arguments follow the defaults (config/hexapodd.json, simulator x`time_scale`).
  explicit Daemon(const std::string& name, std::vector<std::string> extra = {}, double time_scale = 20.0,
                  bool fresh = true) {
    dir = fresh ? scratch_dir(name) : std::string(HEXAPOD_BINARY_DIR) + "/test-scratch/" + name;
    std::filesystem::create_directories(dir);
    std::vector<std::string> args = {"--port", "0", "--state-dir", dir, "--time-scale", std::to_string(time_scale)};
    if (std::find(extra.begin(), extra.end(), "--config") == extra.end())
      args.insert(args.end(), {"--config", source_path("config/hexapodd.json")});
    args.insert(args.end(), extra.begin(), extra.end());
    process = std::make_unique<ChildProcess>(hexapodd_path(), args, dir + "/hexapodd.log");
    auto p = listening_port(*process, std::chrono::milliseconds(15000));
    EXPECT_TRUE(p.has_value()) << "hexapodd did not print its port; see " << dir << "/hexapodd.log";
    port = p.value_or(0);
  }

  LineClient client() {
    LineClient c;
    EXPECT_TRUE(c.connect(port)) << "cannot connect to hexapodd on port " << port;
    return c;
  }
};

// hexapod-token add (docs/security.md): the token it prints once.
inline std::string add_token(const std::string& tokens, const std::string& name, const std::string& role) {
  ChildProcess tool(std::string(HEXAPOD_BINARY_DIR) + "/tools/hexapod-token",
                    {"add", "--file", tokens, "--name", name, "--role", role});
  auto token = tool.read_line(std::chrono::milliseconds(5000));
  EXPECT_EQ(tool.wait(std::chrono::milliseconds(5000)), 0);
  return token.value_or("");
}

// Sends a JSON request and parses the reply (events skipped).
inline json ask(LineClient& c, const json& request, std::chrono::milliseconds timeout = std::chrono::milliseconds(5000)) {
  auto line = c.request(request.dump(), timeout);
  if (!line) return json{{"ok", false}, {"error", {{"reason", "NO_REPLY"}, {"desc", "no reply"}}}};
  json j = json::parse(*line, nullptr, false);
  if (j.is_discarded()) return json{{"ok", false}, {"error", {{"reason", "NOT_JSON"}, {"desc", *line}}}};
  return j;
}

inline std::string state_of(LineClient& c) {
  json r = ask(c, {{"id", 900}, {"op", "read"}, {"attrs", {"State"}}});
  return r.value("ok", false) ? r["values"]["State"]["value"].get<std::string>() : "?";
}

// Polls State until it is not MOVING (bounded); returns the final state.
inline std::string wait_not_moving(LineClient& c, std::chrono::milliseconds limit = std::chrono::milliseconds(60000)) {
  const auto deadline = std::chrono::steady_clock::now() + limit;
  std::string s = state_of(c);
  while (s == "MOVING" && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    s = state_of(c);
  }
  return s;
}

inline double read_value(LineClient& c, const std::string& attr) {
  json r = ask(c, {{"id", 901}, {"op", "read"}, {"attrs", {attr}}});
  if (!r.value("ok", false) || !r["values"][attr]["value"].is_number()) return std::nan("");
  return r["values"][attr]["value"].get<double>();
}

}  // namespace hexapod::test
