// hexapod-kin: the kinematics library from the command line, for people and scripts.
//
//   hexapod-kin [--config FILE] [--pivot X Y Z] ik X Y Z THETA PHI PSI      (mm, degrees)
//   hexapod-kin [--config FILE] [--pivot X Y Z] fk [--seed X Y Z THETA PHI PSI] D1 .. D6   (leg deltas, mm)
//
// ik prints pose, leg_lengths_mm, leg_deltas_mm, reachable, reasons, condition_number;
// fk prints leg_deltas_mm, pose (null unless converged), status, iterations,
// residual_mm, and for a converged pose also reachable and reasons. Both end with
// pivot_mm and config.
// Each prints one JSON object on stdout, on one line (--pretty indents it). Exit status: 0 for an answer (ik always, even
// for an unreachable pose, which says so in `reachable` and `reasons`; fk when it
// converged), 1 when forward kinematics did not converge, 2 for bad arguments or a
// bad configuration (message on stderr).
#include <CLI/CLI.hpp>
#include <array>
#include <cmath>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "hexapod/config/hexapod_config.hpp"
#include "hexapod/kinematics/forward.hpp"
#include "hexapod/kinematics/inverse.hpp"
#include "hexapod/kinematics/workspace.hpp"

namespace {

using namespace hexapod;
using json = nlohmann::ordered_json;  // keys in the order written

constexpr int kUsageError = 2;
constexpr const char* kUsage =
    "usage: hexapod-kin [--config FILE] [--pivot X Y Z] ik X Y Z THETA PHI PSI\n"
    "       hexapod-kin [--config FILE] [--pivot X Y Z] fk [--seed X Y Z THETA PHI PSI] D1 D2 D3 D4 D5 D6\n";

json legs_json(const kin::LegVector& v) {
  json out = json::array();
  for (int i = 0; i < kin::kLegs; ++i) out.push_back(v[i]);
  return out;
}

json pose_json(const kin::Pose& pose) {
  const auto mm_deg = kin::pose_to_mm_deg(pose);
  json out = json::object();
  for (int a = 0; a < 6; ++a) out[std::string(kin::kAxisNames[a])] = mm_deg[a];
  return out;
}

json reason_json(const kin::Reason& r) {
  json out = {{"violation", std::string(kin::to_string(r.violation))}};
  switch (r.violation) {
    case kin::Violation::not_finite:
    case kin::Violation::axis_range: out["axis"] = std::string(kin::kAxisNames[r.index]); break;
    case kin::Violation::leg_stroke:
    case kin::Violation::joint_angle: out["leg"] = r.index + 1; break;
    case kin::Violation::singularity: break;
  }
  out["value"] = r.value;
  out["limit"] = r.limit;
  out["unit"] = r.unit;
  out["text"] = r.text;
  return out;
}

bool all_finite(const std::vector<double>& values) {
  for (double v : values)
    if (!std::isfinite(v)) return false;
  return true;
}

int usage_error(const std::string& message) {
  std::cerr << "hexapod-kin: " << message << "\n" << kUsage;
  return kUsageError;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Inverse and forward kinematics of a hexapod (Stewart platform).\n"
               "Poses are x, y, z in mm and theta (about y), phi (about x), psi (about z) in degrees;\n"
               "R = Rz(psi) Ry(theta) Rx(phi), and x, y, z is the displacement of the pivot from home.",
               "hexapod-kin"};
  std::string config_path = HEXAPOD_DEFAULT_CONFIG;
  std::vector<double> pivot;
  app.add_option("--config", config_path, "hexapod configuration (JSON)")->capture_default_str();
  app.add_option("--pivot", pivot, "rotation centre X Y Z in mm, platform frame (default: the config's pivot_mm)")
      ->expected(3)
      ->allow_extra_args(false);
  bool pretty = false;
  app.add_flag("--pretty", pretty, "indent the JSON (default: one line)");
  app.require_subcommand(1);
  app.fallthrough();

  std::vector<double> pose_values;
  CLI::App* ik = app.add_subcommand("ik", "pose (mm, degrees) -> leg lengths, reachability and its reasons");
  ik->add_option("pose", pose_values, "X Y Z (mm) THETA PHI PSI (degrees)")->expected(6)->required();

  std::vector<double> deltas;
  std::vector<double> seed;
  CLI::App* fk = app.add_subcommand("fk", "leg deltas (mm, length minus length at zero) -> pose");
  fk->add_option("--seed", seed, "starting pose X Y Z (mm) THETA PHI PSI (degrees), default home")
      ->expected(6)
      ->allow_extra_args(false);
  fk->add_option("deltas", deltas, "D1 .. D6, leg length minus the leg's length at zero (mm)")
      ->expected(6)
      ->required();

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == static_cast<int>(CLI::ExitCodes::Success)) return app.exit(e);  // --help
    return usage_error(e.what());
  }
  for (const auto* values : {&pose_values, &deltas, &seed, &pivot})
    if (!all_finite(*values)) return usage_error("arguments must be finite numbers");

  const config::LoadResult loaded = config::load_hexapod_config(config_path);
  if (!loaded.ok()) {
    std::cerr << "hexapod-kin: bad configuration: " << loaded.error << "\n";
    return kUsageError;
  }
  const config::HexapodConfig& c = *loaded.config;
  const kin::Vec3 centre = pivot.empty() ? c.pivot : kin::Vec3(pivot[0], pivot[1], pivot[2]);

  json out;
  int status = 0;
  if (ik->parsed()) {
    std::array<double, 6> mm_deg{};
    std::copy(pose_values.begin(), pose_values.end(), mm_deg.begin());
    const kin::Pose pose = kin::pose_from_mm_deg(mm_deg);
    const kin::PoseCheck check = kin::check_pose(c.geometry, c.workspace, pose, centre);
    out["pose"] = pose_json(pose);
    out["leg_lengths_mm"] = legs_json(kin::leg_lengths(c.geometry, pose, centre));
    out["leg_deltas_mm"] = legs_json(check.leg_deltas);
    out["reachable"] = check.reachable;
    out["reasons"] = json::array();
    for (const kin::Reason& r : check.reasons) out["reasons"].push_back(reason_json(r));
    out["condition_number"] = check.condition_number;
  } else {
    kin::LegVector d;
    for (int i = 0; i < kin::kLegs; ++i) d[i] = deltas[i];
    kin::Pose start;
    if (!seed.empty()) start = kin::pose_from_mm_deg({seed[0], seed[1], seed[2], seed[3], seed[4], seed[5]});
    const kin::ForwardResult r = kin::forward_from_deltas(c.geometry, d, start, centre);
    out["leg_deltas_mm"] = legs_json(d);
    out["pose"] = r.ok() ? pose_json(r.pose) : json(nullptr);  // no pose unless it converged
    out["status"] = std::string(kin::to_string(r.status));
    out["iterations"] = r.iterations;
    out["residual_mm"] = r.residual;
    if (r.ok()) {
      // Newton answers the geometric question; whether the platform can be there
      // (strokes, ranges) is the workspace's question, asked of the answer.
      const kin::PoseCheck check = kin::check_pose(c.geometry, c.workspace, r.pose, centre);
      out["reachable"] = check.reachable;
      out["reasons"] = json::array();
      for (const kin::Reason& reason : check.reasons) out["reasons"].push_back(reason_json(reason));
    }
    status = r.ok() ? 0 : 1;
  }
  out["pivot_mm"] = {centre.x(), centre.y(), centre.z()};
  out["config"] = config_path;
  std::cout << (pretty ? out.dump(2) : out.dump()) << "\n";
  return status;
}
