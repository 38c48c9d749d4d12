#pragma once
// The daemon's configuration file: which devices it hosts (each a hexapod
// description and a drive), and how it listens. Two shapes are accepted:
//  - a hexapod file (config/m3.json) with optional "device", "drive" and "server"
//    sections: one device;
//  - a daemon file (config/hexapodd.json): "server" and "devices": [{"name",
//    "hexapod": "m3.json" (relative to this file), "drive", ...}].
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "hexapod/config/hexapod_config.hpp"
#include "hexapod/devices/drive_spec.hpp"
#include "hexapod/devices/hexapod_device.hpp"
#include "hexapod/server/server.hpp"
#include "hexapod/tango/options.hpp"

namespace hexapod::daemon {

struct DeviceConfig {
  config::HexapodConfig hexapod;
  dev::HexapodDeviceOptions options;
  dev::DriveSpec drive;
};

struct DaemonConfig {
  server::ServerOptions server;
  tango::Options tango;  // server.tango: off unless a port or an instance is given
  std::vector<DeviceConfig> devices;
};

struct DaemonConfigResult {
  std::optional<DaemonConfig> config;
  std::string error;  // "config/hexapodd.json: devices[0].drive.type: must be \"sim\" or \"galil\""
};

// `state_dir` is where properties files go when a device does not name its own.
DaemonConfigResult load_daemon_config(const std::filesystem::path& file, const std::filesystem::path& state_dir);

}  // namespace hexapod::daemon
