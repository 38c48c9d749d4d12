#include "service_notify.hpp"

#include <systemd/sd-daemon.h>

#include <cstdlib>
#include <ctime>
#include <fmt/format.h>

namespace hexapod::daemon::service {

namespace {

// STATUS= is one line: a newline would start another assignment.
std::string one_line(std::string text) {
  for (char& c : text)
    if (c == '\n' || c == '\r') c = ' ';
  return text;
}

unsigned long long monotonic_usec() {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<unsigned long long>(ts.tv_sec) * 1000000ULL + static_cast<unsigned long long>(ts.tv_nsec) / 1000ULL;
}

}  // namespace

bool under_systemd() {
  const char* socket = std::getenv("NOTIFY_SOCKET");
  return socket != nullptr && *socket != '\0';
}

bool notify(const std::string& state) {
  if (!under_systemd()) return false;
  // unset_environment = 0: a reload later notifies again on the same socket.
  return ::sd_notify(0, state.c_str()) > 0;
}

bool ready(const std::string& status) { return notify("READY=1\nSTATUS=" + one_line(status)); }

bool reloading(const std::string& status) {
  return notify(fmt::format("RELOADING=1\nMONOTONIC_USEC={}\nSTATUS={}", monotonic_usec(), one_line(status)));
}

bool stopping(const std::string& status) { return notify("STOPPING=1\nSTATUS=" + one_line(status)); }

bool status(const std::string& status) { return notify("STATUS=" + one_line(status)); }

}  // namespace hexapod::daemon::service
