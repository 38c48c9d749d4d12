#include "hexapod/sim/pacing.hpp"

#include <algorithm>
#include <cmath>
#include <thread>

#include "hexapod/sim/controller.hpp"

namespace hexapod::sim {

WallClockPacer::WallClockPacer(double time_scale, double simulated_start)
    : time_scale_(time_scale > 0 ? time_scale : 1.0),
      simulated_start_(simulated_start),
      wall_start_(std::chrono::steady_clock::now()) {}

double WallClockPacer::simulated_time_due() const {
  const std::chrono::duration<double> wall = std::chrono::steady_clock::now() - wall_start_;
  return simulated_start_ + wall.count() * time_scale_;
}

void WallClockPacer::restart(double simulated_now) {
  simulated_start_ = simulated_now;
  wall_start_ = std::chrono::steady_clock::now();
}

std::int64_t catch_up(Controller& controller, const WallClockPacer& pacer, double max_catch_up) {
  const double behind = std::min(pacer.simulated_time_due() - controller.time(), max_catch_up);
  if (behind <= 0) return 0;
  const auto samples = static_cast<std::int64_t>(std::floor(behind * Controller::kSamplesPerSecond));
  controller.advance_samples(samples);
  return samples;
}

void run_paced(Controller& controller, double seconds, double time_scale) {
  const double end = controller.time() + seconds;
  WallClockPacer pacer(time_scale, controller.time());
  while (controller.time() + 0.5 * Controller::kSamplePeriod < end) {
    const double due = std::min(pacer.simulated_time_due(), end);
    const auto samples = static_cast<std::int64_t>(std::floor((due - controller.time()) * Controller::kSamplesPerSecond + 1e-9));
    if (samples > 0) controller.advance_samples(samples);
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
}

}  // namespace hexapod::sim
