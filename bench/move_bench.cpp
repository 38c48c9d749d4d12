// The thesis' move classes end to end on a drive: time from command to completion
// (inside the static thresholds), the lower bound, their ratio, and the errors
// during and after the move normalised to the axis resolutions, as the thesis'
// tables 4.1 and 4.2. Not a test: a bench program whose table goes into
// docs/performance.md.
//
//   move_bench                                   simulator drive, real time
//   move_bench --time-scale 5                    simulator, 5x faster (coarser sampling)
//   move_bench --drive galil:127.0.0.1:PORT      a Galil controller (galil-sim) at PORT
#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <thread>

#include "hexapod/devices/drive_spec.hpp"
#include "hexapod/devices/galil_drive.hpp"
#include "hexapod/devices/hexapod_device.hpp"
#include "hexapod/devices/sim_drive.hpp"

using namespace hexapod;
using Clock = std::chrono::steady_clock;

namespace {

struct MoveClass {
  const char* name;
  std::array<double, 6> target;  // mm, deg
  const char* thesis_dmc;        // DMC-4080 time (table 4.2), or "-"
  const char* thesis_mcs;        // MCS-8 time
};

// Per axis: the largest distance from the straight line A->B (in resolutions),
// with the line parameter found by projection in resolution units.
struct PathDeviation {
  std::array<double, 6> max{};
  void add(const kin::PoseVector& p, const kin::PoseVector& a, const kin::PoseVector& b,
           const std::array<double, 6>& resolution) {
    kin::PoseVector u, ua, ub;
    for (int i = 0; i < 6; ++i) {
      u[i] = p[i] / resolution[i];
      ua[i] = a[i] / resolution[i];
      ub[i] = b[i] / resolution[i];
    }
    const kin::PoseVector d = ub - ua;
    const double len2 = d.squaredNorm();
    const double s = len2 > 0 ? std::clamp((u - ua).dot(d) / len2, 0.0, 1.0) : 0.0;
    const kin::PoseVector off = u - (ua + s * d);
    for (int i = 0; i < 6; ++i) max[i] = std::max(max[i], std::abs(off[i]));
  }
};

double worst(const std::array<double, 6>& v) { return *std::max_element(v.begin(), v.end()); }

std::string row6(const std::array<double, 6>& v) {
  return fmt::format("{:.2f} {:.2f} {:.2f} / {:.2f} {:.2f} {:.2f}", v[0], v[1], v[2], v[3], v[4], v[5]);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"move_bench: the thesis' move classes on a drive, timed and measured against the resolutions"};
  std::string config_file = HEXAPOD_SOURCE_DIR "/config/m3.json";
  std::string drive_option = "sim";
  double time_scale = 1.0;
  int repeats = 1;
  app.add_option("--config", config_file, "hexapod configuration")->capture_default_str();
  app.add_option("--drive", drive_option, "sim, or galil:HOST:PORT")->capture_default_str();
  app.add_option("--time-scale", time_scale, "simulator: simulated seconds per wall second")->capture_default_str();
  app.add_option("--repeats", repeats, "runs of each move class (out and back each time)")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  spdlog::set_level(spdlog::level::warn);

  auto loaded = config::load_hexapod_config(config_file);
  if (!loaded.ok()) {
    std::fprintf(stderr, "%s\n", loaded.error.c_str());
    return 2;
  }
  const config::HexapodConfig cfg = *loaded.config;
  auto spec = dev::parse_drive_option(drive_option, dev::DriveSpec{});
  if (!spec) {
    std::fprintf(stderr, "--drive: %s\n", spec.error().desc.c_str());
    return 2;
  }
  spec.value().sim.time_scale = time_scale;
  auto made = dev::make_drive(spec.value(), cfg);
  if (!made) {
    std::fprintf(stderr, "%s\n", made.error().desc.c_str());
    return 2;
  }
  dev::Drive* drive = made.value().get();
  auto* sim = dynamic_cast<dev::SimDrive*>(drive);
  dev::HexapodDevice device(cfg, std::move(made.value()), dev::HexapodDeviceOptions{});
  if (auto s = device.start(); !s) {
    std::fprintf(stderr, "%s\n", s.error().desc.c_str());
    return 1;
  }
  auto wait_idle = [&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
    while (device.state() == dev::DevState::MOVING) std::this_thread::sleep_for(std::chrono::microseconds(200));
  };
  if (device.read("homed").value().value != true) {
    std::fprintf(stderr, "homing first...\n");
    device.command("Home", nullptr);
    wait_idle();
    if (device.state() != dev::DevState::ON) {
      std::fprintf(stderr, "homing failed: %s\n", device.status().c_str());
      return 1;
    }
  }

