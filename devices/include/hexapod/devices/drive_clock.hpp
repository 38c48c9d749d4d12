#pragma once
// How fast the drive's clock runs against the wall clock. An emulator at a time scale
// (galil-sim --time-scale 20) runs its controller clock 20 times faster than the host's:
// a move's planned duration, in controller time, is then said in wall-clock time too.
// Called, as the supervisor is, with the device's mutex held.
#include <limits>
#include <string>

namespace hexapod::dev {

class DriveClock {
 public:
  // One sample of both clocks (s): the drive's (LegReadings::time) and the wall
  // clock's (Estimate::wall_time). Either running backwards starts the count again.
  void note(double drive_time, double wall_time);
  // Drive seconds per wall-clock second, a smoothed mean; NaN until measured.
  double rate() const { return rate_; }
  // "4.820 s", or "4.820 s of controller time (0.241 s wall-clock at x20)" when the
  // drive's clock does not run at wall-clock speed.
  std::string duration_text(double drive_seconds) const;

 private:
  double rate_ = std::numeric_limits<double>::quiet_NaN();
  double drive_ = 0, wall_ = 0;  // s, the last pair sampled (wall 0: none yet)
};

}  // namespace hexapod::dev
