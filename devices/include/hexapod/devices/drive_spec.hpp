#pragma once
// Which drive a device uses, as the configuration (or --drive) says, and the
// factory that makes it.
#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "hexapod/config/hexapod_config.hpp"
#include "hexapod/devices/drive.hpp"
#include "hexapod/devices/error.hpp"

namespace hexapod::dev {

struct SimDriveSpec {
  double time_scale = 1.0;      // simulated seconds per wall-clock second
  bool start_homed = true;      // the controller knows the leg positions at start
  std::uint64_t seed = 1;       // the plant's random source
  std::array<double, 6> start_pose_mm_deg{};  // where the platform is at power-up (mm, deg)
};

struct GalilDriveSpec {
  std::string host = "127.0.0.1";
  std::uint16_t port = 23;
  double command_timeout_s = 1.0;  // s, per command
  double record_period_s = 0.002;  // s, data record (DR) period
  // Local UDP port of the record stream; 0: udp_port_file's, or any. The same port
  // gives a restarted daemon the controller's UDP handle back (a killed one cannot
  // close it: docs/galil.md).
  std::uint16_t udp_port = 0;
  // With udp_port 0: where the port last used is kept (empty: nowhere), so that a
  // daemon restarted after a kill binds it again and is the same sender.
  std::string udp_port_file;
  // s: a claim on the controller (docs/galil.md, "The claim") whose heartbeat is older
  // than this on the controller's clock is stale and may be taken by another daemon.
  double claim_stale_s = 5.0;
};

struct DriveSpec {
  std::string type = "sim";  // "sim" or "galil"
  SimDriveSpec sim;
  GalilDriveSpec galil;
};

// Parses "sim" or "galil:HOST:PORT" (the --drive option) over `base`.
Result<DriveSpec> parse_drive_option(const std::string& text, DriveSpec base);

// Makes the drive, or says why it cannot.
Result<std::unique_ptr<Drive>> make_drive(const DriveSpec& spec, const config::HexapodConfig& config);

}  // namespace hexapod::dev
