// Per-axis motor clients in process (issue 26): a HexapodDevice over the simulator
// drive, asked as the front ends ask it. Device::attribute_infos() gives each axis'
// limits as its reach from the present set point (what Reach returns) after each move,
// user-limit and pivot change, the machine range beside them in the AttributeInfo JSON;
// and two writers on two threads, 2 ms apart, make one move. The daemon-and-galil-sim
// side of the same behaviour is tests/integration/per_axis_writes_test.cpp.
#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <thread>

#include "device_test_support.hpp"
#include "hexapod/config/hexapod_config.hpp"

namespace hexapod::test {
namespace {

using dev::DevState;
using dev::Json;
using Clock = std::chrono::steady_clock;

const std::array<std::string, 6> kAxes = {"x", "y", "z", "theta", "phi", "psi"};

// M3 with legs of +-5 mm: near home the angles' reach depends on the pose (theta reaches
// +-0.907 deg at z = 0, +-0.560 deg at z = 2 mm); the axes' machine ranges stay M3's.
config::HexapodConfig short_legged_m3() {
  Json j = Json::parse(std::ifstream(HEXAPOD_SOURCE_DIR "/config/m3.json"));
  j["legs"]["stroke_min_mm"] = std::vector<double>(6, -5.0);
  j["legs"]["stroke_max_mm"] = std::vector<double>(6, 5.0);
  const auto dir = std::filesystem::path(HEXAPOD_BINARY_DIR) / "test-scratch" / "per_axis_devices";
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "m3_short_legs.json") << j.dump(2);
  auto loaded = config::load_hexapod_config(dir / "m3_short_legs.json");
  if (!loaded.ok()) throw std::runtime_error(loaded.error);
  return *loaded.config;
}

struct Rig {
  std::shared_ptr<dev::HexapodDevice> device;

  Rig(const config::HexapodConfig& config, double time_scale) {
    dev::SimDriveSpec spec;
    spec.time_scale = time_scale;
    spec.start_homed = true;
    device = std::make_shared<dev::HexapodDevice>(config, std::make_unique<dev::SimDrive>(config, spec),
                                                  dev::HexapodDeviceOptions{});
    EXPECT_TRUE(device->start().ok()) << device->status();
  }
  ~Rig() { device->shutdown(); }

