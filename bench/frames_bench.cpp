// Frames and Reach (docs/frames.md): the conversion between the axes and the platform
// pose that every read and every move does, and Reach, which a panel refreshes at
// 10 Hz, beside one CheckMove (the unit Reach repeats) in the same run.
#include <benchmark/benchmark.h>

#include <memory>

#include "hexapod/config/hexapod_config.hpp"
#include "hexapod/devices/hexapod_device.hpp"
#include "hexapod/devices/sim_drive.hpp"
#include "hexapod/kinematics/frames.hpp"

namespace {

using hexapod::dev::Json;
namespace kin = hexapod::kin;

const kin::Frames kFrames{kin::pose_from_mm_deg({1.5, -2.0, 0.5, 0.3, -0.2, 1.0}),
                          kin::pose_from_mm_deg({0.0, 40.0, 25.0, 0.0, 0.0, 90.0})};
const kin::Pose kPose = kin::pose_from_mm_deg({0.4, -0.3, 0.8, 0.02, -0.03, 0.05});

void BM_AxesFromPlatform(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(kin::axes_from_platform(kFrames, kPose));
}
BENCHMARK(BM_AxesFromPlatform);

void BM_PlatformFromAxes(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(kin::platform_from_axes(kFrames, kPose));
}
BENCHMARK(BM_PlatformFromAxes);

// A device on the simulator, at rest, in the frames above (the estimator's thread runs beside).
struct Device {
  // The drive keeps a reference to its configuration: it lives as long as the device.
  const hexapod::config::HexapodConfig config =
      *hexapod::config::load_hexapod_config(HEXAPOD_SOURCE_DIR "/config/m3.json").config;
  std::shared_ptr<hexapod::dev::HexapodDevice> device;
  Device() {
    hexapod::dev::SimDriveSpec spec;
    spec.start_homed = true;
    auto drive = std::make_unique<hexapod::dev::SimDrive>(config, spec);
    device = std::make_shared<hexapod::dev::HexapodDevice>(config, std::move(drive), hexapod::dev::HexapodDeviceOptions{});
    (void)device->start();
  }
  ~Device() { device->shutdown(); }
};

void BM_CheckMove(benchmark::State& state) {
  Device d;
  const Json target = {{"z", 1.0}};
  for (auto _ : state) benchmark::DoNotOptimize(d.device->command("CheckMove", target));
}
BENCHMARK(BM_CheckMove)->Unit(benchmark::kMicrosecond);

void BM_Reach(benchmark::State& state) {
  Device d;
  for (auto _ : state) benchmark::DoNotOptimize(d.device->command("Reach", nullptr));
}
BENCHMARK(BM_Reach)->Unit(benchmark::kMicrosecond);

void BM_ReachAlongADirection(benchmark::State& state) {
  Device d;
  const Json direction = {{"direction", {1, 0, 1, 0, 0, 0}}};
  for (auto _ : state) benchmark::DoNotOptimize(d.device->command("Reach", direction));
}
BENCHMARK(BM_ReachAlongADirection)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
