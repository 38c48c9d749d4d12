// The axes' static ranges and bands that the device reports (AttributeInfo's
// machine_min_value/machine_max_value and bands, the JSON port's info) follow the frames:
// in the user frame where an axis follows one machine axis, none where it does not
// (issue 24, item 10). Their min_value/max_value are what is reachable from the set
// point (issue 26), inside the static range where there is one. Checked against
// what CheckMove accepts: just inside a reported bound no axis range is broken, just
// outside the machine's axis range is.
#include <gtest/gtest.h>

#include "device_test_support.hpp"

namespace hexapod::dev {
namespace {

using test::SimDevice;

AttributeInfo info_of(SimDevice& sim, const std::string& name) {
  for (const auto& info : sim.device->attribute_infos())
    if (info.name == name) return info;
  ADD_FAILURE() << "no attribute " << name;
  return {};
}

void write_frame(SimDevice& sim, const std::string& frame, const std::vector<double>& value) {
  const Status s = sim.device->write(frame, Json(value));
  ASSERT_TRUE(s.ok()) << frame << ": " << s.error().desc;
}

// The axis-range reasons CheckMove gives for one axis at `value` (the others at their set point).
std::vector<std::string> range_reasons(SimDevice& sim, const std::string& axis, double value) {
  auto r = sim.device->command("CheckMove", Json{{axis, value}});
  EXPECT_TRUE(r.ok()) << r.error().desc;
  std::vector<std::string> out;
  if (!r.ok()) return out;
  for (const auto& reason : r.value()["reasons"]) {
    const std::string text = reason.get<std::string>();
    if (text.find("maximum") != std::string::npos || text.find("minimum") != std::string::npos)
      if (text.find("stroke") == std::string::npos) out.push_back(text);
  }
  return out;
}

void expect_range(SimDevice& sim, const std::string& axis, double min, double max) {
  const AttributeInfo info = info_of(sim, axis);
  ASSERT_TRUE(info.machine_min_value && info.machine_max_value) << axis << " has no range";
  EXPECT_DOUBLE_EQ(*info.machine_min_value, min) << axis;
  EXPECT_DOUBLE_EQ(*info.machine_max_value, max) << axis;
  ASSERT_TRUE(info.min_value && info.max_value) << axis << " has no reachable interval";
  EXPECT_TRUE(min <= *info.min_value && *info.max_value <= max) << axis << ": the reach lies inside the range";
  ASSERT_TRUE(info.min_warning && info.max_warning && info.min_alarm && info.max_alarm) << axis;
  EXPECT_TRUE(*info.min_alarm < min && min < *info.min_warning && *info.max_warning < max && max < *info.max_alarm)
      << axis;
  const double margin = 1e-3 * (max - min);
  EXPECT_TRUE(range_reasons(sim, axis, min + margin).empty()) << axis << " just inside its minimum";
  EXPECT_TRUE(range_reasons(sim, axis, max - margin).empty()) << axis << " just inside its maximum";
  EXPECT_FALSE(range_reasons(sim, axis, min - margin).empty()) << axis << " just below its minimum";
  EXPECT_FALSE(range_reasons(sim, axis, max + margin).empty()) << axis << " just above its maximum";
}

void expect_no_range(SimDevice& sim, const std::string& axis) {
  const AttributeInfo info = info_of(sim, axis);
  EXPECT_FALSE(info.machine_min_value || info.machine_max_value || info.min_warning || info.max_warning ||
               info.min_alarm || info.max_alarm)
      << axis << " should have no range of its own";
  EXPECT_TRUE(info.min_value && info.max_value) << axis << ": what is reachable from the set point is known still";
}

TEST(FrameRanges, TheMachinesInTheMachineFrame) {
  SimDevice sim;
  expect_range(sim, "x", -10, 10);
  expect_range(sim, "z", -40, 40);
  expect_range(sim, "psi", -2, 2);
}

TEST(FrameRanges, AQuarterTurnAboutZSwapsXAndYAndShiftsPsi) {
  SimDevice sim;
  write_frame(sim, "user_frame", {0, 0, 0, 0, 0, 90});
  expect_range(sim, "x", -5, 5);    // user x is machine y
  expect_range(sim, "y", -10, 10);  // user y is machine -x
  expect_range(sim, "z", -40, 40);
  expect_range(sim, "theta", -2, 2);
  expect_range(sim, "psi", -92, -88);
}

TEST(FrameRanges, AShiftedAndTurnedObjectFrameShiftsZAndPhi) {
  SimDevice sim;
  write_frame(sim, "user_frame", {0, 0, 0, 0, 0, 0});
  write_frame(sim, "object_frame", {0, 0, 45, 0, 10, 0});
  expect_range(sim, "z", 5, 85);
  expect_range(sim, "phi", 8, 12);
  expect_range(sim, "psi", -2, 2);
}

TEST(FrameRanges, AxesThatMixMachineAxesHaveNone) {
  SimDevice sim;
  write_frame(sim, "user_frame", {0, 0, 0, 0, 0, 30});
  expect_no_range(sim, "x");
  expect_no_range(sim, "y");
  expect_range(sim, "z", -40, 40);
  expect_range(sim, "psi", -32, -28);
  write_frame(sim, "user_frame", {0, 0, 0, 5, 0, 0});  // tilted about y: x and z mix, and the angles
  expect_no_range(sim, "x");
  expect_range(sim, "y", -5, 5);
  expect_no_range(sim, "z");
  for (const char* angle : {"theta", "phi", "psi"}) expect_no_range(sim, angle);
  write_frame(sim, "user_frame", {0, 0, 0, 0, 0, 179});  // psi -181..-177 would wrap at 180
  expect_no_range(sim, "psi");
  write_frame(sim, "user_frame", {0, 0, 0, 0, 0, 0});
  expect_range(sim, "x", -10, 10);
  expect_range(sim, "psi", -2, 2);
}

}  // namespace
}  // namespace hexapod::dev
