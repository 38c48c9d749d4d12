#pragma once
// Helpers the controller model's files share (private to sim/src).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "hexapod/sim/controller.hpp"

namespace hexapod::sim::controller_detail {

inline constexpr double kDt = Controller::kSamplePeriod;

inline Status fail(GalilError error) { return Status{error}; }

inline int sign_of(double value) { return value > 0 ? 1 : (value < 0 ? -1 : 0); }

inline std::int32_t clamp_i32(std::int64_t value) {
  return static_cast<std::int32_t>(std::clamp<std::int64_t>(value, std::numeric_limits<std::int32_t>::min(),
                                                             std::numeric_limits<std::int32_t>::max()));
}

inline bool in_range(double value, double low, double high) { return std::isfinite(value) && value >= low && value <= high; }

}  // namespace hexapod::sim::controller_detail
