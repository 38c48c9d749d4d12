// galil-sim: a Galil DMC-4080 emulator driving the simulated M3 hexapod, on TCP and UDP.
// docs/galil.md describes the commands it answers and the assumptions it makes.
#include <CLI/CLI.hpp>
#include <utility>
#include <boost/asio.hpp>
#include <fmt/format.h>

#include <cstdio>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "hexapod/config/hexapod_config.hpp"
#include "hexapod/kinematics/pose.hpp"
#include "hexapod/sim/galil_control.hpp"
#include "hexapod/sim/galil_emulator.hpp"
#include "hexapod/sim/galil_server.hpp"

namespace {

using namespace hexapod;

std::optional<std::vector<double>> parse_numbers(const std::string& text, std::size_t count) {
  std::vector<double> values;
  std::stringstream in(text);
  std::string field;
  while (std::getline(in, field, ',')) {
    try {
      std::size_t used = 0;
      values.push_back(std::stod(field, &used));
      if (used != field.size()) return std::nullopt;
    } catch (...) {
      return std::nullopt;
    }
  }
  if (values.size() != count) return std::nullopt;
  return values;
}

// "LEG=VALUE" with LEG 1-6.
template <class T>
bool parse_leg_value(const std::string& text, int& leg, T& value) {
  const auto eq = text.find('=');
  if (eq == std::string::npos) return false;
  try {
    leg = std::stoi(text.substr(0, eq));
    std::size_t used = 0;
    if constexpr (std::is_integral_v<T>) {
      value = static_cast<T>(std::stoll(text.substr(eq + 1), &used));
    } else {
      value = static_cast<T>(std::stod(text.substr(eq + 1), &used));
    }
    return used == text.size() - eq - 1 && leg >= 1 && leg <= 6;
  } catch (...) {
    return false;
  }
}

// A command line as text: control characters as ^X (^R^V), bytes above 126 as \xNN.
std::string printable_line(std::string_view line) {
  std::string out;
  for (unsigned char c : line) {
    if (c < 32)
      out += fmt::format("^{}", static_cast<char>(c + 64));
    else if (c > 126)
      out += fmt::format("\\x{:02x}", c);
    else
      out += static_cast<char>(c);
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "galil-sim: emulates a Galil DMC-4080 controlling the simulated M3 hexapod (six stepper legs on\n"
      "axes A-F, virtual axes M and N), speaking the DMC ASCII protocol on TCP and on UDP (the same port\n"
      "number; each UDP sender takes a handle with its first datagram, and DR streams records to such a\n"
      "handle). The first line on stdout is `listening ADDRESS:PORT`. Legs are numbered 1-6 in the options\n"
      "below. See docs/galil.md."};
  std::string config_path = HEXAPOD_DEFAULT_HEXAPOD_CONFIG;
  std::string bind = "127.0.0.1";
  int port = 23;
  std::optional<int> control_port;
  std::uint64_t seed = 1;
  double time_scale = 1.0;
  bool start_homed = false;
  bool factory_defaults = false;
  std::string start_pose, start_legs;
  std::vector<int> stalled, broken_reverse, broken_forward, encoder_stopped;
  std::vector<std::string> missed_steps, slips;
  double screw_error_um = 0.0, screw_period_mm = 1.0;
  std::optional<double> home_switch_mm;

  app.add_option("--config", config_path, "hexapod configuration (JSON)")->capture_default_str();
  app.add_option("--bind", bind, "address to listen on")->capture_default_str();
  std::vector<std::string> also_bind;
  app.add_option("--also-bind", also_bind,
                 "also listen on this address, on the same port (one controller reached by two addresses; repeatable)");
  bool log_commands = false;
  app.add_flag("--log-commands", log_commands,
               "write every command line a client sends to stderr: `galil-sim: command ADDRESS handle H: LINE`");
  app.add_option("--port", port, "TCP and UDP port (23 as on the real controller; 0 picks one free for both)")
      ->check(CLI::Range(0, 65535))
      ->capture_default_str();
  app.add_option("--control-port", control_port,
                 "also serve the control port (text lines: fault, clear, faults, truth, drop, status, help) on this "
                 "TCP port of the --bind address; 0 picks a free port. Its address is the second line on stdout: "
                 "`control ADDRESS:PORT`")
      ->check(CLI::Range(0, 65535));
  app.add_option("--seed", seed, "random seed of the plant (slipping steps)")->capture_default_str();
  app.add_option("--time-scale", time_scale, "simulated seconds per wall-clock second")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_flag("--start-homed", start_homed,
               "encoders start referenced (TP reads the leg delta, TD matches) instead of 0 wherever the legs are");
  app.add_option("--start-pose", start_pose, "start at pose x,y,z,theta,phi,psi (mm, degrees)");
  app.add_option("--start-legs", start_legs, "start at leg deltas d1,...,d6 (mm from the leg's zero)")
      ->excludes("--start-pose");
  app.add_flag("--factory-defaults", factory_defaults,
               "power up with Galil's factory setup (MT1, CN-1: nothing moves until configured) instead of the M3's");
  app.add_option("--stall", stalled, "leg whose motor is stalled (repeatable)")->check(CLI::Range(1, 6));
  app.add_option("--missed-steps", missed_steps, "LEG=N: the leg loses its next N microsteps (repeatable)");
  app.add_option("--slip", slips, "LEG=P: each microstep of the leg is lost with probability P (repeatable)");
  app.add_option("--broken-reverse-switch", broken_reverse, "leg whose reverse-limit wire is broken (repeatable)")
      ->check(CLI::Range(1, 6));
  app.add_option("--broken-forward-switch", broken_forward, "leg whose forward-limit wire is broken (repeatable)")
      ->check(CLI::Range(1, 6));
  app.add_option("--encoder-stopped", encoder_stopped, "leg whose encoder does not count (repeatable)")
      ->check(CLI::Range(1, 6));
  app.add_option("--screw-error-um", screw_error_um, "amplitude of a periodic lead-screw error on every leg (um)")
      ->capture_default_str();
  app.add_option("--screw-period-mm", screw_period_mm, "period of the screw error (mm of travel)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--home-switch-mm", home_switch_mm,
                 "give every leg a home switch, active below this leg delta (mm); the M3 has none");
  CLI11_PARSE(app, argc, argv);

  const config::LoadResult loaded = config::load_hexapod_config(config_path);
  if (!loaded.ok()) {
    std::cerr << "galil-sim: " << config_path << ": " << loaded.error << "\n";
    return 2;
  }
  const config::HexapodConfig& config = *loaded.config;

  sim::PlantOptions plant_options;
  plant_options.seed = seed;
  plant_options.screw_error_amplitude = kin::LegVector::Constant(screw_error_um / 1000.0);
  plant_options.screw_error_period = kin::LegVector::Constant(screw_period_mm);
  if (home_switch_mm) {
    plant_options.has_home_switch = true;
    plant_options.home_switch = kin::LegVector::Constant(*home_switch_mm);
  }

  sim::PlantStart start;
  if (!start_pose.empty()) {
    const auto values = parse_numbers(start_pose, 6);
    if (!values) {
      std::cerr << "galil-sim: --start-pose needs six comma-separated numbers\n";
      return 2;
    }
    const kin::Pose pose = kin::pose_from_mm_deg({(*values)[0], (*values)[1], (*values)[2], (*values)[3],
                                                  (*values)[4], (*values)[5]});
    start = sim::PlantStart::from_pose(config, pose, start_homed);
  } else if (!start_legs.empty()) {
    const auto values = parse_numbers(start_legs, 6);
    if (!values) {
      std::cerr << "galil-sim: --start-legs needs six comma-separated numbers\n";
      return 2;
    }
    for (int i = 0; i < 6; ++i) start.leg_deltas[i] = (*values)[static_cast<std::size_t>(i)];
  }
  start.homed = start_homed;

  sim::Plant plant(config, plant_options, start);
  for (int leg : stalled) plant.faults(leg - 1).stalled = true;
  for (int leg : broken_reverse) plant.faults(leg - 1).reverse_switch_wire_broken = true;
  for (int leg : broken_forward) plant.faults(leg - 1).forward_switch_wire_broken = true;
  for (int leg : encoder_stopped) plant.faults(leg - 1).encoder_stopped = true;
  for (const std::string& text : missed_steps) {
    int leg = 0;
    std::int64_t steps = 0;
    if (!parse_leg_value(text, leg, steps) || steps < 0) {
      std::cerr << "galil-sim: --missed-steps wants LEG=N (LEG 1-6, N >= 0), got " << text << "\n";
      return 2;
    }
    plant.inject_missed_steps(leg - 1, steps);
  }
  for (const std::string& text : slips) {
    int leg = 0;
    double probability = 0;
    if (!parse_leg_value(text, leg, probability) || probability < 0 || probability > 1) {
      std::cerr << "galil-sim: --slip wants LEG=P (LEG 1-6, 0 <= P <= 1), got " << text << "\n";
      return 2;
    }
    plant.faults(leg - 1).slip_probability = probability;
  }
  for (int i = 0; i < 6; ++i) plant.refresh_sensors(i);

  sim::ControllerOptions controller_options;
  controller_options.factory_defaults = factory_defaults;
  sim::GalilEmulator emulator(sim::Controller(std::move(plant), controller_options));
  // Homed in this power cycle, as hexapodd's Galil drive records it (docs/galil.md).
  if (start_homed) emulator.define_variable("hxhomed", 1);

  boost::asio::io_context io;
  sim::GalilServerOptions server_options;
  server_options.bind_address = bind;
  server_options.also_bind = also_bind;
  if (log_commands)
    server_options.on_command = [](const std::string& reached, int handle, std::string_view line) {
      std::cerr << "galil-sim: command " << reached << " handle " << static_cast<char>('A' + handle) << ": "
                << printable_line(line) << std::endl;
    };
  server_options.port = static_cast<std::uint16_t>(port);
  server_options.time_scale = time_scale;
  std::optional<sim::GalilServer> server;
  try {
    server.emplace(io, emulator, server_options);
  } catch (const std::exception& e) {
    std::cerr << "galil-sim: cannot listen on " << bind << ":" << port << ": " << e.what() << "\n";
    return 1;
  }
  std::cout << "listening " << bind << ":" << server->port() << std::endl;

  std::optional<sim::GalilControlServer> control;
  if (control_port) {
    sim::ControlHooks hooks;
    hooks.drop_connections = [&] { return server->drop_connections(); };
    hooks.open_connections = [&] { return server->open_connections(); };
    hooks.accepted_connections = [&] { return server->accepted_connections(); };
    hooks.udp_handles = [&] { return server->udp_handles(); };
    try {
      control.emplace(io, emulator, std::move(hooks), bind, static_cast<std::uint16_t>(*control_port));
    } catch (const std::exception& e) {
      std::cerr << "galil-sim: cannot listen for control on " << bind << ":" << *control_port << ": " << e.what() << "\n";
      return 1;
    }
    std::cout << "control " << bind << ":" << control->port() << std::endl;
  }

  boost::asio::signal_set signals(io, SIGINT, SIGTERM);
  signals.async_wait([&](const boost::system::error_code&, int) {
    if (control) control->stop();
    server->stop();
    io.stop();
  });
  io.run();
  return 0;
}
