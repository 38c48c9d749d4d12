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

// The command line's values.
struct SimOptions {
  std::string config_path = HEXAPOD_DEFAULT_HEXAPOD_CONFIG;
  std::string bind = "127.0.0.1";
  std::vector<std::string> also_bind;
  bool log_commands = false;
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
};

void add_server_options(CLI::App& app, SimOptions& o) {
  app.add_option("--config", o.config_path, "hexapod configuration (JSON)")->capture_default_str();
  app.add_option("--bind", o.bind, "address to listen on")->capture_default_str();
  app.add_option("--also-bind", o.also_bind,
                 "also listen on this address, on the same port (one controller reached by two addresses; repeatable)");
  app.add_flag("--log-commands", o.log_commands,
               "write every command line a client sends to stderr: `galil-sim: command ADDRESS handle H: LINE`");
  app.add_option("--port", o.port, "TCP and UDP port (23 as on the real controller; 0 picks one free for both)")
      ->check(CLI::Range(0, 65535))
      ->capture_default_str();
  app.add_option("--control-port", o.control_port,
                 "also serve the control port (text lines: fault, clear, faults, truth, drop, status, help) on this "
                 "TCP port of the --bind address; 0 picks a free port. Its address is the second line on stdout: "
                 "`control ADDRESS:PORT`")
      ->check(CLI::Range(0, 65535));
  app.add_option("--seed", o.seed, "random seed of the plant (slipping steps)")->capture_default_str();
  app.add_option("--time-scale", o.time_scale, "simulated seconds per wall-clock second")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
}

void add_plant_options(CLI::App& app, SimOptions& o) {
  app.add_flag("--start-homed", o.start_homed,
               "encoders start referenced (TP reads the leg delta, TD matches) instead of 0 wherever the legs are");
  app.add_option("--start-pose", o.start_pose, "start at pose x,y,z,theta,phi,psi (mm, degrees)");
  app.add_option("--start-legs", o.start_legs, "start at leg deltas d1,...,d6 (mm from the leg's zero)")
      ->excludes("--start-pose");
  app.add_flag("--factory-defaults", o.factory_defaults,
               "power up with Galil's factory setup (MT1, CN-1: nothing moves until configured) instead of the M3's");
  app.add_option("--stall", o.stalled, "leg whose motor is stalled (repeatable)")->check(CLI::Range(1, 6));
  app.add_option("--missed-steps", o.missed_steps, "LEG=N: the leg loses its next N microsteps (repeatable)");
  app.add_option("--slip", o.slips, "LEG=P: each microstep of the leg is lost with probability P (repeatable)");
  app.add_option("--broken-reverse-switch", o.broken_reverse, "leg whose reverse-limit wire is broken (repeatable)")
      ->check(CLI::Range(1, 6));
  app.add_option("--broken-forward-switch", o.broken_forward, "leg whose forward-limit wire is broken (repeatable)")
      ->check(CLI::Range(1, 6));
  app.add_option("--encoder-stopped", o.encoder_stopped, "leg whose encoder does not count (repeatable)")
      ->check(CLI::Range(1, 6));
  app.add_option("--screw-error-um", o.screw_error_um, "amplitude of a periodic lead-screw error on every leg (um)")
      ->capture_default_str();
  app.add_option("--screw-period-mm", o.screw_period_mm, "period of the screw error (mm of travel)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--home-switch-mm", o.home_switch_mm,
                 "give every leg a home switch, active below this leg delta (mm); the M3 has none");
}

// Where the legs start (--start-pose / --start-legs / --start-homed); empty after an
// error on stderr.
std::optional<sim::PlantStart> plant_start(const config::HexapodConfig& config, const SimOptions& o) {
  sim::PlantStart start;
  if (!o.start_pose.empty()) {
    const auto values = parse_numbers(o.start_pose, 6);
    if (!values) {
      std::cerr << "galil-sim: --start-pose needs six comma-separated numbers\n";
      return std::nullopt;
    }
    const kin::Pose pose = kin::pose_from_mm_deg({(*values)[0], (*values)[1], (*values)[2], (*values)[3],
                                                  (*values)[4], (*values)[5]});
    start = sim::PlantStart::from_pose(config, pose, o.start_homed);
  } else if (!o.start_legs.empty()) {
    const auto values = parse_numbers(o.start_legs, 6);
    if (!values) {
      std::cerr << "galil-sim: --start-legs needs six comma-separated numbers\n";
      return std::nullopt;
    }
    for (int i = 0; i < 6; ++i) start.leg_deltas[i] = (*values)[static_cast<std::size_t>(i)];
  }
  start.homed = o.start_homed;
  return start;
}

