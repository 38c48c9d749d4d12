#pragma once
// Running the simulated clock against the wall clock, for people watching (tests
// run the clock as fast as it goes and never use this).
#include <chrono>
#include <cstdint>

namespace hexapod::sim {

class Controller;

class WallClockPacer {
 public:
  // `time_scale` simulated seconds pass per wall-clock second (1 = real time).
  explicit WallClockPacer(double time_scale = 1.0, double simulated_start = 0.0);

  // The simulated time (s) that should have been reached by now.
  double simulated_time_due() const;
  // Starts counting again from `simulated_now`, e.g. after a pause.
  void restart(double simulated_now);
  double time_scale() const { return time_scale_; }

 private:
  double time_scale_;
  double simulated_start_;
  std::chrono::steady_clock::time_point wall_start_;
};

// Advances the controller to the pacer's due time, but by at most `max_catch_up`
// simulated seconds (a stalled host does not make the plant jump). Returns the
// number of servo samples run.
std::int64_t catch_up(Controller& controller, const WallClockPacer& pacer, double max_catch_up = 0.25);

// Runs `seconds` of simulated time paced to the wall clock, sleeping in between.
void run_paced(Controller& controller, double seconds, double time_scale = 1.0);

}  // namespace hexapod::sim
