#pragma once
// What one hexapodd claims before it touches anything (server::InstanceLock): its
// state directory, every other directory a properties file is placed in, and every
// Galil controller it drives. A second daemon wanting any of them is refused with
// the holder's pid; the simulator needs no claim (it lives in the process).
#include <filesystem>
#include <vector>

#include "daemon_config.hpp"
#include "hexapod/server/instance_lock.hpp"

namespace hexapod::daemon {

// Claims held until the returned locks are destroyed. Creates the state directory
// (and properties directories) when missing: the daemon would at its first save.
dev::Result<std::vector<server::InstanceLock>> claim_instance(const DaemonConfig& config,
                                                              const std::filesystem::path& state_dir);

}  // namespace hexapod::daemon
