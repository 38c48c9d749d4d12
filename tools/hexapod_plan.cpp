// hexapod-plan: plan a straight-line move and print it as JSON.
//
//   hexapod-plan [options] X Y Z THETA PHI PSI -- X Y Z THETA PHI PSI
//
// The first pose is where the move starts, the second (after --) where it ends:
// x, y, z in mm, theta (about y), phi (about x), psi (about z) in degrees.
// Options: --config FILE, --pivot X Y Z (mm), --profile trapezoid|s_curve,
// --mode ecam|pvt, --speed MM_S, --acceleration MM_S2, --jerk MM_S3 (at most the
// configuration's), --tolerance-nm NM, --tolerance-nrad NRAD, --min-segments N,
// --max-segments N, --max-cam-moves N, --last-direction D1..D6 (-1, 0, +1 per leg:
// backlash take-up), --table (add the ECAM tables / PVT segments), --pretty.
//
// Prints one JSON object: duration_s, segments, max_pose_error_nm,
// max_angle_error_nrad, limiting_leg (1..6), lower_bound_s and the rest of the plan.
// Exit status 0 for a plan; 2 for a refused move (the reasons on stderr, and as JSON
// on stdout), bad arguments or a bad configuration.
#include <CLI/CLI.hpp>
#include <array>
#include <cmath>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "hexapod/config/hexapod_config.hpp"
#include "hexapod/motion/planner.hpp"

