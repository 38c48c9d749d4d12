#pragma once
// The hexapod device's data recorder (PI's DRC/DRR?): a ring of estimate rows, on while
// Record says so or a fly scan runs, and the rows as RecordedData returns them.
#include <cstddef>
#include <optional>

#include "command_args.hpp"
#include "hexapod/devices/data_recorder.hpp"

namespace hexapod::dev {

struct DeviceParts;
class Readout;

class MotionRecorder {
 public:
  MotionRecorder(std::size_t capacity, double rate_hz) : ring_(capacity), rate_hz_(rate_hz) {}

  DataRecorder& ring() { return ring_; }
  const DataRecorder& ring() const { return ring_; }
  bool recording() const { return recording_; }

  // The `recorder` attribute: on, rows, capacity, seconds, oldest and newest.
  Json status_json(bool fly_scan) const;
  // Record: clears and/or switches recording; the status after.
  Json record(const RecordArgs& args, bool fly_scan);
  // RecordedData: at most kMaxRows rows of the query, `next` where to go on.
  Json recorded(const RecorderQuery& query, const Readout& readout) const;
  static constexpr std::size_t kMaxRows = 20000;
  static Json columns();

 private:
  DataRecorder ring_;
  double rate_hz_;          // Hz, the estimate rate: rows per second
  bool recording_ = false;  // Record on: every estimate is recorded (a fly scan records itself)
};

// With the device mutex held: the estimate's row for the recorder, when it records.
std::optional<RecorderRow> row_now(const DeviceParts& d);
// The estimate as a row at `plan_time` (-1: no plan runs) of the running plan, whose
// reference pose then is `reference` (none: the set pose).
RecorderRow make_row(const DeviceParts& d, double plan_time, const std::optional<Pose>& reference);

}  // namespace hexapod::dev
