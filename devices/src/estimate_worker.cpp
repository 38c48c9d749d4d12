#include "estimate_worker.hpp"

#include <algorithm>

namespace hexapod::dev {

void EstimateWorker::start() {
  if (running_.exchange(true)) return;
  thread_ = std::thread([this] { run(); });
}

bool EstimateWorker::request_stop() {
  bool was = false;
  {
    // Under the wake mutex: a worker between its check of `running_` and its wait
    // would otherwise miss the notification and sleep a whole period.
    std::lock_guard lock(wake_mutex_);
    was = running_.exchange(false);
  }
  wake_.notify_all();
  return was;
}

void EstimateWorker::join() {
  if (thread_.joinable() && thread_.get_id() != std::this_thread::get_id()) thread_.join();
}

void EstimateWorker::supervise(bool moving, double supervision_rate_hz) {
  supervision_rate_hz_.store(supervision_rate_hz);
  if (!moving) {
    supervising_.store(false);
    return;
  }
  if (supervising_.exchange(true)) return;
  std::lock_guard lock(wake_mutex_);
  wake_.notify_all();
}

// Reads and supervises at the supervision rate while anything moves, whatever the
// estimate rate (a leg that stops following its motor is caught within a fraction of
// the dynamic threshold, not after a second of travel at 1 Hz), and at the estimate
// rate at rest; the recorder's rows and the update events follow the estimate rate.
void EstimateWorker::run() {
  const auto period_of = [](double hz) {
    return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / std::max(1.0, hz)));
  };
  const auto estimate_period = period_of(estimate_rate_hz_);
  auto next_estimate = Clock::now() + estimate_period;
  auto last_cycle = Clock::now();
  while (running_.load()) {
    {
      std::unique_lock lock(wake_mutex_);
      for (;;) {
        // A move begun meanwhile (supervise) wakes the worker: its next cycle is then
        // one supervision period after the last.
        const auto due = supervising_.load()
                             ? std::min(next_estimate, last_cycle + period_of(supervision_rate_hz_.load()))
                             : next_estimate;
        if (!running_.load() || Clock::now() >= due) break;
        wake_.wait_until(lock, due);
      }
    }
    if (!running_.load()) break;
    last_cycle = Clock::now();
    const bool publish = last_cycle >= next_estimate;
    if (publish) {
      next_estimate += estimate_period;
      if (last_cycle > next_estimate + 10 * estimate_period) next_estimate = last_cycle + estimate_period;  // no burst after a stall
    }
    cycle_(publish);
  }
}

}  // namespace hexapod::dev
