// The thesis' inverse and forward kinematics as the DMC-4080 ran them (its chapter 7.3
// program, sim/dmc/thesis_kinematics.dmc, on galil-sim's interpreter) beside
// hexapodd's (hexapod::kin) on the same poses, in one run.
//
// BM_Thesis* report controller time (manual time: the samples the program took, at
// galil-sim's execution-time model of 40 us per command, galil_emulator.hpp), with
// the host's wall time for emulating it as the counter host_ms. BM_Hexapodd* are
// wall time on this machine. The thesis measured 24 ms (IK) and 600-800 ms (FK) on
// the real controller (its chapter 4).
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <numbers>
#include <random>
#include <sstream>
#include <vector>

#include <fmt/format.h>

#include "hexapod/config/hexapod_config.hpp"
#include "hexapod/kinematics/forward.hpp"
#include "hexapod/kinematics/inverse.hpp"
#include "hexapod/sim/galil_emulator.hpp"

namespace {

using namespace hexapod;
constexpr double kMdegPerRad = 180000.0 / std::numbers::pi;

const config::HexapodConfig& thesis_m3() {
  static const config::HexapodConfig config = *config::load_hexapod_config(HEXAPOD_SOURCE_DIR "/config/m3.json").config;
  return config;
}

// Poses in the thesis' ranges (x 10, y 5, z 40 mm, angles 2 deg), fixed seed.
std::vector<kin::Pose> thesis_poses() {
  std::mt19937 rng(14);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<kin::Pose> poses;
  for (int i = 0; i < 16; ++i) {
    poses.push_back(kin::Pose{10 * u(rng), 5 * u(rng), 40 * u(rng), 2000 * u(rng) / kMdegPerRad,
                              2000 * u(rng) / kMdegPerRad, 2000 * u(rng) / kMdegPerRad});
  }
  return poses;
}

struct ThesisController {
  ThesisController() : emulator(sim::Controller(sim::Plant(thesis_m3(), {}, {}))), handle(*emulator.open_handle()) {
    send("CW2");
    std::ifstream file(HEXAPOD_SOURCE_DIR "/sim/dmc/thesis_kinematics.dmc");
    std::stringstream text;
    text << file.rdbuf();
    std::string bytes = "DL\r", line;
    while (std::getline(text, line)) bytes += line + "\r";
    emulator.receive(handle, bytes + "\\");
    send("XQ #AUTO");
    emulator.advance(0.5);
  }
  void send(const std::string& line) { (void)emulator.receive(handle, line + "\r"); }
  // Sets run, runs until the program clears it; controller seconds.
  double run(int what) {
    send(fmt::format("run={}", what));
    const auto start = emulator.controller().sample_count();
    for (int i = 0; i < 30 * 1024 && emulator.variable("run") != 0.0; ++i) emulator.advance_samples(1);
    (void)emulator.take_output(handle);
    return static_cast<double>(emulator.controller().sample_count() - start) / sim::Controller::kSamplesPerSecond;
  }
  void set_pose(const kin::Pose& p) {
    send(fmt::format("Vcoord[0]={:.4f};Vcoord[1]={:.4f};Vcoord[2]={:.4f}", p.x, p.y, p.z));
    send(fmt::format("Vcoord[3]={:.4f};Vcoord[4]={:.4f};Vcoord[5]={:.4f}", p.psi * kMdegPerRad, p.theta * kMdegPerRad,
                     p.phi * kMdegPerRad));
  }
  sim::GalilEmulator emulator;
  int handle;
};

void BM_ThesisInverseOnGalilSim(benchmark::State& state) {
  ThesisController c;
  const auto poses = thesis_poses();
  std::size_t k = 0;
  double host = 0;
  for (auto _ : state) {
    c.set_pose(poses[k++ % poses.size()]);
    const auto t0 = std::chrono::steady_clock::now();
    state.SetIterationTime(c.run(1));
    host += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  }
  state.counters["host_ms"] = host / static_cast<double>(state.iterations());
}
BENCHMARK(BM_ThesisInverseOnGalilSim)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(16);

void BM_ThesisForwardOnGalilSim(benchmark::State& state) {
  ThesisController c;
  const auto poses = thesis_poses();
  std::size_t k = 0;
  double host = 0, iterations = 0;
  for (auto _ : state) {
    const kin::LegVector deltas = kin::leg_deltas(thesis_m3().geometry, poses[k++ % poses.size()]);
    for (int i = 0; i < 6; ++i) c.send(fmt::format("LegL[{}]={:.0f}", i, std::round(deltas[i] * 10000)));
    const auto t0 = std::chrono::steady_clock::now();
    state.SetIterationTime(c.run(2));
    host += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    iterations += c.emulator.variable("iter").value_or(0) - 1;  // iter counts from 1
  }
  state.counters["host_ms"] = host / static_cast<double>(state.iterations());
  state.counters["newton_steps"] = iterations / static_cast<double>(state.iterations());
}
BENCHMARK(BM_ThesisForwardOnGalilSim)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(16);

void BM_HexapoddInverse(benchmark::State& state) {
  const auto poses = thesis_poses();
  std::size_t k = 0;
  for (auto _ : state) benchmark::DoNotOptimize(kin::leg_deltas(thesis_m3().geometry, poses[k++ % poses.size()]));
}
BENCHMARK(BM_HexapoddInverse)->Unit(benchmark::kNanosecond);

void BM_HexapoddForwardFromThePreviousPose(benchmark::State& state) {
  // As the thesis' program: seeded with the previous result (its xFor0..cFor0).
  const auto poses = thesis_poses();
  std::vector<kin::LegVector> lengths;
  for (const auto& p : poses) lengths.push_back(kin::leg_lengths(thesis_m3().geometry, p));
  std::size_t k = 0;
  kin::Pose seed{};
  double steps = 0;
  for (auto _ : state) {
    const kin::ForwardResult r = kin::forward(thesis_m3().geometry, lengths[k++ % lengths.size()], seed);
    steps += r.iterations;
    seed = r.pose;
    benchmark::DoNotOptimize(r);
  }
  state.counters["newton_steps"] = steps / static_cast<double>(state.iterations());
}
BENCHMARK(BM_HexapoddForwardFromThePreviousPose)->Unit(benchmark::kNanosecond);

}  // namespace

BENCHMARK_MAIN();
