// Kinematics speed on the M3 geometry: inverse, inverse with Jacobian, forward from a
// warm seed (the FK worker's case: the previous estimate, a few um away), forward from
// a cold seed (home, target anywhere in the workspace) and move validation.
//
// BM_Peer* run a transcription of LinuxCNC's genhexkins (bench/peers/) on the same
// poses, lengths and seeds, so that the ratio of the two comes from one run on one
// machine under one load.
//
// The FK benchmarks also time every call on its own and report the median, the 99th
// percentile and the maximum (counters p50_ns, p99_ns, max_ns): the worker cares
// about the tail, not only the mean.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

#include "hexapod/config/hexapod_config.hpp"
#include "hexapod/kinematics/forward.hpp"
#include "hexapod/kinematics/inverse.hpp"
#include "hexapod/kinematics/jacobian.hpp"
#include "hexapod/kinematics/workspace.hpp"
#include "peers/genhexkins_peer.hpp"

namespace {

using namespace hexapod;
using kin::Pose;

const config::HexapodConfig& m3() {
  static const config::HexapodConfig config = [] {
    auto loaded = config::load_hexapod_config(HEXAPOD_SOURCE_DIR "/config/m3.json");
    if (!loaded.ok()) {
      std::fprintf(stderr, "%s\n", loaded.error.c_str());
      std::exit(1);
    }
    return *loaded.config;
  }();
  return config;
}

// Poses drawn uniformly in every axis range, kept when check_pose accepts them.
const std::vector<Pose>& reachable_poses() {
  static const std::vector<Pose> poses = [] {
    const auto& c = m3();
    std::mt19937_64 rng(20140101);
    std::vector<Pose> out;
    while (out.size() < 4096) {
      kin::PoseVector v;
      for (int a = 0; a < 6; ++a)
        v[a] = std::uniform_real_distribution<double>(c.workspace.axes[a].min, c.workspace.axes[a].max)(rng);
      const Pose p = Pose::from_vector(v);
      if (kin::check_pose(c.geometry, c.workspace, p, c.pivot).reachable) out.push_back(p);
    }
    return out;
  }();
  return poses;
}

// The same poses moved by a few um and urad: the previous estimate of an FK worker.
Pose nearby(const Pose& p, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> um(-5e-3, 5e-3), urad(-5e-6, 5e-6);
  return Pose{p.x + um(rng), p.y + um(rng), p.z + um(rng), p.theta + urad(rng), p.phi + urad(rng), p.psi + urad(rng)};
}

void BM_InverseKinematics(benchmark::State& state) {
  const auto& g = m3().geometry;
  const auto& poses = reachable_poses();
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(kin::leg_lengths(g, poses[i++ & 4095], m3().pivot));
  }
}
BENCHMARK(BM_InverseKinematics);

// What the device asks per sample: the motor-side deltas.
void BM_InverseKinematicsDeltas(benchmark::State& state) {
  const auto& g = m3().geometry;
  const auto& poses = reachable_poses();
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(kin::leg_deltas(g, poses[i++ & 4095], m3().pivot));
  }
}
BENCHMARK(BM_InverseKinematicsDeltas);

// A pivot off the plate origin (a mirror's surface centre): the API's general case.
const kin::Vec3 kOffPivot(12.0, -30.0, 55.0);

void BM_InverseKinematicsAboutPivot(benchmark::State& state) {
  const auto& g = m3().geometry;
  const auto& poses = reachable_poses();
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(kin::leg_lengths(g, poses[i++ & 4095], kOffPivot));
  }
}
BENCHMARK(BM_InverseKinematicsAboutPivot);

namespace gk = peer::genhexkins;

std::vector<gk::Pose> peer_poses() {
  std::vector<gk::Pose> out;
  for (const Pose& p : reachable_poses()) out.push_back(gk::from_hexapod(p));
  return out;
}

// The peer gets its geometry with the pivot folded in once, outside the loop.
void run_peer_inverse(benchmark::State& state, const kin::Vec3& pivot) {
  const gk::Geometry g = gk::from_hexapod(m3().geometry, pivot);
  const std::vector<gk::Pose> poses = peer_poses();
  std::size_t i = 0;
  double joints[gk::kStruts];
  for (auto _ : state) {
    gk::inverse(g, poses[i++ & 4095], joints);
    benchmark::DoNotOptimize(joints);
    benchmark::ClobberMemory();
  }
}

void BM_PeerInverseKinematics(benchmark::State& state) { run_peer_inverse(state, m3().pivot); }
BENCHMARK(BM_PeerInverseKinematics);

void BM_PeerInverseKinematicsAboutPivot(benchmark::State& state) { run_peer_inverse(state, kOffPivot); }
BENCHMARK(BM_PeerInverseKinematicsAboutPivot);

