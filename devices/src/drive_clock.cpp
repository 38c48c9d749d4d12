#include "hexapod/devices/drive_clock.hpp"

#include <fmt/format.h>

#include <cmath>

namespace hexapod::dev {

void DriveClock::note(double drive_time, double wall_time) {
  constexpr double kSamplePeriod = 0.2;  // s of wall-clock time between samples of the rate
  if (wall_ == 0 || wall_time < wall_ || drive_time < drive_) {
    wall_ = wall_time;
    drive_ = drive_time;
    return;
  }
  if (wall_time - wall_ < kSamplePeriod) return;
  const double rate = (drive_time - drive_) / (wall_time - wall_);
  rate_ = std::isnan(rate_) ? rate : 0.7 * rate_ + 0.3 * rate;
  wall_ = wall_time;
  drive_ = drive_time;
}

std::string DriveClock::duration_text(double drive_seconds) const {
  // Within 10 % of wall-clock speed (a loaded host, a late sample) it is wall-clock.
  if (std::isnan(rate_) || rate_ <= 0 || std::abs(rate_ - 1.0) < 0.1) return fmt::format("{:.3f} s", drive_seconds);
  return fmt::format("{:.3f} s of controller time ({:.3f} s wall-clock at x{:.3g})", drive_seconds,
                     drive_seconds / rate_, rate_);
}

}  // namespace hexapod::dev
