#pragma once
// The simulator drive on a clock the test turns by hand (s of simulated time), started
// homed, configured and active: for tests of what a drive reports as time passes.
#include <gtest/gtest.h>

#include "../kinematics/test_support.hpp"
#include "hexapod/devices/sim_drive.hpp"

namespace hexapod::test {

struct ManualClockDrive {
  double now = 0;  // s, simulated time the host reads at
  dev::SimDrive drive;
  ManualClockDrive() : ManualClockDrive(m3(), home_spec()) {}
  // Another hexapod (which must outlive the drive) or another start (not homed, elsewhere).
  ManualClockDrive(const config::HexapodConfig& config, dev::SimDriveSpec spec)
      : drive(config, spec, [this] { return now; }) {
    EXPECT_TRUE(drive.configure(config).ok());
    EXPECT_TRUE(drive.activate().ok());
  }
  static dev::SimDriveSpec home_spec() {
    dev::SimDriveSpec spec;
    spec.start_homed = true;
    return spec;
  }
  dev::LegReadings read() {
    dev::LegReadings r;
    EXPECT_TRUE(drive.read(r).ok());
    return r;
  }
};

}  // namespace hexapod::test
