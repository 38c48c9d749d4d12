// The repository's example configurations and programs' defaults, run for real:
// config/galil-m3.json loads in hexapodd and drives galil-sim; galil-sim finds its
// default hexapod configuration from any working directory, as hexapodd does.
#include <gtest/gtest.h>
#include <sys/socket.h>

#include <filesystem>
#include <fstream>

#include "../integration/daemon_fixture.hpp"
#include "client_support.hpp"

namespace hexapod::test {
namespace {

std::string galil_sim_path() { return std::string(HEXAPOD_BINARY_DIR) + "/sim/galil-sim"; }

// galil-sim started by a shell in `cwd`, with no --config: its default must not depend on `cwd`.
struct GalilSimIn {
  std::unique_ptr<ChildProcess> process;
  int port = 0;
  GalilSimIn(const std::string& cwd, const std::string& log, std::vector<std::string> extra = {}) {
    std::string command = "cd '" + cwd + "' && exec '" + galil_sim_path() + "' --port 0 --time-scale 20";
    for (const auto& arg : extra) command += " '" + arg + "'";
    process = std::make_unique<ChildProcess>("/bin/sh", std::vector<std::string>{"-c", command}, log);
    port = listening_port(*process, std::chrono::milliseconds(10000)).value_or(0);
  }
};

json json_file(const std::string& path) {
  std::ifstream in(path);
  return json::parse(in, nullptr, false);
}

TEST(GalilSimDefaults, StartsWithItsDefaultConfigurationFromAnotherDirectory) {
  const std::string dir = scratch_dir("galil_sim_cwd");  // no config/ here
  ASSERT_FALSE(std::filesystem::exists(dir + "/config"));
  GalilSimIn sim(dir, dir + "/galil-sim.log");
  ASSERT_GT(sim.port, 0) << "galil-sim did not start from " << dir << ": " << read_text(dir + "/galil-sim.log");
  // It answers as a DMC: TP (tell position) gives six legs' counts and the colon.
  LineClient c;
  ASSERT_TRUE(c.connect(sim.port));
  ASSERT_TRUE(c.send_raw("TP\r"));
  std::string reply;  // the prompt ':' ends no line: raw bytes
  char bytes[256];
  for (int i = 0; i < 100 && reply.find(':') == std::string::npos; ++i) {
    const ssize_t n = ::recv(c.fd(), bytes, sizeof bytes, MSG_DONTWAIT);
    if (n > 0) reply.append(bytes, static_cast<std::size_t>(n));
    else std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_NE(reply.find(':'), std::string::npos) << reply;
}

TEST(ExampleConfig, GalilM3LoadsAndDrivesGalilSim) {
  const std::string dir = scratch_dir("example_galil_m3");
  const std::string example = source_path("config/galil-m3.json");
  const json config = json_file(example);
  ASSERT_FALSE(config.is_discarded()) << example << " is not JSON";
  ASSERT_EQ(config["devices"].size(), 1u);
  const json& device = config["devices"][0];
  EXPECT_EQ(device["name"], "soleil/m3/hexapod");
  EXPECT_EQ(device["drive"]["type"], "galil");

  GalilSimIn sim(dir, dir + "/galil-sim.log");
  ASSERT_GT(sim.port, 0) << read_text(dir + "/galil-sim.log");

  // As an operator would start it: the example, pointed at the emulator by --drive.
  {
    Daemon d("example_galil_m3_daemon",
             {"--config", example, "--drive", "galil:127.0.0.1:" + std::to_string(sim.port)}, 1.0);
    ASSERT_GT(d.port, 0);
    LineClient c = d.client();
    const json state = ask(c, {{"id", 1}, {"op", "state"}});
    ASSERT_TRUE(state.value("ok", false)) << state.dump();
    EXPECT_EQ(state["device"], "soleil/m3/hexapod");
    const std::string s = state["state"].get<std::string>();
    EXPECT_TRUE(s == "STANDBY" || s == "ON") << "a connected, not yet homed Galil drive is STANDBY: " << state.dump();
    EXPECT_NE(read_text(d.dir + "/hexapodd.log").find("soleil/m3/hexapod: " + s + " on galil"), std::string::npos)
        << read_text(d.dir + "/hexapodd.log");
  }

  // The file's own drive section (host and port), with the emulator's port written in.
  json local = config;
  local["devices"][0]["hexapod"] = source_path("config/m3.json");
  local["devices"][0]["drive"]["port"] = sim.port;
  write_text(dir + "/galil-m3-local.json", local.dump(2));
  Daemon d("example_galil_m3_file", {"--config", dir + "/galil-m3-local.json"}, 1.0);
  ASSERT_GT(d.port, 0) << read_text(d.dir + "/hexapodd.log");
  LineClient c = d.client();
  const json state = ask(c, {{"id", 1}, {"op", "state"}});
  EXPECT_EQ(state.value("device", ""), "soleil/m3/hexapod") << state.dump();
  EXPECT_NE(state.value("state", "FAULT"), "FAULT") << state.dump() << read_text(d.dir + "/hexapodd.log");
}

}  // namespace
}  // namespace hexapod::test
