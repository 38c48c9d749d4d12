#pragma once
// The axes' limits as the front ends publish them (Tango's min_value and max_value, the
// Python client's limits): each axis' reachable interval from the set point with the
// other five where they are, as Reach computes it (user frame, user limits included).
// Acquaman asked for this after every move, because each axis' range depends on the
// others. Recomputed at rest when the set point, the frames or the user limits changed;
// during a move the limits of its start stay published. Under the device mutex.
#include <array>
#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "hexapod/devices/device.hpp"
#include "hexapod/kinematics/pose.hpp"

namespace hexapod::dev {

struct DeviceParts;

class PublishedLimits {
 public:
  using Interval = std::optional<std::pair<double, double>>;  // mm or deg
  // At rest, after what they depend on changed: recomputed. Whether they changed.
  bool refresh(const DeviceParts& d);
  const std::array<Interval, 6>& intervals() const { return intervals_; }
  // The six axes' infos (ranges already in the user frame) with these limits as their
  // min_value and max_value, and the static range as machine_min_value/machine_max_value.
  void apply(std::vector<AttributeInfo>& infos) const;

 private:
  // What they were computed from: compared each worker cycle, so compared cheaply.
  struct Basis {
    kin::PoseVector set_point = kin::PoseVector::Constant(std::nan(""));  // about the pivot, mm and rad
    std::uint64_t frames_epoch = 0;
    Json user_limits;
  };
  Basis basis_;
  std::array<Interval, 6> intervals_{};
};

}  // namespace hexapod::dev
