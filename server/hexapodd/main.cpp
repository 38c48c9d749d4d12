// hexapodd: the hexapod device server daemon.
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <boost/asio/signal_set.hpp>
#include <cstdio>
#include <fmt/format.h>
#include <functional>
#include <iostream>

#include "check_config.hpp"
#include "daemon_config.hpp"
#include "instance_claims.hpp"
#include "log_sinks.hpp"
#include "reload.hpp"
#include "service_notify.hpp"
#include "hexapod/devices/drive_spec.hpp"
#include "hexapod/devices/hexapod_device.hpp"
#include "hexapod/devices/registry.hpp"
#include "hexapod/server/server.hpp"
#include "hexapod/tango/front_end.hpp"

namespace {

int fail(const std::string& message) {
  spdlog::critical("{}", message);
  std::cerr << "hexapodd: " << message << "\n";
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"hexapodd: device server for beamline hexapods (Stewart platforms).\n"
               "Serves the six virtual axes x, y, z, theta, phi, psi of each configured hexapod over TCP:\n"
               "JSON lines for programs, a text console for people (telnet HOST PORT, then 'help')."};
  std::string config_file = HEXAPOD_DEFAULT_CONFIG;
  std::string bind;
  int port = -1;
  std::string drive_option;
  std::string log_level = "info";
  std::string log_file;
  std::string state_dir = "var";
  double time_scale = 0;
  app.add_option("--config", config_file, "daemon or hexapod configuration file (JSON)")->capture_default_str();
  app.add_option("--bind", bind, "address to listen on (default from the configuration, else 127.0.0.1)");
  app.add_option("--port", port, "TCP port (0: any free port, printed on standard output)")->check(CLI::Range(0, 65535));
  app.add_option("--drive", drive_option, "override every device's drive: 'sim' or 'galil:HOST:PORT'");
  app.add_option("--time-scale", time_scale, "simulator: simulated seconds per wall-clock second")
      ->check(CLI::Range(0.001, 1000.0));
  app.add_option("--state-dir", state_dir, "directory for properties files that the configuration does not place")
      ->capture_default_str();
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error, critical, off")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "critical", "off"}))
      ->capture_default_str();
  int tango_port = 0;
  std::string tango_instance;
  app.add_option("--tango-port", tango_port, "also serve the devices over Tango without a database, on this port "
                                             "(tango://127.0.0.1:PORT/DEVICE#dbase=no)")
      ->check(CLI::Range(1, 65535));
  app.add_option("--tango", tango_instance, "also serve the devices over Tango as device server hexapodd/INSTANCE "
                                            "of the Tango database TANGO_HOST names");
  int http_port = -1;
  app.add_option("--http-port", http_port, "also serve the web panel and the JSON protocol over WebSocket on this "
                                           "port (0: any free port; http://127.0.0.1:PORT/, docs/panel.md)")
      ->check(CLI::Range(0, 65535));
  app.add_option("--log-file", log_file, "log to this file as well as to standard error (rotated by size)");
  hexapod::daemon::LogOptions log_options;
  hexapod::daemon::add_log_format_options(app, log_options);
  std::string check_file;
  app.add_option("--check-config", check_file, "check this configuration (and its hexapod and tokens files) and exit: "
                                               "0 when it would start, 1 naming the first problem");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }

  if (!check_file.empty())
    return hexapod::daemon::check_config(check_file, state_dir, {bind, drive_option}, std::cout, std::cerr);

  log_options.level = log_level;
  log_options.file = log_file;
  auto made = hexapod::daemon::make_logger(log_options);
  if (!made.logger) {
    std::cerr << "hexapodd: " << made.error << "\n";
    return 2;
  }
  spdlog::set_default_logger(made.logger);

  auto loaded = hexapod::daemon::load_daemon_config(config_file, state_dir);
  if (!loaded.config) return fail("configuration refused: " + loaded.error);
  hexapod::daemon::DaemonConfig& daemon = *loaded.config;
  hexapod::daemon::AccessSource access_source{config_file, state_dir, daemon.server.access, daemon.server};
  if (!bind.empty()) daemon.server.bind_address = bind;
  if (port >= 0) daemon.server.port = static_cast<std::uint16_t>(port);
  if (tango_port > 0) daemon.tango.port = tango_port;
  if (http_port >= 0) {
    daemon.server.http.enabled = true;
    daemon.server.http.port = static_cast<std::uint16_t>(http_port);
  }
  if (!tango_instance.empty()) daemon.tango.instance = tango_instance;
  // Tango's signal thread takes SIGINT, SIGTERM, SIGQUIT: blocked before any thread starts.
  if (daemon.tango.enabled()) hexapod::tango::block_signals();
  // Who may connect is settled before any device starts: a refusal moves nothing.
  if (auto allowed = hexapod::server::check_bind(daemon.server.bind_address, daemon.server.access); !allowed)
    return fail("refusing to start: " + allowed.error().desc);
  if (auto policy = hexapod::server::AccessPolicy::load(daemon.server.access); !policy)
    return fail("refusing to start: " + policy.error().desc);

  for (auto& d : daemon.devices) {
    if (!drive_option.empty()) {
      auto spec = hexapod::dev::parse_drive_option(drive_option, d.drive);
      if (!spec) return fail("--drive " + drive_option + ": " + spec.error().desc);
      d.drive = spec.value();
    }
    if (time_scale > 0) d.drive.sim.time_scale = time_scale;
  }

  // The port, the state directory and the controllers are claimed before any drive
  // is made: a second daemon fails here, having connected to nothing and written
  // nothing (a drive's first connection stops leftover motion: the first daemon's move).
  hexapod::dev::Registry registry;
  hexapod::server::Server server(registry, daemon.server);
  if (auto bound = server.bind(); !bound) return fail(bound.error().desc);
  auto claims = hexapod::daemon::claim_instance(daemon, state_dir);
  if (!claims) return fail(claims.error().desc);
  // Then Tango's start-up, which exits the process itself when the instance runs already
  // and fails when the database does not answer, and the claims the controllers hold
  // (galil_claim.hpp: another host's daemon, or one reaching a controller by another
  // address): every check that can end the process runs before any drive is opened.
  if (daemon.tango.enabled()) {
    std::vector<std::string> names;
    for (const auto& d : daemon.devices) names.push_back(d.options.name);
    if (auto initialised = hexapod::tango::FrontEnd::init(daemon.tango, names); !initialised)
      return fail(initialised.error().desc);
  }
  if (auto unclaimed = hexapod::daemon::check_controller_claims(daemon); !unclaimed)
    return fail(unclaimed.error().desc);

  std::vector<std::shared_ptr<hexapod::dev::HexapodDevice>> devices;
  for (auto& d : daemon.devices) {
    auto drive = hexapod::dev::make_drive(d.drive, d.hexapod);
    if (!drive) return fail(d.options.name + ": " + drive.error().desc);
    auto device = std::make_shared<hexapod::dev::HexapodDevice>(d.hexapod, std::move(drive.value()), d.options);
    const auto started = device->start();
    if (!started) spdlog::error("{}: started in FAULT: {}", d.options.name, started.error().desc);
    spdlog::info("{}: {} on {}", d.options.name, hexapod::dev::to_string(device->state()), d.drive.type);
    registry.add(device);
    devices.push_back(device);
  }

  // Tango (docs/tango.md): its shutdown path (a signal, the admin device's Kill) stops motion first.
  std::unique_ptr<hexapod::tango::FrontEnd> tango;
  if (daemon.tango.enabled()) {
    auto made = hexapod::tango::FrontEnd::start(daemon.tango, registry, server.locks(), [&devices] {
      spdlog::info("tango: shutting down: stopping motion");
      for (auto& device : devices) device->shutdown();
    });
    if (!made) return fail(made.error().desc);
    tango = std::move(made.value());
    for (auto& device : devices) std::printf("hexapodd tango %s\n", tango->url(device->name()).c_str());
  }
  if (auto started = server.start(); !started) return fail(started.error().desc);
  if (daemon.server.http.enabled) {
    const std::string panel = fmt::format("http://{}:{}/", daemon.server.http.bind_address, server.http_port());
    std::printf("hexapodd panel %s\n", panel.c_str());
    spdlog::info("web panel on {} (WebSocket ws://{}:{}/ws)", panel, daemon.server.http.bind_address, server.http_port());
  }
  std::printf("hexapodd listening on %s:%u\n", daemon.server.bind_address.c_str(), server.port());
  std::fflush(stdout);
  spdlog::info("listening on {}:{} ({} device{})", daemon.server.bind_address, server.port(), devices.size(),
               devices.size() == 1 ? "" : "s");
  // Ready for systemd (Type=notify): the port is bound and served, every device has reported its state.
  std::string ready = fmt::format("listening on {}:{}", daemon.server.bind_address, server.port());
  for (auto& device : devices) ready += fmt::format("; {} {}", device->name(), hexapod::dev::to_string(device->state()));

  // SIGHUP: reload the access rules and the tokens file (reload.hpp); connections and moves go on.
  boost::asio::signal_set hangups(server.io_context(), SIGHUP);
  std::function<void()> await_hangup = [&] {
    hangups.async_wait([&](const boost::system::error_code& ec, int) {
      if (ec) return;
      hexapod::daemon::service::reloading("reloading the access rules and tokens");
      auto reloaded = hexapod::daemon::reload_access(access_source, server);
      hexapod::daemon::service::ready(reloaded ? ready + "; access reloaded: " + reloaded.value()
                                               : ready + "; last reload refused: " + reloaded.error().desc);
      await_hangup();
    });
  };
  await_hangup();

  // SIGINT/SIGTERM: stop motion first, then the network.
  boost::asio::signal_set signals(server.io_context(), SIGINT, SIGTERM);
  signals.async_wait([&](const boost::system::error_code& ec, int signal) {
    if (ec) return;
    spdlog::info("signal {}: stopping motion, then the server", signal);
    hexapod::daemon::service::stopping("stopping motion, then the server");
    hangups.cancel();
    for (auto& device : devices) device->shutdown();
    server.stop();
  });
  // Ready only now that a stop (SIGTERM) or a reload (SIGHUP) right after it is handled.
  hexapod::daemon::service::ready(ready);
  if (tango) {
    tango->run();  // until Tango's signal thread (SIGINT, SIGTERM, SIGQUIT) or Kill ends it
    signals.cancel();
    hangups.cancel();
    server.stop();
  }
  server.wait();
  for (auto& device : devices) device->shutdown();
  spdlog::info("hexapodd stopped");
  return 0;
}