// The --stall, --broken-*, --encoder-stopped, --missed-steps and --slip faults; false
// after an error on stderr.
bool inject_faults(sim::Plant& plant, const SimOptions& o) {
  for (int leg : o.stalled) plant.faults(leg - 1).stalled = true;
  for (int leg : o.broken_reverse) plant.faults(leg - 1).reverse_switch_wire_broken = true;
  for (int leg : o.broken_forward) plant.faults(leg - 1).forward_switch_wire_broken = true;
  for (int leg : o.encoder_stopped) plant.faults(leg - 1).encoder_stopped = true;
  for (const std::string& text : o.missed_steps) {
    int leg = 0;
    std::int64_t steps = 0;
    if (!parse_leg_value(text, leg, steps) || steps < 0) {
      std::cerr << "galil-sim: --missed-steps wants LEG=N (LEG 1-6, N >= 0), got " << text << "\n";
      return false;
    }
    plant.inject_missed_steps(leg - 1, steps);
  }
  for (const std::string& text : o.slips) {
    int leg = 0;
    double probability = 0;
    if (!parse_leg_value(text, leg, probability) || probability < 0 || probability > 1) {
      std::cerr << "galil-sim: --slip wants LEG=P (LEG 1-6, 0 <= P <= 1), got " << text << "\n";
      return false;
    }
    plant.faults(leg - 1).slip_probability = probability;
  }
  for (int i = 0; i < 6; ++i) plant.refresh_sensors(i);
  return true;
}

// The plant the options describe; empty after an error on stderr.
std::optional<sim::Plant> make_plant(const config::HexapodConfig& config, const SimOptions& o) {
  sim::PlantOptions plant_options;
  plant_options.seed = o.seed;
  plant_options.screw_error_amplitude = kin::LegVector::Constant(o.screw_error_um / 1000.0);
  plant_options.screw_error_period = kin::LegVector::Constant(o.screw_period_mm);
  if (o.home_switch_mm) {
    plant_options.has_home_switch = true;
    plant_options.home_switch = kin::LegVector::Constant(*o.home_switch_mm);
  }
  const std::optional<sim::PlantStart> start = plant_start(config, o);
  if (!start) return std::nullopt;
  std::optional<sim::Plant> plant(std::in_place, config, plant_options, *start);
  if (!inject_faults(*plant, o)) return std::nullopt;
  return plant;
}

// Serves the emulator on TCP and UDP (and the control port) until SIGINT or SIGTERM.
int serve(sim::GalilEmulator& emulator, const SimOptions& o) {
  boost::asio::io_context io;
  sim::GalilServerOptions server_options;
  server_options.bind_address = o.bind;
  server_options.also_bind = o.also_bind;
  if (o.log_commands)
    server_options.on_command = [](const std::string& reached, int handle, std::string_view line) {
      std::cerr << "galil-sim: command " << reached << " handle " << static_cast<char>('A' + handle) << ": "
                << printable_line(line) << std::endl;
    };
  server_options.port = static_cast<std::uint16_t>(o.port);
  server_options.time_scale = o.time_scale;
  std::optional<sim::GalilServer> server;
  try {
    server.emplace(io, emulator, server_options);
  } catch (const std::exception& e) {
    std::cerr << "galil-sim: cannot listen on " << o.bind << ":" << o.port << ": " << e.what() << "\n";
    return 1;
  }
  std::cout << "listening " << o.bind << ":" << server->port() << std::endl;

  std::optional<sim::GalilControlServer> control;
  if (o.control_port) {
    sim::ControlHooks hooks;
    hooks.drop_connections = [&] { return server->drop_connections(); };
    hooks.open_connections = [&] { return server->open_connections(); };
    hooks.accepted_connections = [&] { return server->accepted_connections(); };
    hooks.udp_handles = [&] { return server->udp_handles(); };
    try {
      control.emplace(io, emulator, std::move(hooks), o.bind, static_cast<std::uint16_t>(*o.control_port));
    } catch (const std::exception& e) {
      std::cerr << "galil-sim: cannot listen for control on " << o.bind << ":" << *o.control_port << ": " << e.what()
                << "\n";
      return 1;
    }
    std::cout << "control " << o.bind << ":" << control->port() << std::endl;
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

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "galil-sim: emulates a Galil DMC-4080 controlling the simulated M3 hexapod (six stepper legs on\n"
      "axes A-F, virtual axes M and N), speaking the DMC ASCII protocol on TCP and on UDP (the same port\n"
      "number; each UDP sender takes a handle with its first datagram, and DR streams records to such a\n"
      "handle). The first line on stdout is `listening ADDRESS:PORT`. Legs are numbered 1-6 in the options\n"
      "below. See docs/galil.md."};
  SimOptions options;
  add_server_options(app, options);
  add_plant_options(app, options);
  CLI11_PARSE(app, argc, argv);

  const config::LoadResult loaded = config::load_hexapod_config(options.config_path);
  if (!loaded.ok()) {
    std::cerr << "galil-sim: " << options.config_path << ": " << loaded.error << "\n";
    return 2;
  }
  std::optional<sim::Plant> plant = make_plant(*loaded.config, options);
  if (!plant) return 2;

  sim::ControllerOptions controller_options;
  controller_options.factory_defaults = options.factory_defaults;
  sim::GalilEmulator emulator(sim::Controller(std::move(*plant), controller_options));
  // Homed in this power cycle, as hexapodd's Galil drive records it (docs/galil.md).
  if (options.start_homed) emulator.define_variable("hxhomed", 1);
  return serve(emulator, options);
}