void BM_InverseKinematicsWithJacobian(benchmark::State& state) {
  const auto& g = m3().geometry;
  const auto& poses = reachable_poses();
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(kin::lengths_and_jacobian(g, poses[i++ & 4095], m3().pivot));
  }
}
BENCHMARK(BM_InverseKinematicsWithJacobian);

struct ForwardCase {
  kin::LegVector lengths;
  Pose seed;
};

struct Solved {
  bool ok;
  int iterations;
};

// Times each call, so that the median and the tail are the per-call latency.
// `solve(case)` runs one forward kinematics and says whether and in how many steps.
template <typename Solve>
void run_forward(benchmark::State& state, const std::vector<ForwardCase>& cases, Solve solve) {
  std::vector<double> ns;
  ns.reserve(1 << 20);
  std::size_t i = 0, failures = 0;
  long iterations = 0;
  for (auto _ : state) {
    const ForwardCase& fc = cases[i++ % cases.size()];
    const auto start = std::chrono::steady_clock::now();
    const Solved r = solve(fc);
    const auto stop = std::chrono::steady_clock::now();
    failures += !r.ok;
    iterations += r.iterations;
    if (ns.size() < ns.capacity()) ns.push_back(std::chrono::duration<double, std::nano>(stop - start).count());
  }
  if (ns.empty()) return;
  std::sort(ns.begin(), ns.end());
  const auto at = [&](double q) { return ns[std::min(ns.size() - 1, static_cast<std::size_t>(q * ns.size()))]; };
  state.counters["p50_ns"] = at(0.50);
  state.counters["p99_ns"] = at(0.99);
  state.counters["max_ns"] = ns.back();
  state.counters["newton_steps"] = static_cast<double>(iterations) / static_cast<double>(i);
  state.counters["failures"] = static_cast<double>(failures);
}

std::vector<ForwardCase> warm_cases() {
  std::mt19937_64 rng(7);
  std::vector<ForwardCase> cases;
  for (const Pose& p : reachable_poses())
    cases.push_back({kin::leg_lengths(m3().geometry, p, m3().pivot), nearby(p, rng)});
  return cases;
}

std::vector<ForwardCase> cold_cases() {
  std::vector<ForwardCase> cases;
  for (const Pose& p : reachable_poses()) cases.push_back({kin::leg_lengths(m3().geometry, p, m3().pivot), Pose{}});
  return cases;
}

Solved library_forward(const ForwardCase& fc) {
  const kin::ForwardResult r = kin::forward(m3().geometry, fc.lengths, fc.seed, m3().pivot);
  benchmark::DoNotOptimize(r);
  return {r.ok(), r.iterations};
}

// The peer gets the same lengths and seed; the seed's conversion (a copy of six
// numbers) is inside the timing, as hexapod::kin's Pose is.
auto peer_forward() {
  return [g = gk::from_hexapod(m3().geometry, m3().pivot)](const ForwardCase& fc) {
    gk::Pose pose = gk::from_hexapod(fc.seed);
    int iterations = 0;
    const int status = gk::forward(g, fc.lengths.data(), pose, &iterations);
    benchmark::DoNotOptimize(pose);
    return Solved{status == gk::ok, iterations};
  };
}

void BM_ForwardKinematicsWarm(benchmark::State& state) { run_forward(state, warm_cases(), library_forward); }
BENCHMARK(BM_ForwardKinematicsWarm);

void BM_ForwardKinematicsCold(benchmark::State& state) { run_forward(state, cold_cases(), library_forward); }
BENCHMARK(BM_ForwardKinematicsCold);

void BM_PeerForwardKinematicsWarm(benchmark::State& state) { run_forward(state, warm_cases(), peer_forward()); }
BENCHMARK(BM_PeerForwardKinematicsWarm);

void BM_PeerForwardKinematicsCold(benchmark::State& state) { run_forward(state, cold_cases(), peer_forward()); }
BENCHMARK(BM_PeerForwardKinematicsCold);

void BM_MoveValidation(benchmark::State& state) {
  const auto& c = m3();
  const auto& poses = reachable_poses();
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(kin::check_pose(c.geometry, c.workspace, poses[i++ & 4095], c.pivot));
  }
}
BENCHMARK(BM_MoveValidation);

// A rejected move builds its reason texts: the slower path, still bounded.
void BM_MoveValidationRejected(benchmark::State& state) {
  const auto& c = m3();
  const Pose corner = kin::pose_from_mm_deg({10, 5, 40, 2, 2, 2});
  for (auto _ : state) {
    benchmark::DoNotOptimize(kin::check_pose(c.geometry, c.workspace, corner, c.pivot));
  }
}
BENCHMARK(BM_MoveValidationRejected);

}  // namespace

BENCHMARK_MAIN();
