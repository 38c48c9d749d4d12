#pragma once
// An exclusive claim on something two hexapodd processes must not share: a state
// directory (its properties files), a Galil controller. The claim is a flock() on a
// lock file holding the holder's pid; the kernel drops it when the process ends,
// however it ends (SIGKILL included), so a stale file never blocks a restart.
//
//   auto claim = InstanceLock::acquire("var/hexapodd.lock", "state directory var", "is held by");
//   if (!claim) fail(claim.error().desc);  // "state directory var is held by hexapodd pid 1234 (var/hexapodd.lock)"
//
// The files stay behind when the daemon ends: removing one while another process
// is about to lock it would let two processes each hold "the" lock.
#include <cstdint>
#include <filesystem>
#include <string>

#include "hexapod/devices/error.hpp"

namespace hexapod::server {

class InstanceLock {
 public:
  // Creates `file` if missing (not its directory), locks it without waiting and
  // writes this process's pid into it. When another process holds it: NOT_ALLOWED,
  // "<subject> <verb> hexapodd pid N (<file>)"; when the file cannot be opened or
  // locked: INTERNAL naming the file and the system's reason.
  static dev::Result<InstanceLock> acquire(const std::filesystem::path& file, const std::string& subject,
                                           const std::string& verb = "is held by");

  InstanceLock(InstanceLock&& other) noexcept;
  InstanceLock& operator=(InstanceLock&& other) noexcept;
  InstanceLock(const InstanceLock&) = delete;
  InstanceLock& operator=(const InstanceLock&) = delete;
  ~InstanceLock();  // releases the claim

  const std::filesystem::path& file() const { return file_; }

 private:
  InstanceLock(std::filesystem::path file, int fd) : file_(std::move(file)), fd_(fd) {}
  std::filesystem::path file_;
  int fd_ = -1;
};

// Where the claims on shared hardware live: /run/lock (the FHS place for lock files
// of devices, as serial ports' LCK.. files) when it is a directory, else /tmp. The
// same on every run on one host, so every daemon on it finds the others' claims.
std::filesystem::path host_lock_directory();

// The claim file of a Galil controller at host:port:
// "<host_lock_directory()>/hexapodd-galil-<address>-<port>.lock", where a host name
// is resolved to its address first, so "localhost" and "127.0.0.1" are one claim.
std::filesystem::path galil_lock_file(const std::string& host, std::uint16_t port);

}  // namespace hexapod::server
