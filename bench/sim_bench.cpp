// How fast the simulated M3 runs: one servo sample (1/1024 s of controller time) of
// the controller model with six legs moving, the true pose, and emulator commands.
#include <benchmark/benchmark.h>

#include <stdexcept>

#include "hexapod/config/hexapod_config.hpp"
#include "hexapod/sim/galil_emulator.hpp"

namespace {

using namespace hexapod;

const config::HexapodConfig& m3() {
  static const config::HexapodConfig config = [] {
    auto loaded = config::load_hexapod_config(HEXAPOD_SOURCE_DIR "/config/m3.json");
    if (!loaded.ok()) throw std::runtime_error(loaded.error);
    return *loaded.config;
  }();
  return config;
}

// One sample with six legs jogging (profiles, steps, plant, switches, OE checks).
void BM_ControllerSampleSixLegsJogging(benchmark::State& state) {
  sim::Controller c{sim::Plant(m3())};
  for (int a = 0; a < 6; ++a) {
    (void)c.set_off_on_error(a, true);
    (void)c.jog(a, a % 2 ? 1000 : -1000);
  }
  (void)c.begin(sim::kLegAxes);
  for (auto _ : state) c.tick();
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_ControllerSampleSixLegsJogging);

// One sample with six legs following a 256-segment cam (the daemon's move).
void BM_ControllerSampleEcam(benchmark::State& state) {
  sim::Controller c{sim::Plant(m3())};
  sim::CamTable table;
  table.interval = 1000;
  table.master_cycle = 256000;  // EB1 modularizes the master to it (Galil, EM/EB)
  for (int i = 0; i <= 256; ++i) {
    std::array<std::int64_t, sim::kRealAxes> row{};
    for (int a = 0; a < 6; ++a) row[static_cast<std::size_t>(a)] = i * 100 * (a + 1);
    table.points.push_back(row);
  }
  (void)c.load_cam(table);
  for (int a = 0; a < 6; ++a) (void)c.cam_engage(a, 0);
  (void)c.set_speed(sim::kAxisM, 1000);
  (void)c.position_absolute(sim::kAxisM, 256000);
  (void)c.begin(sim::axis_bit(sim::kAxisM));
  for (auto _ : state) c.tick();
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_ControllerSampleEcam);

// The plant's truth: forward kinematics of the true legs after one sample of motion.
void BM_PlantTruePose(benchmark::State& state) {
  sim::Plant plant(m3());
  std::array<std::int64_t, sim::kLegs> steps{1, -1, 1, -1, 1, -1};
  for (auto _ : state) {
    plant.tick(steps, sim::Controller::kSamplePeriod);
    benchmark::DoNotOptimize(plant.true_pose());
  }
}
BENCHMARK(BM_PlantTruePose);

// A compound readback a driver polls: TP and TD of six axes, then SC.
void BM_EmulatorReadback(benchmark::State& state) {
  sim::GalilEmulator emulator{sim::Controller{sim::Plant(m3())}};
  const int handle = *emulator.open_handle();
  for (auto _ : state) benchmark::DoNotOptimize(emulator.receive(handle, "TP ABCDEF;TD ABCDEF;SC ABCDEF\r"));
}
BENCHMARK(BM_EmulatorReadback);

// QR: the 370-byte record.
void BM_EmulatorQr(benchmark::State& state) {
  sim::GalilEmulator emulator{sim::Controller{sim::Plant(m3())}};
  const int handle = *emulator.open_handle();
  for (auto _ : state) benchmark::DoNotOptimize(emulator.receive(handle, "QR\r"));
}
BENCHMARK(BM_EmulatorQr);

// One ET line (a cam table point for six legs), as a daemon uploads 257 of them.
void BM_EmulatorTablePoint(benchmark::State& state) {
  sim::GalilEmulator emulator{sim::Controller{sim::Plant(m3())}};
  const int handle = *emulator.open_handle();
  for (auto _ : state) {
    benchmark::DoNotOptimize(emulator.receive(handle, "ET[128]=-1234567,2345678,-3456789,4567890,-5678901,6789012\r"));
  }
}
BENCHMARK(BM_EmulatorTablePoint);

}  // namespace

BENCHMARK_MAIN();
