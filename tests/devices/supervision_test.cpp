// Supervision that does not depend on the estimate rate, and leg errors against the
// reference the legs actually follow (issue 24, items 6 and 13), in process on the
// simulator at wall-clock speed: a stalled leg stops every leg before the platform
// leaves its line at 1 Hz and 10 Hz as at 1 kHz; during and after a Stop the leg
// errors stay below the dynamic leg threshold, for a cam move and for a PVT move.
#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "device_test_support.hpp"

namespace hexapod::dev {
namespace {

using test::SimDevice;

// The dynamic pose thresholds of config/m3.json in protocol units (mm, deg).
std::array<double, 6> dynamic_limits() {
  const config::Thresholds& t = test::m3().dynamic_thresholds;
  return {t.pose[0], t.pose[1], t.pose[2], kin::rad_to_deg(t.pose[3]), kin::rad_to_deg(t.pose[4]),
          kin::rad_to_deg(t.pose[5])};
}

// The plant's true pose (mm, deg): what the platform did, not what the encoders say.
std::array<double, 6> truth(SimDevice& sim) {
  const Json t = sim.device->read("sim_true_position").value().value;
  std::array<double, 6> out{};
  for (int a = 0; a < 6; ++a) out[a] = t[a].get<double>();
  return out;
}

HexapodDeviceOptions at_rate(double estimate_rate_hz) {
  HexapodDeviceOptions options;
  options.estimate_rate_hz = estimate_rate_hz;
  return options;
}

// A move of z by 2.5 mm at wall-clock speed; leg 1 stalls in the cruise. The line is
// pure z, so every other axis of the true pose must stay within its dynamic threshold
// of 0 (5 % over it: one supervision period of travel, by the supervision rate's design).
void expect_stall_caught_on_the_line(double estimate_rate_hz) {
  SimDevice sim(1.0, true, {}, "", at_rate(estimate_rate_hz));
  ASSERT_TRUE(sim.device->command("MoveTo", Json{{"z", 2.5}}).ok()) << sim.device->status();
  std::this_thread::sleep_for(std::chrono::milliseconds(700));  // past the acceleration (0.45 s at 2 mm/s^2)
  ASSERT_EQ(sim.device->state(), DevState::MOVING) << sim.device->status();
  ASSERT_TRUE(sim.device->command("InjectFault", Json{{"leg", 1}, {"fault", "stall"}}).ok());
  ASSERT_EQ(sim.wait_idle(), DevState::FAULT) << sim.device->status();
  EXPECT_NE(sim.device->status().find("leg 1"), std::string::npos) << sim.device->status();
  const auto t = truth(sim);
  const auto limits = dynamic_limits();
  std::printf("%g Hz: true pose at FAULT x %.4f y %.4f z %.4f mm, theta %.1f phi %.1f psi %.1f urad\n",
              estimate_rate_hz, t[0], t[1], t[2], kin::deg_to_rad(t[3]) * 1e6, kin::deg_to_rad(t[4]) * 1e6,
              kin::deg_to_rad(t[5]) * 1e6);
  EXPECT_GT(t[2], 0.3) << "the stall came in the cruise";
  for (int a : {0, 1, 3, 4, 5})
    EXPECT_LT(std::abs(t[a]), limits[a] * 1.05)
        << kin::kAxisNames[a] << " left the straight line at " << estimate_rate_hz << " Hz: " << t[a] << " (threshold "
        << limits[a] << ")";
}

TEST(SupervisionRate, AtAnEstimateRateOf1HzAStalledLegStopsEveryLegOnTheLine) { expect_stall_caught_on_the_line(1); }
TEST(SupervisionRate, AtAnEstimateRateOf10HzAStalledLegStopsEveryLegOnTheLine) { expect_stall_caught_on_the_line(10); }

TEST(SupervisionRate, IsDerivedFromTheLegSpeedAndTheDynamicLegThresholdAndShown) {
  SimDevice sim(20.0, true, {}, "", at_rate(1));
  const Json diagnostics = sim.device->read("diagnostics").value().value;
  const Json rate = diagnostics["supervisor"]["supervision_rate_hz"];
  ASSERT_TRUE(rate.is_number()) << diagnostics.dump();
  // 0.9 mm/s over 5 % of 22 um: 818 Hz, 1.1 um of leg travel between two checks.
  const config::HexapodConfig& m3 = test::m3();
  EXPECT_NEAR(rate.get<double>(), m3.legs.max_speed / (0.05 * m3.dynamic_thresholds.leg), 1e-6);
}

// The estimate rate stays the rate of events and recorder rows: at 10 Hz a move
// supervised at the supervision rate still records about 10 rows a second.
TEST(SupervisionRate, TheRecorderKeepsTheEstimateRate) {
  SimDevice sim(1.0, true, {}, "", at_rate(10));
  ASSERT_TRUE(sim.device->command("Record", Json{{"on", true}, {"clear", true}}).ok());
  ASSERT_TRUE(sim.device->command("MoveTo", Json{{"z", 0.5}}).ok());
  ASSERT_EQ(sim.wait_idle(), DevState::ON) << sim.device->status();
  const Json r = sim.device->command("Record", Json{{"on", false}}).value();
  const double seconds = r["newest"].get<double>() - r["oldest"].get<double>();
  ASSERT_GT(seconds, 0.5);
  // Rows at 10 Hz, plus the plan's end (and a fly scan's line start): never hundreds.
  EXPECT_LT(r["rows"].get<double>(), 10 * seconds + 6) << r.dump();
}

// --- leg errors during and after a Stop ------------------------------------------

std::array<double, 6> leg_errors_um(SimDevice& sim) {
  const Json v = sim.device->read("leg_errors").value().value;
  std::array<double, 6> out{};
  for (int i = 0; i < 6; ++i) out[i] = v[i].get<double>();
  return out;
}

double worst(const std::array<double, 6>& v) {
  double w = 0;
  for (double x : v) w = std::max(w, std::abs(x));
  return w;
}

// Starts `command`, lets it run into its cruise, stops it, and reads leg_errors every
// 2 ms while the legs brake and for 0.3 s at rest: the largest |error| (um) then.
double worst_leg_error_around_a_stop(const std::string& command, const Json& argument) {
  SimDevice sim(1.0);
  auto started = sim.device->command(command, argument);
  EXPECT_TRUE(started.ok()) << (started.ok() ? "" : started.error().desc);
  std::this_thread::sleep_for(std::chrono::milliseconds(700));
  EXPECT_EQ(sim.device->state(), DevState::MOVING) << sim.device->status();
  EXPECT_TRUE(sim.device->command("Stop", nullptr).ok());
  double largest = 0;
  int during = 0;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (sim.device->state() == DevState::MOVING && std::chrono::steady_clock::now() < deadline) {
    largest = std::max(largest, worst(leg_errors_um(sim)));
    ++during;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  EXPECT_EQ(sim.device->state(), DevState::ON) << sim.device->status();
  EXPECT_GT(during, 20) << "the braking lasts a few hundred ms at 2 mm/s^2";
  for (int k = 0; k < 30; ++k) {
    largest = std::max(largest, worst(leg_errors_um(sim)));
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return largest;
}

TEST(LegErrors, DuringAndAfterAStopOfACamMoveStayBelowTheDynamicLegThreshold) {
  const double threshold_um = test::m3().dynamic_thresholds.leg * 1e3;
  const double w = worst_leg_error_around_a_stop("MoveTo", Json{{"z", 2.5}});
  std::printf("cam move: largest |leg error| around a Stop %.3f um (threshold %.1f um)\n", w, threshold_um);
  EXPECT_LT(w, threshold_um);
}

TEST(LegErrors, DuringAndAfterAStopOfAPvtMoveStayBelowTheDynamicLegThreshold) {
  const double threshold_um = test::m3().dynamic_thresholds.leg * 1e3;
  const double w = worst_leg_error_around_a_stop(
      "Trajectory", Json{{"points", Json::array({Json{{"z", 1.0}}, Json{{"z", 2.5}}})}, {"speed", 0.8}});
  std::printf("PVT move: largest |leg error| around a Stop %.3f um (threshold %.1f um)\n", w, threshold_um);
  EXPECT_LT(w, threshold_um);
}

}  // namespace
}  // namespace hexapod::dev
