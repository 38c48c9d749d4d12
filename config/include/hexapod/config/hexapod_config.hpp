#pragma once
// The description of one hexapod (geometry, legs, axes, thresholds) loaded from a
// JSON file such as config/m3.json. Every field is validated; the first bad one is
// reported by its JSON path. Internally mm, mm/s, mm/s^2 and radians.
#include <array>
#include <filesystem>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>

#include "hexapod/kinematics/geometry.hpp"
#include "hexapod/kinematics/workspace.hpp"

namespace hexapod::config {

using kin::LegVector;
using kin::PoseVector;

struct LegDrive {
  LegVector reverse_limit_switch;    // mm, leg delta where the reverse switch opens
  LegVector forward_limit_switch;    // mm, leg delta where the forward switch opens
  LegVector index_position;          // mm, leg delta of the encoder index mark
  LegVector backlash;                // mm, lost motion of each lead screw
  double encoder_counts_per_mm = 0;  // counts/mm
  double motor_steps_per_mm = 0;     // microsteps/mm
  double max_speed = 0;              // mm/s per leg
  double max_acceleration = 0;       // mm/s^2 per leg
  double max_jerk = 0;               // mm/s^3 per leg (S-curve profiles)
};

struct AxisInfo {
  double resolution = 0;     // mm or rad
  double repeatability = 0;  // mm or rad
};

// The two checks of the thesis' controller: t1 on the pose, t2 on each leg.
struct Thresholds {
  PoseVector pose = PoseVector::Zero();  // t1: mm (x, y, z) and rad (theta, phi, psi)
  double leg = 0;                        // t2: mm, encoder against reference
};

struct HexapodConfig {
  std::string description;
  kin::Geometry geometry;
  kin::WorkspaceLimits workspace;
  std::array<AxisInfo, 6> axes;
  LegDrive legs;
  kin::Vec3 pivot = kin::Vec3::Zero();  // mm, platform frame, default rotation centre
  Thresholds static_thresholds;         // at the end of a move
  Thresholds dynamic_thresholds;        // during a move
};

struct LoadResult {
  std::optional<HexapodConfig> config;  // set when the file was valid
  std::string error;                    // "legs.max_speed_mm_s: must be > 0, got -1"
  bool ok() const { return config.has_value(); }
};

LoadResult parse_hexapod_config(const nlohmann::json& document);
LoadResult parse_hexapod_config_text(const std::string& text);
LoadResult load_hexapod_config(const std::filesystem::path& path);

// The top-level keys other layers (daemon, simulator) may add beside the hexapod's.
inline constexpr std::array<const char*, 6> kForeignSections = {"device", "devices", "drive",
                                                                "server", "simulator", "homing"};

}  // namespace hexapod::config
