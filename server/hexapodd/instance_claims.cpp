#include "instance_claims.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <map>
#include <system_error>

#include "hexapod/devices/galil_claim.hpp"

namespace hexapod::daemon {

namespace fs = std::filesystem;
namespace reason = dev::reason;

namespace {

constexpr const char* kLockFileName = "hexapodd.lock";

dev::Status claim_directory(const fs::path& dir, const std::string& subject, std::map<fs::path, bool>& claimed,
                            std::vector<server::InstanceLock>& locks) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return dev::Error{reason::kInternal, fmt::format("{}: cannot create it: {}", subject, ec.message())};
  const fs::path canonical = fs::weakly_canonical(dir, ec);
  const fs::path key = ec ? dir : canonical;
  if (claimed.contains(key)) return dev::ok_status();
  auto lock = server::InstanceLock::acquire(dir / kLockFileName, subject);
  if (!lock) return lock.error();
  claimed.emplace(key, true);
  locks.push_back(std::move(lock.value()));
  return dev::ok_status();
}

}  // namespace

dev::Result<std::vector<server::InstanceLock>> claim_instance(const DaemonConfig& config, const fs::path& state_dir) {
  std::vector<server::InstanceLock> locks;
  std::map<fs::path, bool> claimed;
  if (auto s = claim_directory(state_dir, "state directory " + state_dir.string(), claimed, locks); !s) return s.error();
  for (const auto& device : config.devices) {
    if (device.options.properties_file.empty()) continue;
    fs::path dir = device.options.properties_file.parent_path();
    if (dir.empty()) dir = ".";
    const std::string subject = fmt::format("properties directory {} (of {})", dir.string(), device.options.name);
    if (auto s = claim_directory(dir, subject, claimed, locks); !s) return s.error();
  }
  std::map<fs::path, std::string> controllers;  // claim file -> the device driving it
  for (const auto& device : config.devices) {
    if (device.drive.type != "galil") continue;
    const auto& galil = device.drive.galil;
    const fs::path file = server::galil_lock_file(galil.host, galil.port);
    const std::string endpoint = fmt::format("{}:{}", galil.host, galil.port);
    if (const auto other = controllers.find(file); other != controllers.end())
      return dev::Error{reason::kInvalidValue, fmt::format("devices {} and {} both name the Galil controller {}: one "
                                                           "controller drives one hexapod",
                                                           other->second, device.options.name, endpoint)};
    auto lock = server::InstanceLock::acquire(file, "the Galil controller " + endpoint, "is driven by");
    if (!lock) return lock.error();
    controllers.emplace(file, device.options.name);
    locks.push_back(std::move(lock.value()));
  }
  return locks;
}

dev::Status check_controller_claims(const DaemonConfig& config) {
  for (const auto& device : config.devices) {
    if (device.drive.type != "galil") continue;
    const auto& galil = device.drive.galil;
    const auto r = dev::check_controller_claim(galil.host, galil.port, galil.command_timeout_s, galil.claim_stale_s);
    if (r.status == dev::ClaimResult::Status::held_by_other)
      return dev::Error{reason::kNotAllowed, fmt::format("the Galil controller {}:{} (of {}) is {}: refusing to start; "
                                                         "nothing was sent that moves",
                                                         galil.host, galil.port, device.options.name, r.message)};
    if (r.status == dev::ClaimResult::Status::failed)
      spdlog::warn(
          "{}: the claim on the Galil controller {}:{} could not be read ({}); the drive reads it again "
          "when it connects",
          device.options.name, galil.host, galil.port, r.message);
  }
  return dev::ok_status();
}

}  // namespace hexapod::daemon