namespace {

using namespace hexapod;
using json = nlohmann::ordered_json;

constexpr int kFailure = 2;
constexpr const char* kUsage = "usage: hexapod-plan [options] X Y Z THETA PHI PSI -- X Y Z THETA PHI PSI\n";

int usage_error(const std::string& message) {
  std::cerr << "hexapod-plan: " << message << "\n" << kUsage;
  return kFailure;
}

json pose_json(const kin::Pose& pose) {
  const auto v = kin::pose_to_mm_deg(pose);
  json out = json::object();
  for (int a = 0; a < 6; ++a) out[std::string(kin::kAxisNames[a])] = v[a];
  return out;
}

template <typename Array>
json array_json(const Array& values) {
  json out = json::array();
  for (const auto& v : values) out.push_back(v);
  return out;
}

json reason_json(const motion::Reason& r) {
  json out = {{"problem", std::string(motion::to_string(r.problem))}, {"where", std::string(motion::to_string(r.where))}};
  if (r.where == motion::Where::path) out["s"] = r.s;
  const bool leg = r.problem == motion::Problem::leg_stroke || r.problem == motion::Problem::joint_angle;
  const bool axis = r.problem == motion::Problem::axis_range ||
                    (r.problem == motion::Problem::not_finite && r.where == motion::Where::request && r.index >= 0);
  if (r.index >= 0 && leg) out["leg"] = r.index + 1;
  if (r.index >= 0 && axis) out["axis"] = std::string(kin::kAxisNames[r.index]);
  out["value"] = r.value;
  out["limit"] = r.limit;
  out["unit"] = r.unit;
  out["text"] = r.text;
  return out;
}

json master_json(const motion::MasterProfile& m) {
  json out = {{"PA", m.distance_counts}, {"SP", m.speed}, {"AC", m.acceleration}, {"DC", m.deceleration}};
  if (m.kind == motion::ProfileKind::s_curve) out["jerk_counts_s3"] = m.jerk;
  return out;
}

json plan_json(const motion::MovePlan& p, bool with_table) {
  json out;
  out["status"] = "ok";
  out["duration_s"] = p.duration_s;
  out["segments"] = p.segments;
  out["max_pose_error_nm"] = p.interpolation_deviation.translation_mm * 1e6;
  out["max_angle_error_nrad"] = p.interpolation_deviation.rotation_rad * 1e9;
  out["limiting_leg"] = p.limiting_leg >= 0 ? json(p.limiting_leg + 1) : json(nullptr);
  out["limiting_quantity"] = p.limiting_quantity;
  out["lower_bound_s"] = p.lower_bound_s;
  out["rounding_pose_error_nm"] = p.rounding_deviation.translation_mm * 1e6;
  out["rounding_angle_error_nrad"] = p.rounding_deviation.rotation_rad * 1e9;
  out["predicted_pose_error_nm"] = p.predicted_deviation.translation_mm * 1e6;
  out["predicted_angle_error_nrad"] = p.predicted_deviation.rotation_rad * 1e9;
  out["max_leg_interpolation_error_nm"] = p.interpolation_leg_error_mm * 1e6;
  out["max_rounding_steps"] = p.max_rounding_steps;
  out["mode"] = std::string(motion::to_string(p.mode));
  out["profile"] = std::string(motion::to_string(p.profile));
  out["from"] = pose_json(p.from);
  out["to"] = pose_json(p.to);
  out["pivot_mm"] = {p.pivot.x(), p.pivot.y(), p.pivot.z()};
  out["limits"] = {{"speed_mm_s", p.max_leg_speed}, {"acceleration_mm_s2", p.max_leg_acceleration},
                   {"jerk_mm_s3", p.max_leg_jerk}};
  out["take_up"] = {{"duration_s", p.take_up.duration_s}, {"steps", array_json(p.take_up.steps)},
                    {"SP", p.take_up.speed_steps_s}, {"AC", p.take_up.acceleration_steps_s2}};
  json cams = json::array();
  for (const motion::CamMove& c : p.cam_moves) {
    json cam = {{"s_begin", c.s_begin}, {"s_end", c.s_end}, {"start_time_s", c.start_time_s},
                {"duration_s", c.duration_s}, {"segments", c.segments}, {"EP", c.interval_counts},
                {"master", master_json(c.master)}};
    if (with_table) {
      json et = json::array();
      for (const auto& row : c.motor_steps) et.push_back(array_json(row));
      cam["ET_steps"] = et;
      json counts = json::array();
      for (const auto& row : c.encoder_counts) counts.push_back(array_json(row));
      cam["encoder_counts"] = counts;
    }
    cams.push_back(cam);
  }
  out["cam_moves"] = cams;
  if (p.mode == motion::ExecutionMode::pvt) {
    json pvt = {{"start_time_s", p.pvt.start_time_s}, {"duration_s", p.pvt.duration_s},
                {"segments", p.pvt.legs[0].size()}, {"chunks", p.pvt.chunks},
                {"start_steps", array_json(p.pvt.start_steps)}};
    if (with_table) {
      json legs = json::array();
      for (const auto& leg : p.pvt.legs) {
        json segments = json::array();
        for (const auto& s : leg) segments.push_back({s.delta_steps, s.end_velocity_steps_s, s.samples});
        legs.push_back(segments);
      }
      pvt["PV"] = legs;
    }
    out["pvt"] = pvt;
  }
  json legs = json::array();
  for (int i = 0; i < kin::kLegs; ++i) {
    const motion::LegMotion& l = p.legs[i];
    legs.push_back({{"leg", i + 1},
                    {"start_mm", l.start_mm},
                    {"end_mm", l.end_mm},
                    {"start_counts", l.start_counts},
                    {"end_counts", l.end_counts},
                    {"start_steps", l.start_steps},
                    {"end_steps", l.end_steps},
                    {"start_direction", l.start_direction},
                    {"end_direction", l.end_direction},
                    {"reversals_s", array_json(l.reversals_s)},
                    {"max_speed_mm_s", l.max_speed},
                    {"max_acceleration_mm_s2", l.max_acceleration},
                    {"max_jerk_mm_s3", l.max_jerk}});
  }
  out["legs"] = legs;
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Plan a straight-line hexapod move: master profile and leg cam tables (or PVT segments).\n"
               "Poses are x, y, z in mm and theta (about y), phi (about x), psi (about z) in degrees:\n"
               "the start pose, then -- and the end pose.",
               "hexapod-plan"};
  std::string config_path = HEXAPOD_DEFAULT_CONFIG;
  app.add_option("--config", config_path, "hexapod configuration (JSON)")->capture_default_str();
  std::vector<double> pivot;
  app.add_option("--pivot", pivot, "rotation centre X Y Z in mm, platform frame (default: the config's)")
      ->expected(3)
      ->allow_extra_args(false);
  std::string profile = "trapezoid", mode = "ecam";
  app.add_option("--profile", profile, "trapezoid or s_curve")->check(CLI::IsMember({"trapezoid", "s_curve"}));
  app.add_option("--mode", mode, "ecam or pvt")->check(CLI::IsMember({"ecam", "pvt"}));
  std::optional<double> speed, acceleration, jerk;
  app.add_option("--speed", speed, "leg speed limit, mm/s (at most the configuration's)");
  app.add_option("--acceleration", acceleration, "leg acceleration limit, mm/s^2");
  app.add_option("--jerk", jerk, "leg jerk limit, mm/s^3 (s_curve)");
  double tolerance_nm = 1, tolerance_nrad = 1;
  app.add_option("--tolerance-nm", tolerance_nm, "interpolation tolerance in x, y, z (nm)")->capture_default_str();
  app.add_option("--tolerance-nrad", tolerance_nrad, "interpolation tolerance in theta, phi, psi (nrad)")
      ->capture_default_str();
  motion::PlanRequest request;
  app.add_option("--min-segments", request.min_segments, "fewest table segments")->capture_default_str();
  app.add_option("--max-segments", request.max_segments, "most table segments per cam move (1..256)")
      ->capture_default_str();
  app.add_option("--max-cam-moves", request.max_cam_moves, "most consecutive cam moves")->capture_default_str();
  std::vector<int> last_direction;
  app.add_option("--last-direction", last_direction, "each leg's last direction -1, 0 or +1 (backlash take-up)")
      ->expected(6)
      ->allow_extra_args(false);
  bool table = false, pretty = false;
  app.add_flag("--table", table, "include the ECAM tables (ET entries, steps) or the PVT segments");
  app.add_flag("--pretty", pretty, "indent the JSON (default: one line)");
  std::vector<double> poses;
  app.add_option("poses", poses, "X Y Z THETA PHI PSI -- X Y Z THETA PHI PSI")->expected(12)->required();

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == static_cast<int>(CLI::ExitCodes::Success)) return app.exit(e);  // --help
    return usage_error(e.what());
  }
  // The two poses must be separated by "--": six values before it, six after.
  int separator = -1, before = 0;
  for (int i = 1; i < argc; ++i) {
    if (std::string(argv[i]) == "--") {
      separator = i;
      break;
    }
  }
  if (separator < 0) return usage_error("the end pose must follow --");
  for (int i = separator - 1; i >= 1 && before < 7; --i) {
    char* end = nullptr;
    std::strtod(argv[i], &end);
    if (end == argv[i] || *end != '\0') break;
    ++before;
  }
  if (before < 6 || argc - separator - 1 != 6) return usage_error("expected six values before -- and six after it");

  const config::LoadResult loaded = config::load_hexapod_config(config_path);
  if (!loaded.ok()) {
    std::cerr << "hexapod-plan: bad configuration: " << loaded.error << "\n";
    return kFailure;
  }
  if (!pivot.empty()) request.pivot = kin::Vec3(pivot[0], pivot[1], pivot[2]);
  request.profile = profile == "s_curve" ? motion::ProfileKind::s_curve : motion::ProfileKind::trapezoid;
  request.mode = mode == "pvt" ? motion::ExecutionMode::pvt : motion::ExecutionMode::ecam;
  request.max_leg_speed = speed;
  request.max_leg_acceleration = acceleration;
  request.max_leg_jerk = jerk;
  request.tolerance = {tolerance_nm * 1e-6, tolerance_nrad * 1e-9};
  for (std::size_t i = 0; i < last_direction.size(); ++i) request.backlash.last_direction[i] = last_direction[i];

  const kin::Pose from = kin::pose_from_mm_deg({poses[0], poses[1], poses[2], poses[3], poses[4], poses[5]});
  const kin::Pose to = kin::pose_from_mm_deg({poses[6], poses[7], poses[8], poses[9], poses[10], poses[11]});
  const motion::PlanResult result = motion::plan_move(*loaded.config, from, to, request);
  json out;
  if (result.ok()) {
    out = plan_json(result.plan, table);
  } else {
    out["status"] = std::string(motion::to_string(result.status));
    out["reasons"] = json::array();
    for (const motion::Reason& r : result.reasons) {
      out["reasons"].push_back(reason_json(r));
      std::cerr << "hexapod-plan: " << r.text << "\n";
    }
  }
  out["config"] = config_path;
  std::cout << (pretty ? out.dump(2) : out.dump()) << "\n";
  return result.ok() ? 0 : kFailure;
}