  // Every leg through its whole lash once, so that the backlash state is known (as
  // after homing) before anything is measured.
  for (const auto& precondition : {std::array<double, 6>{0, 0, -0.05, 0, 0, 0}, std::array<double, 6>{}}) {
    device.command("MoveTo", dev::Json(precondition));
    wait_idle();
  }

  std::array<double, 6> resolution{};
  for (int a = 0; a < 6; ++a) resolution[a] = cfg.axes[a].resolution;

  const MoveClass classes[] = {
      {"small x=y=z=0.1 mm", {0.1, 0.1, 0.1, 0, 0, 0}, "16.2", "2.1"},
      {"medium x=y=z=1 mm", {1, 1, 1, 0, 0, 0}, "40.0", "16.2"},
      {"medium angular 0.1 deg", {0, 0, 0, 0.1, 0.1, 0.1}, "-", "-"},
      {"big x=4 mm", {4, 0, 0, 0, 0, 0}, "59.3", "9.9"},
      {"big y=4 mm", {0, 4, 0, 0, 0, 0}, "59.3", "9.9"},
      {"big z=4 mm", {0, 0, 4, 0, 0, 0}, "59.3", "9.9"},
      {"theta=1.5 deg", {0, 0, 0, 1.5, 0, 0}, "-", "-"},
      {"phi=1.5 deg", {0, 0, 0, 0, 1.5, 0}, "-", "-"},
      {"psi=1.5 deg", {0, 0, 0, 0, 0, 1.5}, "-", "-"},
  };

  std::printf("| move | command to complete (s) | lower bound (s) | ratio | target 1.10 x bound + 0.2 s | corrections | "
              "final error / resolution (x y z / theta phi psi) | path error during move / resolution | "
              "error vs timed reference / resolution | DMC-4080 (s) | MCS-8 (s) |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|\n");
  bool all_met = true;
  for (const auto& m : classes) {
    for (int r = 0; r < repeats; ++r) {
      // Start from home each time, with the backlash of the way back.
      device.command("MoveTo", dev::Json(std::array<double, 6>{0, 0, 0, 0, 0, 0}));
      wait_idle();
      const kin::PoseVector a = device.estimate().pose.vector();
      const kin::PoseVector b = kin::pose_from_mm_deg(m.target).vector();
      PathDeviation path_truth, path_estimate;
      std::atomic<bool> sampling{true};
      std::thread sampler([&] {
        while (sampling.load()) {
          path_estimate.add(device.estimate().pose.vector(), a, b, resolution);
          if (sim) {
            if (auto t = sim->true_pose()) path_truth.add(t->vector(), a, b, resolution);
          }
          std::this_thread::sleep_for(std::chrono::microseconds(500));
        }
      });
      const auto started = Clock::now();
      auto accepted = device.command("MoveTo", dev::Json(m.target));
      if (!accepted) {
        sampling = false;
        sampler.join();
        std::fprintf(stderr, "%s refused: %s\n", m.name, accepted.error().desc.c_str());
        return 1;
      }
      const double lower_bound = accepted.value()["lower_bound_s"].get<double>();
      wait_idle();
      const double wall = std::chrono::duration<double>(Clock::now() - started).count() * time_scale;
      sampling = false;
      sampler.join();
      const dev::Json move = device.read("move").value().value;
      const bool complete = device.state() == dev::DevState::ON;
      std::array<double, 6> final_error{};
      const kin::PoseVector end = sim && sim->true_pose() ? sim->true_pose()->vector() : device.estimate().pose.vector();
      for (int i = 0; i < 6; ++i) final_error[i] = std::abs(end[i] - b[i]) / resolution[i];
      const auto& path = sim ? path_truth.max : path_estimate.max;
      const auto timed = move.value("max_dynamic_error_resolutions", std::array<double, 6>{});
      const double target_time = 1.10 * lower_bound + 0.2;
      const bool met = complete && wall <= target_time && worst(final_error) <= 0.5 && worst(path) <= 1.0;
      all_met = all_met && met;
      std::printf("| %s | %.3f | %.3f | %.3f | %s | %d | %s | %s | %s | %s | %s |\n", m.name, wall, lower_bound,
                  wall / lower_bound, wall <= target_time ? "met" : "MISSED", move.value("corrections", 0),
                  row6(final_error).c_str(), row6(path).c_str(), row6(timed).c_str(), m.thesis_dmc, m.thesis_mcs);
      if (!complete) std::fprintf(stderr, "%s: %s\n", m.name, device.status().c_str());
      std::fflush(stdout);
    }
  }
  std::printf("\ndrive: %s; errors from %s; all targets %s\n", drive->describe().c_str(),
              sim ? "the plant's true pose" : "the encoder estimate", all_met ? "met" : "NOT all met");
  device.shutdown();
  return 0;
}
