#pragma once
// The hexapod device's forward-kinematics worker: a thread that runs the device's
// cycle (read the drive, solve the pose, supervise, publish) at the estimate rate at
// rest and at the supervision rate while anything moves, and the estimate it leaves.
// The thread and its wake-up are this part's own (its mutex, `wake_mutex_`, is never
// held while the device mutex is taken); the estimate is the device mutex's.
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <thread>

#include "hexapod/devices/estimator.hpp"

namespace hexapod::dev {

// The latest estimate and what is known of it; under the device mutex.
struct LatestEstimate {
  Estimate estimate;
  EstimatorStats stats;
  bool have = false;   // an estimate was published
  bool stale = false;  // the last drive read failed: readings show the last good values, INVALID
  // Counts Init and Reset (the device's `recoveries`) when this estimate's read began.
  std::uint64_t recoveries_at = 0;
  bool valid() const { return have && estimate.valid(); }
};

class EstimateWorker {
 public:
  using Clock = std::chrono::steady_clock;
  // `cycle(publish)`: one cycle of the device; `publish` when an estimate period is due.
  EstimateWorker(double estimate_rate_hz, std::function<void(bool publish)> cycle)
      : estimate_rate_hz_(estimate_rate_hz), cycle_(std::move(cycle)) {}
  ~EstimateWorker() {
    request_stop();
    join();
  }
  EstimateWorker(const EstimateWorker&) = delete;
  EstimateWorker& operator=(const EstimateWorker&) = delete;

  void start();
  // Tells the thread to end; it does within one wake-up, not one period later.
  // Whether it was running (false: stopped already).
  bool request_stop();
  void join();
  bool running() const { return running_.load(); }

  // Whether anything moves (a move, a Stop braking, a fly scan, a leg moving): the
  // worker then cycles at `supervision_rate_hz`; a change to moving wakes it at once.
  void supervise(bool moving, double supervision_rate_hz);

 private:
  void run();

  const double estimate_rate_hz_;  // Hz
  std::function<void(bool)> cycle_;
  std::thread thread_;
  std::atomic<bool> running_{false};
  std::mutex wake_mutex_;  // with wake_: the worker's sleep; taken alone
  std::condition_variable wake_;
  std::atomic<bool> supervising_{false};
  std::atomic<double> supervision_rate_hz_{1000};  // Hz, the supervisor's, as of the last cycle
};

}  // namespace hexapod::dev
