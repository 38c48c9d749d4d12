// The loader of config/m3.json: the thesis' values arrive in internal units, and each
// kind of bad field is reported by its JSON path.
#include "hexapod/config/hexapod_config.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <functional>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "hexapod/kinematics/pose.hpp"

namespace hexapod::config {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;
using nlohmann::json;

const std::string kM3Path = HEXAPOD_SOURCE_DIR "/config/m3.json";

std::string m3_text() {
  std::ifstream in(kM3Path);
  std::stringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

json m3_json() { return json::parse(m3_text()); }

TEST(HexapodConfig, M3LoadsWithTheThesisValues) {
  const LoadResult loaded = load_hexapod_config(kM3Path);
  ASSERT_TRUE(loaded.ok()) << loaded.error;
  const HexapodConfig& c = *loaded.config;
  const auto& g = c.geometry;
  // Appendix 7.3 of the thesis, as tabulated in the M3 spec.
  const double base[6][2] = {{63.95, -301.93}, {293.45, 95.58}, {229.5, 206.34},
                             {-229.5, 206.34}, {-293.45, 95.58}, {-63.95, -301.93}};
  const double plate[6][2] = {{270, -225.17}, {330, -121.24}, {60, 346.41},
                              {-60, 346.41}, {-330, -121.24}, {-270, -225.17}};
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(g.base_joints[i], kin::Vec3(base[i][0], base[i][1], 0)) << "leg " << i + 1;
    EXPECT_EQ(g.plate_joints[i], kin::Vec3(plate[i][0], plate[i][1], 0)) << "leg " << i + 1;
    EXPECT_EQ(g.length_at_zero[i], 754.0);
    EXPECT_LT(g.stroke_min[i], 0.0);
    EXPECT_GT(g.stroke_max[i], 0.0);
    EXPECT_LE(g.stroke_max[i] - g.stroke_min[i], 95.0);  // maximum movement per actuator
  }
  EXPECT_EQ(g.home_height, 721.226);
  EXPECT_FALSE(g.base_cone_half_angle.has_value());
  EXPECT_FALSE(g.plate_cone_half_angle.has_value());
  // Backlash in um in the file, mm inside (eq. 3.22 of the thesis).
  const double backlash_um[6] = {6.13, 5.073, 5.700, 4.44, 7.18, 6.22};
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(c.legs.backlash[i], backlash_um[i] * 1e-3, 1e-15);
  EXPECT_EQ(c.legs.encoder_counts_per_mm, 10000.0);
  EXPECT_EQ(c.legs.motor_steps_per_mm, 200000.0);
  EXPECT_EQ(c.legs.max_speed, 0.9);
  EXPECT_EQ(c.legs.max_acceleration, 2.0);
  // Table 7.1: ranges (degrees in the file, radians inside) and resolutions.
  EXPECT_EQ(c.workspace.axes[0].max, 10.0);
  EXPECT_EQ(c.workspace.axes[1].min, -5.0);
  EXPECT_EQ(c.workspace.axes[2].max, 40.0);
  for (int a = 3; a < 6; ++a) {
    EXPECT_NEAR(c.workspace.axes[a].max, 2.0 * std::acos(-1.0) / 180.0, 1e-15);
    EXPECT_NEAR(c.workspace.axes[a].min, -2.0 * std::acos(-1.0) / 180.0, 1e-15);
  }
  EXPECT_NEAR(c.axes[0].resolution, 1e-3, 1e-15);
  EXPECT_NEAR(c.axes[4].resolution, 0.5e-6, 1e-18);
  EXPECT_NEAR(c.static_thresholds.leg, 0.1e-3, 1e-15);
  EXPECT_NEAR(c.dynamic_thresholds.leg, 22e-3, 1e-15);
  EXPECT_NEAR(c.static_thresholds.pose[0], 1e-3, 1e-15);
  EXPECT_NEAR(c.static_thresholds.pose[4], 0.5e-6, 1e-18);
  EXPECT_EQ(c.pivot, kin::Vec3::Zero());
}

// Mutates a copy of m3.json and returns the loader's error ("" when it loaded).
std::string error_after(const std::function<void(json&)>& mutate) {
  json document = m3_json();
  mutate(document);
  const LoadResult loaded = parse_hexapod_config(document);
  EXPECT_EQ(loaded.ok(), loaded.error.empty());
  return loaded.error;
}

TEST(HexapodConfig, MissingFieldIsNamed) {
  EXPECT_EQ(error_after([](json& d) { d["geometry"].erase("home_height_mm"); }),
            "geometry.home_height_mm: is missing");
  EXPECT_EQ(error_after([](json& d) { d.erase("legs"); }), "legs: is missing");
  EXPECT_EQ(error_after([](json& d) { d["axes"].erase("psi"); }), "axes.psi: is missing");
  EXPECT_EQ(error_after([](json& d) { d["thresholds"]["dynamic"].erase("leg_um"); }),
            "thresholds.dynamic.leg_um: is missing");
}

TEST(HexapodConfig, WrongTypeIsNamed) {
  EXPECT_THAT(error_after([](json& d) { d["legs"]["max_speed_mm_s"] = "fast"; }),
              StartsWith("legs.max_speed_mm_s: must be a number, got \"fast\""));
  EXPECT_THAT(error_after([](json& d) { d["legs"]["length_at_zero_mm"][2] = "754"; }),
              StartsWith("legs.length_at_zero_mm[2]: must be a finite number"));
  EXPECT_THAT(error_after([](json& d) { d["geometry"]["base_joints_mm"][4][1] = nullptr; }),
              StartsWith("geometry.base_joints_mm[4]: must hold three numbers"));
  EXPECT_THAT(error_after([](json& d) { d["axes"]["x"] = 10; }), StartsWith("axes.x: must be an object"));
  EXPECT_THAT(error_after([](json& d) { d["description"] = 3; }), StartsWith("description: must be a string"));
  EXPECT_THAT(error_after([](json& d) { d["workspace"]["base_cone_half_angle_deg"] = true; }),
              StartsWith("workspace.base_cone_half_angle_deg: must be a number"));
}

TEST(HexapodConfig, NegativeOrZeroIsNamed) {
  EXPECT_THAT(error_after([](json& d) { d["legs"]["max_speed_mm_s"] = -1; }),
              StartsWith("legs.max_speed_mm_s: must be > 0, got -1"));
  EXPECT_THAT(error_after([](json& d) { d["legs"]["backlash_um"][3] = -0.5; }),
              StartsWith("legs.backlash_um[3]: must be >= 0"));
  EXPECT_THAT(error_after([](json& d) { d["geometry"]["home_height_mm"] = 0; }),
              StartsWith("geometry.home_height_mm: must be > 0"));
  EXPECT_THAT(error_after([](json& d) { d["legs"]["length_at_zero_mm"][5] = -754; }),
              StartsWith("legs.length_at_zero_mm[5]: must be > 0"));
  EXPECT_THAT(error_after([](json& d) { d["thresholds"]["static"]["pose_um_urad"][4] = 0; }),
              StartsWith("thresholds.static.pose_um_urad[4]: must be > 0"));
  EXPECT_THAT(error_after([](json& d) { d["axes"]["theta"]["resolution_urad"] = -1; }),
              StartsWith("axes.theta.resolution_urad: must be > 0"));
}

TEST(HexapodConfig, WrongArrayLengthIsNamed) {
  EXPECT_THAT(error_after([](json& d) { d["legs"]["stroke_min_mm"].erase(5); }),
              StartsWith("legs.stroke_min_mm: must be an array of 6 numbers"));
  EXPECT_THAT(error_after([](json& d) { d["geometry"]["plate_joints_mm"].push_back({0, 0, 0}); }),
              StartsWith("geometry.plate_joints_mm: must be an array of 6"));
  EXPECT_THAT(error_after([](json& d) { d["geometry"]["base_joints_mm"][2] = {1.0, 2.0}; }),
              StartsWith("geometry.base_joints_mm[2]: must be [x, y, z]"));
  EXPECT_THAT(error_after([](json& d) { d["pivot_mm"] = {1.0, 2.0}; }),
              StartsWith("pivot_mm: must be an array of 3 numbers"));
}

TEST(HexapodConfig, UnknownKeyIsNamed) {
  EXPECT_THAT(error_after([](json& d) { d["legs"]["max_sped_mm_s"] = 1; }),
              StartsWith("legs.max_sped_mm_s: is not a known field"));
  EXPECT_THAT(error_after([](json& d) { d["colour"] = "blue"; }), StartsWith("colour: is not a known field"));
  EXPECT_THAT(error_after([](json& d) { d["axes"]["x"]["max_deg"] = 1; }),
              StartsWith("axes.x.max_deg: is not a known field"));
}

TEST(HexapodConfig, InconsistentValuesAreNamed) {
  EXPECT_THAT(error_after([](json& d) { d["legs"]["stroke_min_mm"][1] = 50; }),
              StartsWith("legs.stroke_min_mm[1]: must be below stroke_max_mm[1]"));
  EXPECT_THAT(error_after([](json& d) { d["legs"]["forward_limit_switch_mm"][0] = 40; }),
              StartsWith("legs.forward_limit_switch_mm[0]: must be at or above stroke_max_mm[0]"));
  EXPECT_THAT(error_after([](json& d) { d["legs"]["index_position_mm"][2] = 60; }),
              StartsWith("legs.index_position_mm[2]: must lie between the limit switches"));
  EXPECT_THAT(error_after([](json& d) { d["axes"]["z"]["min_mm"] = 1; }),
              StartsWith("axes.z.min_mm: the range must contain 0"));
  EXPECT_THAT(error_after([](json& d) { d["workspace"]["plate_cone_half_angle_deg"] = 200; }),
              StartsWith("workspace.plate_cone_half_angle_deg: must be in (0, 180] degrees"));
  EXPECT_THAT(error_after([](json& d) { d["geometry"]["base_joint_axis"] = {0, 0, 0}; }),
              StartsWith("geometry.base_joint_axis: must be a non-zero direction"));
}

TEST(HexapodConfig, OptionalFieldsAreRead) {
  json d = m3_json();
  d["workspace"]["base_cone_half_angle_deg"] = 30;
  d["geometry"]["plate_joint_axis"] = {0, 0, -2};
  d["pivot_mm"] = {0, 10, 80};
  d["server"] = {{"port", 7000}};  // other layers' sections are allowed beside the hexapod's
  const LoadResult loaded = parse_hexapod_config(d);
  ASSERT_TRUE(loaded.ok()) << loaded.error;
  EXPECT_NEAR(*loaded.config->geometry.base_cone_half_angle, kin::deg_to_rad(30), 1e-15);
  EXPECT_EQ(loaded.config->geometry.plate_joint_axis, kin::Vec3(0, 0, -1));
  EXPECT_EQ(loaded.config->pivot, kin::Vec3(0, 10, 80));
}

TEST(HexapodConfig, TruncatedJsonIsReportedWithItsPosition) {
  const std::string text = m3_text();
  const LoadResult loaded = parse_hexapod_config_text(text.substr(0, text.size() / 2));
  EXPECT_FALSE(loaded.ok());
  EXPECT_THAT(loaded.error, StartsWith("not valid JSON (truncated or malformed): parse error at line "));
  EXPECT_THAT(parse_hexapod_config_text("").error, HasSubstr("not valid JSON"));
  EXPECT_EQ(parse_hexapod_config_text("[1, 2]").error, "document: must be a JSON object");
}

TEST(HexapodConfig, FileErrorsNameTheFile) {
  EXPECT_EQ(load_hexapod_config("/nonexistent/m3.json").error, "cannot open /nonexistent/m3.json");
  const auto path = std::filesystem::temp_directory_path() / "hexapod_config_test_truncated.json";
  {
    std::ofstream out(path);
    out << m3_text().substr(0, 200);
  }
  const LoadResult loaded = load_hexapod_config(path);
  std::filesystem::remove(path);
  EXPECT_THAT(loaded.error, StartsWith(path.string() + ": not valid JSON"));
}

}  // namespace
}  // namespace hexapod::config
