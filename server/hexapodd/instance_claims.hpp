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

// The claim each Galil controller holds itself (galil_claim.hpp), read before any drive is
// made: an error naming the owner when another daemon's claim on one is live (a lock
// file cannot see a daemon on another host, or one that reaches the controller by
// another address). Sends ^R^V and the claim's read only; a controller that does not
// answer is left to its drive (the device starts in FAULT and reconnects).
dev::Status check_controller_claims(const DaemonConfig& config);

}  // namespace hexapod::daemon
