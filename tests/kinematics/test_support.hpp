#pragma once
// Loads the thesis' hexapod for tests; fails the test when config/m3.json is bad.
#include <gtest/gtest.h>

#include "hexapod/config/hexapod_config.hpp"

namespace hexapod::test {

inline const config::HexapodConfig& m3() {
  static const config::HexapodConfig config = [] {
    auto loaded = config::load_hexapod_config(HEXAPOD_SOURCE_DIR "/config/m3.json");
    if (!loaded.ok()) throw std::runtime_error(loaded.error);
    return *loaded.config;
  }();
  return config;
}

}  // namespace hexapod::test
