#include "hexapod/server/instance_lock.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <sys/file.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fmt/format.h>
#include <system_error>

namespace hexapod::server {

namespace reason = dev::reason;

namespace {

std::string system_reason(int error) { return std::generic_category().message(error); }

// The pid the holder wrote, or nothing when it has not written it yet (or is not ours).
std::string holder_pid(int fd) {
  char text[32] = {};
  const ssize_t n = ::pread(fd, text, sizeof text - 1, 0);
  if (n <= 0) return {};
  std::string pid(text, static_cast<std::size_t>(n));
  while (!pid.empty() && (pid.back() == '\n' || pid.back() == ' ')) pid.pop_back();
  for (char c : pid)
    if (c < '0' || c > '9') return {};
  return pid;
}

// Opens without O_CREAT first: in a sticky world-writable directory (/tmp, /run/lock)
// the kernel refuses O_CREAT on another user's file (fs.protected_regular), while a
// plain open for reading is enough to flock it.
int open_lock_file(const std::filesystem::path& file, bool& writable) {
  writable = true;
  int fd = ::open(file.c_str(), O_RDWR | O_CLOEXEC);
  if (fd < 0 && errno == ENOENT) fd = ::open(file.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0 && errno == EACCES) {
    writable = false;
    fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
  }
  return fd;
}

}  // namespace

dev::Result<InstanceLock> InstanceLock::acquire(const std::filesystem::path& file, const std::string& subject,
                                                const std::string& verb) {
  bool writable = true;
  const int fd = open_lock_file(file, writable);
  if (fd < 0)
    return dev::Error{reason::kInternal, fmt::format("{}: cannot open the lock file {}: {}", subject, file.string(),
                                                     system_reason(errno))};
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    const int error = errno;
    const std::string pid = holder_pid(fd);
    ::close(fd);
    if (error == EWOULDBLOCK) {
      const std::string holder = pid.empty() ? "another hexapodd" : "hexapodd pid " + pid;
      return dev::Error{reason::kNotAllowed, fmt::format("{} {} {} ({})", subject, verb, holder, file.string())};
    }
    return dev::Error{reason::kInternal,
                      fmt::format("{}: cannot lock {}: {}", subject, file.string(), system_reason(error))};
  }
  if (writable) {
    const std::string pid = fmt::format("{}\n", ::getpid());
    // Who holds it, for the next one's message; the lock itself is the flock.
    if (::ftruncate(fd, 0) != 0 || ::pwrite(fd, pid.data(), pid.size(), 0) != static_cast<ssize_t>(pid.size())) {
      // The claim holds all the same; only the pid in the next one's message is missing.
    }
  }
  return InstanceLock(file, fd);
}

InstanceLock::InstanceLock(InstanceLock&& other) noexcept : file_(std::move(other.file_)), fd_(other.fd_) {
  other.fd_ = -1;
}

InstanceLock& InstanceLock::operator=(InstanceLock&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) ::close(fd_);
    file_ = std::move(other.file_);
    fd_ = other.fd_;
    other.fd_ = -1;
  }
  return *this;
}

InstanceLock::~InstanceLock() {
  if (fd_ >= 0) ::close(fd_);  // closing the last descriptor releases the flock
}

std::filesystem::path host_lock_directory() {
  std::error_code ec;
  if (std::filesystem::is_directory("/run/lock", ec)) return "/run/lock";
  return "/tmp";
}

std::filesystem::path galil_lock_file(const std::string& host, std::uint16_t port) {
  std::string address = host;
  addrinfo hints{};
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* found = nullptr;
  if (::getaddrinfo(host.c_str(), nullptr, &hints, &found) == 0 && found) {
    char text[INET6_ADDRSTRLEN] = {};
    const void* bytes = found->ai_family == AF_INET6
                            ? static_cast<const void*>(&reinterpret_cast<sockaddr_in6*>(found->ai_addr)->sin6_addr)
                            : static_cast<const void*>(&reinterpret_cast<sockaddr_in*>(found->ai_addr)->sin_addr);
    if (::inet_ntop(found->ai_family, bytes, text, sizeof text)) address = text;
  }
  if (found) ::freeaddrinfo(found);
  // A file name: no '/' (nor ':' of IPv6, for people's shells).
  for (char& c : address)
    if (c == '/' || c == ':') c = '_';
  return host_lock_directory() / fmt::format("hexapodd-galil-{}-{}.lock", address, port);
}

}  // namespace hexapod::server