  DevState wait_idle() {
    const auto deadline = Clock::now() + std::chrono::seconds(20);
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    while (device->state() == DevState::MOVING && Clock::now() < deadline)
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    return device->state();
  }
  Json value(const std::string& attr) {
    auto r = device->read(attr);
    EXPECT_TRUE(r.ok()) << attr << ": " << (r.ok() ? "" : r.error().desc);
    return r.ok() ? r.value().value : Json(nullptr);
  }
  Json set_point() {
    auto r = device->read("position");
    return r.ok() ? r.value().w_value : Json(nullptr);
  }
  int supervisor_count(const std::string& counter) {
    const Json s = value("diagnostics")["supervisor"];
    return s.contains(counter) && s[counter].is_number() ? s[counter].get<int>() : -1;
  }
  Json info_json(const std::string& axis) {
    for (const auto& info : device->attribute_infos())
      if (info.name == axis) return info.to_json();
    ADD_FAILURE() << "no attribute " << axis;
    return Json::object();
  }
};

// Each axis' attribute_infos() min_value/max_value equal Reach's interval (within a
// reading's step), and its JSON holds the machine range; theta's [min, max].
std::array<double, 2> expect_limits_are_reach(Rig& rig, const std::string& when) {
  SCOPED_TRACE(when);
  const std::array<double, 6> machine = {10, 5, 40, 2, 2, 2};               // config/m3.json (mm, deg)
  const std::array<double, 6> step = {1e-3, 1e-3, 1e-3, 1e-5, 1e-5, 1e-5};  // 1 um, ~0.2 urad
  auto reach = rig.device->command("Reach", nullptr);
  EXPECT_TRUE(reach.ok()) << (reach.ok() ? "" : reach.error().desc);
  if (!reach.ok()) return {std::nan(""), std::nan("")};
  for (int a = 0; a < 6; ++a) {
    const Json info = rig.info_json(kAxes[a]);
    const Json& interval = reach.value()[kAxes[a]];
    EXPECT_TRUE(info["min_value"].is_number() && info["max_value"].is_number()) << info.dump();
    if (!info["min_value"].is_number() || !info["max_value"].is_number()) continue;
    EXPECT_NEAR(info["min_value"].get<double>(), interval[0].get<double>(), step[a]) << kAxes[a] << " " << info.dump();
    EXPECT_NEAR(info["max_value"].get<double>(), interval[1].get<double>(), step[a]) << kAxes[a] << " " << info.dump();
    EXPECT_EQ(info.value("machine_min_value", 0.0), -machine[a]) << info.dump();
    EXPECT_EQ(info.value("machine_max_value", 0.0), machine[a]) << info.dump();
  }
  const Json theta = rig.info_json("theta");
  return {theta.value("min_value", std::nan("")), theta.value("max_value", std::nan(""))};
}

TEST(PerAxisLimits, AttributeInfosAreEachAxisReachAfterMovesUserLimitsAndPivots) {
  Rig rig(short_legged_m3(), 20.0);
  ASSERT_EQ(rig.device->state(), DevState::ON) << rig.device->status();
  const auto at_home = expect_limits_are_reach(rig, "at the start");
  EXPECT_LT(at_home[1], 1.9) << "theta's reach, not its machine range";

  ASSERT_TRUE(rig.device->write("user_limits", Json{{"x", {-1.0, 1.5}}}).ok());
  const Json x = rig.info_json("x");
  EXPECT_NEAR(x.value("min_value", 0.0), -1.0, 1e-3) << x.dump();
  EXPECT_NEAR(x.value("max_value", 0.0), 1.5, 1e-3) << x.dump();
  expect_limits_are_reach(rig, "after user_limits");
  ASSERT_TRUE(rig.device->write("user_limits", Json::object()).ok());
  expect_limits_are_reach(rig, "after user_limits were removed");

  auto moved = rig.device->command("MoveTo", Json{{"z", 2.0}});
  ASSERT_TRUE(moved.ok()) << moved.error().desc;
  ASSERT_EQ(rig.wait_idle(), DevState::ON) << rig.device->status();
  const auto at_z2 = expect_limits_are_reach(rig, "after a z move");
  EXPECT_LT(at_z2[1], at_home[1] - 0.1) << "theta's max_value followed the z move";

  // A pivot 100 mm above the plate: the same pose, other rotations, other reach.
  auto pivot = rig.device->command("SetPivot", Json{0.0, 0.0, 100.0});
  ASSERT_TRUE(pivot.ok()) << pivot.error().desc;
  const auto pivoted = expect_limits_are_reach(rig, "after SetPivot");
  EXPECT_GT(std::abs(pivoted[1] - at_z2[1]), 1e-3) << "theta's reach about the new pivot";
}

TEST(PerAxisWritesInProcess, TwoWritersTwoMillisecondsApartMakeOneMove) {
  Rig rig(m3(), 1.0);  // real time: 2 ms is 2 ms on the drive's clock too
  ASSERT_EQ(rig.device->state(), DevState::ON) << rig.device->status();
  const std::array<double, 6> tolerance = {1e-3, 1e-3, 1e-3, 5.73e-5, 2.87e-5, 2.87e-5};  // static thresholds
  // A try whose second write did not begin 2 to 4 ms after the first (a thread
  // descheduled on a loaded machine) proves nothing and is made again to a new target.
  for (int attempt = 0; attempt < 8; ++attempt) {
    std::array<double, 6> target = rig.set_point().get<std::array<double, 6>>();
    target[0] = 0.3 + 0.1 * attempt;
    target[1] = 0.2 + 0.1 * attempt;
    const int moves = rig.supervisor_count("moves");
    const int retargets = rig.supervisor_count("retargets");
    dev::Status x_written = dev::Done{}, y_written = dev::Done{};
    std::atomic<Clock::rep> x_at{0};
    Clock::time_point y_at;
    std::thread x_motor([&] {
      x_at = Clock::now().time_since_epoch().count();
      x_written = rig.device->write("x", target[0]);
    });
    std::thread y_motor([&] {
      while (x_at.load() == 0) {
      }
      const Clock::time_point x_time{Clock::duration(x_at.load())};
      while (Clock::now() < x_time + std::chrono::milliseconds(2)) {
      }
      y_at = Clock::now();
      y_written = rig.device->write("y", target[1]);
    });
    x_motor.join();
    y_motor.join();
    ASSERT_TRUE(x_written.ok()) << x_written.error().desc;
    ASSERT_TRUE(y_written.ok()) << y_written.error().desc;
    ASSERT_EQ(rig.wait_idle(), DevState::ON) << rig.device->status();
    const double gap_ms =
        std::chrono::duration<double, std::milli>(y_at - Clock::time_point(Clock::duration(x_at.load()))).count();
    if (gap_ms > 4.0) {
      std::printf("[ retry    ] y was written %.2f ms after x, not 2: again\n", gap_ms);
      continue;
    }
    EXPECT_EQ(rig.supervisor_count("moves"), moves + 1) << "one move";
    EXPECT_EQ(rig.supervisor_count("retargets"), retargets) << "y joined x's move: no retarget";
    const Json truth = rig.value("sim_true_position");
    for (int a = 0; a < 6; ++a) EXPECT_NEAR(truth[a].get<double>(), target[a], tolerance[a]) << kAxes[a];
    return;
  }
  FAIL() << "in 8 tries y was never written within 4 ms of x: the machine is too loaded to judge";
}

}  // namespace
}  // namespace hexapod::test
