// The controller's ECAM memory on its own: where a slave stands for a master
// position, uniform and widened segments, master cycles; no plant, no time.
#include <gtest/gtest.h>

#include "hexapod/sim/cam_memory.hpp"

namespace hexapod::sim {
namespace {

CamMemory three_points_on_m(std::int64_t interval) {
  CamMemory cam;
  cam.master = kAxisM;
  cam.interval = interval;
  cam.set_point(0, kAxisA, 0);
  cam.set_point(1, kAxisA, 800);
  cam.set_point(2, kAxisA, 1000);
  return cam;
}

TEST(CamMemory, UnsetPointsAndAxesOutsideTheTableReadNothing) {
  const CamMemory cam = three_points_on_m(100);
  EXPECT_EQ(cam.point(1, kAxisA), 800);
  EXPECT_FALSE(cam.point(1, kAxisB).has_value());
  EXPECT_FALSE(cam.point(CamMemory::kTablePoints, kAxisA).has_value());
  EXPECT_FALSE(cam.point(0, kAxisM).has_value());
}

TEST(CamMemory, SlaveIsLinearBetweenPointsAndHoldsTheEndsOutside) {
  const CamMemory cam = three_points_on_m(100);
  EXPECT_EQ(cam.last_index(), 2);
  EXPECT_DOUBLE_EQ(cam.point_master(2), 200);
  EXPECT_DOUBLE_EQ(cam.slave_target(kAxisA, 50), 400);
  EXPECT_DOUBLE_EQ(cam.slave_target(kAxisA, 150), 900);
  EXPECT_DOUBLE_EQ(cam.slave_target(kAxisA, -10), 0);     // before point 0
  EXPECT_DOUBLE_EQ(cam.slave_target(kAxisA, 500), 1000);  // past the last point
  EXPECT_DOUBLE_EQ(cam.slave_target(kAxisB, 50), 0);      // no points: 0
}

TEST(CamMemory, NoIntervalMeansNoMotion) {
  const CamMemory cam = three_points_on_m(0);
  EXPECT_DOUBLE_EQ(cam.slave_target(kAxisA, 150), 0);
}

TEST(CamMemory, StartShiftsTheTableAlongTheMaster) {
  CamMemory cam = three_points_on_m(100);
  cam.start = 1000;
  cam.shape_changed();
  EXPECT_DOUBLE_EQ(cam.point_master(0), 1000);
  EXPECT_DOUBLE_EQ(cam.slave_target(kAxisA, 1050), 400);
}

TEST(CamMemory, AMasterCycleAddsTheSlaveChangePerCycle) {
  CamMemory cam = three_points_on_m(100);
  cam.cycle[kAxisM] = 200;
  cam.cycle[kAxisA] = 1000;
  cam.shape_changed();
  EXPECT_DOUBLE_EQ(cam.slave_target(kAxisA, 250), 1400);  // second cycle
  EXPECT_DOUBLE_EQ(cam.slave_target(kAxisA, -50), -100);  // previous cycle: 900 - 1000
}

TEST(CamMemory, WidenedSegmentsAreWalked) {
  CamMemory cam = three_points_on_m(100);
  cam.widen(0, 300);  // point 1 at master 300, point 2 at 400
  EXPECT_DOUBLE_EQ(cam.point_master(1), 300);
  EXPECT_DOUBLE_EQ(cam.point_master(2), 400);
  EXPECT_DOUBLE_EQ(cam.slave_target(kAxisA, 150), 400);
  EXPECT_DOUBLE_EQ(cam.slave_target(kAxisA, 350), 900);
}

TEST(CamMemory, ACycleDecidesTheLastPoint) {
  CamMemory cam = three_points_on_m(100);
  cam.set_point(3, kAxisA, 5000);  // beyond one cycle of 200: not part of the cam
  cam.cycle[kAxisM] = 200;
  cam.shape_changed();
  EXPECT_EQ(cam.last_index(), 2);
}

}  // namespace
}  // namespace hexapod::sim
