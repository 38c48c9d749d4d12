#include "hexapod/config/hexapod_config.hpp"

#include <fstream>
#include <sstream>

#include "hexapod/config/json_fields.hpp"
#include "hexapod/kinematics/pose.hpp"

namespace hexapod::config {

namespace {

using nlohmann::json;

LegVector leg_vector(const Fields& f, const std::string& key, double scale = 1.0) {
  const auto v = f.numbers<6>(key);
  LegVector out;
  for (int i = 0; i < 6; ++i) out[i] = v[i] * scale;
  return out;
}

std::array<kin::Vec3, 6> joints(const Fields& f, const std::string& key) {
  const auto& value = f.raw(key);
  if (!value.is_array() || value.size() != 6) f.fail(key, "must be an array of 6 [x, y, z] joints");
  std::array<kin::Vec3, 6> out;
  for (int i = 0; i < 6; ++i) {
    const std::string item = key + "[" + std::to_string(i) + "]";
    const auto& joint = value[i];
    if (!joint.is_array() || joint.size() != 3) f.fail(item, "must be [x, y, z] in mm");
    for (int k = 0; k < 3; ++k) {
      if (!joint[k].is_number()) f.fail(item, "must hold three numbers, got " + describe_json_value(joint));
      out[i][k] = joint[k].get<double>();
    }
  }
  return out;
}

std::optional<double> optional_angle(const Fields& f, const std::string& key) {
  const auto deg = f.optional_number(key);
  if (!deg) return std::nullopt;
  if (!(*deg > 0 && *deg <= 180)) f.fail(key, "must be in (0, 180] degrees");
  return kin::deg_to_rad(*deg);
}

// A direction: any non-zero length, stored normalised.
kin::Vec3 joint_axis(const Fields& f, const std::string& key, const kin::Vec3& fallback) {
  if (!f.has(key)) return fallback;
  const kin::Vec3 axis(f.numbers<3>(key).data());
  if (!(axis.norm() > 0)) f.fail(key, "must be a non-zero direction");
  return axis.normalized();
}

Thresholds thresholds(const Fields& f) {
  f.only({"pose_um_urad", "leg_um"});
  Thresholds t;
  const auto pose = f.numbers<6>("pose_um_urad");
  for (int a = 0; a < 6; ++a) {
    if (!(pose[a] > 0)) f.fail("pose_um_urad[" + std::to_string(a) + "]", "must be > 0");
    t.pose[a] = pose[a] * 1e-3 * (a >= 3 ? 1e-3 : 1.0);  // um -> mm, urad -> rad
  }
  t.leg = f.positive("leg_um") * 1e-3;
  return t;
}

HexapodConfig parse(const json& document) {
  const Fields root(document, "");
  std::set<std::string> known = {"description", "geometry", "legs", "axes", "workspace", "pivot_mm", "thresholds"};
  for (const char* section : kForeignSections) known.insert(section);
  root.only(known);

  HexapodConfig c;
  c.description = root.string_or("description", "");

  const Fields geometry = root.object("geometry");
  geometry.only({"base_joints_mm", "plate_joints_mm", "home_height_mm", "base_joint_axis", "plate_joint_axis"});
  c.geometry.base_joints = joints(geometry, "base_joints_mm");
  c.geometry.plate_joints = joints(geometry, "plate_joints_mm");
  c.geometry.home_height = geometry.positive("home_height_mm");
  c.geometry.base_joint_axis = joint_axis(geometry, "base_joint_axis", c.geometry.base_joint_axis);
  c.geometry.plate_joint_axis = joint_axis(geometry, "plate_joint_axis", c.geometry.plate_joint_axis);

  const Fields legs = root.object("legs");
  legs.only({"length_at_zero_mm", "stroke_min_mm", "stroke_max_mm", "reverse_limit_switch_mm",
             "forward_limit_switch_mm", "index_position_mm", "backlash_um", "encoder_counts_per_mm",
             "motor_steps_per_mm", "max_speed_mm_s", "max_acceleration_mm_s2", "max_jerk_mm_s3"});
  c.geometry.length_at_zero = leg_vector(legs, "length_at_zero_mm");
  c.geometry.stroke_min = leg_vector(legs, "stroke_min_mm");
  c.geometry.stroke_max = leg_vector(legs, "stroke_max_mm");
  c.legs.reverse_limit_switch = leg_vector(legs, "reverse_limit_switch_mm");
  c.legs.forward_limit_switch = leg_vector(legs, "forward_limit_switch_mm");
  c.legs.index_position = leg_vector(legs, "index_position_mm");
  c.legs.backlash = leg_vector(legs, "backlash_um", 1e-3);
  c.legs.encoder_counts_per_mm = legs.positive("encoder_counts_per_mm");
  c.legs.motor_steps_per_mm = legs.positive("motor_steps_per_mm");
  c.legs.max_speed = legs.positive("max_speed_mm_s");
  c.legs.max_acceleration = legs.positive("max_acceleration_mm_s2");
  c.legs.max_jerk = legs.positive("max_jerk_mm_s3");
  for (int i = 0; i < 6; ++i) {
    const std::string leg = "[" + std::to_string(i) + "]";
    if (c.geometry.length_at_zero[i] <= 0) legs.fail("length_at_zero_mm" + leg, "must be > 0");
    if (c.geometry.stroke_min[i] >= c.geometry.stroke_max[i])
      legs.fail("stroke_min_mm" + leg, "must be below stroke_max_mm" + leg);
    if (c.legs.reverse_limit_switch[i] > c.geometry.stroke_min[i])
      legs.fail("reverse_limit_switch_mm" + leg, "must be at or below stroke_min_mm" + leg);
    if (c.legs.forward_limit_switch[i] < c.geometry.stroke_max[i])
      legs.fail("forward_limit_switch_mm" + leg, "must be at or above stroke_max_mm" + leg);
    if (c.legs.index_position[i] <= c.legs.reverse_limit_switch[i] ||
        c.legs.index_position[i] >= c.legs.forward_limit_switch[i])
      legs.fail("index_position_mm" + leg, "must lie between the limit switches");
    if (c.legs.backlash[i] < 0) legs.fail("backlash_um" + leg, "must be >= 0");
  }

  const Fields axes = root.object("axes");
  axes.only({"x", "y", "z", "theta", "phi", "psi"});
  for (int a = 0; a < 6; ++a) {
    const std::string name(kin::kAxisNames[a]);
    const Fields axis = axes.object(name);
    if (kin::is_angular(a)) {
      axis.only({"min_deg", "max_deg", "resolution_urad", "repeatability_urad"});
      c.workspace.axes[a] = {kin::deg_to_rad(axis.number("min_deg")), kin::deg_to_rad(axis.number("max_deg"))};
      c.axes[a] = {axis.positive("resolution_urad") * 1e-6, axis.positive("repeatability_urad") * 1e-6};
    } else {
      axis.only({"min_mm", "max_mm", "resolution_um", "repeatability_um"});
      c.workspace.axes[a] = {axis.number("min_mm"), axis.number("max_mm")};
      c.axes[a] = {axis.positive("resolution_um") * 1e-3, axis.positive("repeatability_um") * 1e-3};
    }
    if (!(c.workspace.axes[a].min < 0 && c.workspace.axes[a].max > 0))
      axis.fail(kin::is_angular(a) ? "min_deg" : "min_mm", "the range must contain 0 (home)");
  }

  const Fields workspace = root.object("workspace");
  workspace.only({"characteristic_length_mm", "max_condition_number", "base_cone_half_angle_deg",
                  "plate_cone_half_angle_deg"});
  c.geometry.characteristic_length = workspace.positive("characteristic_length_mm");
  c.workspace.max_condition_number = workspace.positive("max_condition_number");
  c.geometry.base_cone_half_angle = optional_angle(workspace, "base_cone_half_angle_deg");
  c.geometry.plate_cone_half_angle = optional_angle(workspace, "plate_cone_half_angle_deg");

  if (root.has("pivot_mm")) c.pivot = kin::Vec3(root.numbers<3>("pivot_mm").data());

  const Fields t = root.object("thresholds");
  t.only({"static", "dynamic"});
  c.static_thresholds = thresholds(t.object("static"));
  c.dynamic_thresholds = thresholds(t.object("dynamic"));

  if (auto problem = kin::validate(c.geometry)) throw FieldError("geometry: " + *problem);
  return c;
}

}  // namespace

LoadResult parse_hexapod_config(const json& document) {
  LoadResult result;
  try {
    result.config = parse(document);
  } catch (const FieldError& e) {
    result.error = e.what();
  } catch (const nlohmann::json::exception& e) {  // a type check missed above: still an error, not a crash
    result.error = std::string("unexpected JSON content: ") + e.what();
  }
  return result;
}

LoadResult parse_hexapod_config_text(const std::string& text) {
  json document;
  try {
    document = json::parse(text);
  } catch (const json::exception& e) {
    // Not only parse_error: a number beyond the double range ("1e999") throws
    // out_of_range.406. nlohmann's message reads "[json.exception.parse_error.101]
    // parse error at line 3, column 1: ..."; keep the part after the bracketed id.
    std::string message = e.what();
    if (const auto end = message.find("] "); message.starts_with("[json.exception") && end != std::string::npos)
      message.erase(0, end + 2);
    return {std::nullopt, "not valid JSON (truncated or malformed): " + message};
  }
  return parse_hexapod_config(document);
}

LoadResult load_hexapod_config(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) return {std::nullopt, "cannot open " + path.string()};
  std::stringstream buffer;
  buffer << in.rdbuf();
  LoadResult result = parse_hexapod_config_text(buffer.str());
  if (!result.ok()) result.error = path.string() + ": " + result.error;
  return result;
}

}  // namespace hexapod::config
