#pragma once
// The M3 configuration and small helpers shared by the simulator tests.
#include <gtest/gtest.h>

#include <stdexcept>

#include "hexapod/config/hexapod_config.hpp"
#include "hexapod/sim/controller.hpp"

namespace hexapod::sim::test {

inline const config::HexapodConfig& m3() {
  static const config::HexapodConfig config = [] {
    auto loaded = config::load_hexapod_config(HEXAPOD_SOURCE_DIR "/config/m3.json");
    if (!loaded.ok()) throw std::runtime_error(loaded.error);
    return *loaded.config;
  }();
  return config;
}

inline constexpr double kStepsPerMm = 200000.0;   // spec: 5 nm per microstep
inline constexpr double kCountsPerMm = 10000.0;   // spec: 0.1 um per count
inline constexpr double kCountsPerStep = kCountsPerMm / kStepsPerMm;

// Runs until no axis of `axes` moves, at most `max_seconds` of simulated time.
inline bool run_until_idle(Controller& c, AxisMask axes, double max_seconds) {
  const auto limit = static_cast<std::int64_t>(max_seconds * Controller::kSamplesPerSecond);
  for (std::int64_t i = 0; i < limit; ++i) {
    if (!c.any_moving(axes)) return true;
    c.tick();
  }
  return !c.any_moving(axes);
}

}  // namespace hexapod::sim::test
