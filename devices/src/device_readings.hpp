#pragma once
// What the hexapod device's readings report and how good they are: an axis on the
// decimal grid just finer than a tenth of its resolution (0.1 um, 1e-6 deg on the M3:
// finer digits are below anything the axis resolves, and a value typed by a user stays
// as typed), a leg to one encoder count; and each reading's quality.
#include <optional>

#include "device_values.hpp"
#include "hexapod/config/hexapod_config.hpp"
#include "hexapod/devices/data_recorder.hpp"
#include "set_point.hpp"

namespace hexapod::dev {

struct DeviceParts;

// An axis's quality bands (internal units): WARNING in the last 5 % of the range, as
// an operator wants before a limit; ALARM only beyond the static threshold past the
// limit, since a pose at its limit ends anywhere within that threshold of it.
struct AxisBands {
  double min_warning, max_warning, min_alarm, max_alarm;
};

class Readout {
 public:
  explicit Readout(const config::HexapodConfig& config) : config_(config) {}
  // An axis value (internal units) as reported.
  double axis(int a, double axis_value) const;
  // A platform pose (about the pivot) as the six axes report it, in the user frame.
  Json pose(const SetPoint& place, const Pose& about_pivot) const;
  // A platform pose (about the pivot) as T_MP, as machine_position reads it.
  Json machine_pose(const SetPoint& place, const Pose& about_pivot) const;
  Json legs(const LegVector& v) const;
  // A recorder row as RecordedData returns it (recorder_columns()).
  Json recorder_row(const RecorderRow& r) const;
  // `tolerance`: the static thresholds (internal units).
  AxisBands bands(int a, const PoseVector& tolerance) const;

 private:
  const config::HexapodConfig& config_;
};

// With the device mutex held:
// A reading's time and nothing else: the estimate's time, or now before the first.
AttributeReading reading(const DeviceParts& d);
// A drive that cannot be read leaves the last real values, marked INVALID: never a
// guess. Positions are unknown too while the platform is not homed (the encoders count
// from wherever they were at power-up): unknown means INVALID, never a plausible number.
bool positions_unknown(const DeviceParts& d);
Quality quality_of_estimate(const DeviceParts& d);
// An axis's quality: its machine bands (about the pivot, the platform's side), and
// ALARM outside the user limits (user frame) by more than the static threshold, as a
// pose at a limit ends anywhere within that threshold of it.
Quality axis_quality(const DeviceParts& d, int a);
// Whether axis a (0..5) changes along the present path (the `moving` reading).
bool axis_moving(const DeviceParts& d, int a);
// `position`'s quality: the worst of its axes'.
Quality position_quality(const DeviceParts& d);
AttributeReading legs_reading(const DeviceParts& d, Json value);
AxisBands bands(const DeviceParts& d, int a);
// Why the platform's place is not known well enough to answer Reach or store it as a
// position, in the words a move's refusal uses; nothing when it is. (A move in
// progress is no reason: its set point is its target.)
std::optional<Error> place_refusal(const DeviceParts& d);
// Whether the platform's place is known: the user-limit checks of a frame or limit
// write judge it (a platform not homed is nowhere yet).
bool place_known(const DeviceParts& d);

}  // namespace hexapod::dev
