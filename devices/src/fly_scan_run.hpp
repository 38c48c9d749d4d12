#pragma once
// A fly scan of the hexapod device (docs/fly-scans.md): the move to the run-up start
// (the approach), the line at constant speed with the drive's triggers, and the result
// (per trigger its time and the pose then, from the recorder). A plain part, called
// with the device mutex held; its functions take the device's other parts.
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "command_args.hpp"
#include "hexapod/motion/fly_scan.hpp"

namespace hexapod::dev {

struct DeviceParts;

class FlyScanRun {
 public:
  bool running() const { return run_.has_value(); }
  // The `fly_scan` attribute: the running or last scan: state, triggers, run-up.
  const Json& result() const { return result_; }
  // A Stop or Abort (`by`) during the scan.
  void interrupt(const char* by) {
    if (run_) run_->interrupted = by;
  }

  // FlyScan: plans the whole scan before anything moves, then starts the approach.
  Result<Json> start(DeviceParts& d, const FlyScanArgs& args);
  // Each cycle (not while a Stop is on its way): the line after the approach, the
  // progress, the result once the line ends.
  void step(DeviceParts& d);
  // The link to the controller was lost while the scan ran (`cause`): it fails now,
  // with the triggers the last reading shows fired. Called before the supervisor
  // forgets the line.
  void fail_on_lost_link(DeviceParts& d, const std::string& cause);
  // After a failure on a lost link, the first reading: the edges the controller fired.
  bool amend_pending() const { return lost_.has_value(); }
  void amend_lost(DeviceParts& d);

 private:
  struct Run {
    enum class Stage { approach, line };
    Stage stage = Stage::approach;
    motion::FlyScanRequest request;      // first, last, intervals, interval_s (about the pivot)
    motion::FlyScanPlan planned;         // as planned before anything moved (run-up start, triggers)
    std::vector<double> trigger_times;   // s, plan times of the line as started
    TriggerPlan output;                  // the trigger output's number and pulse width
    Json axes = Json::object();          // as asked: {axis: [start, end]} (protocol units)
    double line_started = kNaN;          // s, drive time when the line move began
    std::shared_ptr<const motion::MovePlan> line_plan;  // the line as started (its reference poses)
    std::uint64_t line_plan_serial = 0;  // its number: the recorder's rows of it
    std::size_t announced = 0;           // triggers the status text has counted
    std::optional<std::string> interrupted;  // Stop or Abort during the scan
  };

  enum class Outcome { done, stopped, failed };
  static const char* to_string(Outcome outcome);
  void start_line(DeviceParts& d);
  // The scan's result: per trigger the time the drive fired it and the estimate then.
  // `known`: the edges known to have fired when the drive cannot be asked (a lost link).
  void end(DeviceParts& d, Outcome outcome, const std::string& why,
           const std::optional<std::vector<double>>& known = std::nullopt);
  Json rows(const DeviceParts& d, const Run& f, const std::vector<double>& edges, std::size_t& missing) const;
  std::string progress(const DeviceParts& d, const Run& f, std::size_t fired) const;

  std::optional<Run> run_;
  Json result_ = Json::object();  // the running or last scan: state, triggers, run-up
  std::optional<Run> lost_;       // failed on a lost link: its edges are read once the drive answers
};

}  // namespace hexapod::dev
