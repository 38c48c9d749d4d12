// Fuzz target: the configuration loader (config/hexapod_config.hpp,
// parse_hexapod_config_text), fed what a configuration file may hold after a bad
// edit, a truncated copy or a wrong file.
//
// Invariants beyond "no crash, no leak, no undefined behaviour":
// - a text loads or is refused, never both, never neither;
// - a refusal names where: "<field path>: why", "document: ...", "geometry: ..." or
//   "not valid JSON ..."; a JSON type error that slipped past the field checks
//   ("unexpected JSON content") is a finding;
// - a configuration that loads has a geometry that kin::validate accepts, finite
//   values everywhere, the orderings the loader promises (reverse switch <= stroke
//   min < stroke max <= forward switch, index between the switches, axis ranges
//   around 0), positive resolutions and thresholds, and finite leg lengths at home.
#include <cmath>
#include <cstdint>
#include <string>

#include "fuzz_check.hpp"
#include "hexapod/config/hexapod_config.hpp"
#include "hexapod/kinematics/inverse.hpp"
#include "hexapod/kinematics/pose.hpp"

namespace {

using hexapod::config::HexapodConfig;

bool finite_positive(double v) { return std::isfinite(v) && v > 0; }

void check_config(const HexapodConfig& c) {
  const auto problem = hexapod::kin::validate(c.geometry);
  FUZZ_CHECK(!problem, "a loaded geometry does not validate: " + problem.value_or(""));
  const auto& legs = c.legs;
  for (int i = 0; i < 6; ++i) {
    const std::string leg = " of leg " + std::to_string(i);
    FUZZ_CHECK(std::isfinite(legs.reverse_limit_switch[i]) && std::isfinite(legs.forward_limit_switch[i]) &&
                   std::isfinite(legs.index_position[i]) && std::isfinite(legs.backlash[i]),
               "a non-finite drive value" + leg);
    FUZZ_CHECK(legs.reverse_limit_switch[i] <= c.geometry.stroke_min[i] &&
                   c.geometry.stroke_min[i] < c.geometry.stroke_max[i] &&
                   c.geometry.stroke_max[i] <= legs.forward_limit_switch[i],
               "switches and stroke out of order" + leg);
    FUZZ_CHECK(legs.index_position[i] > legs.reverse_limit_switch[i] &&
                   legs.index_position[i] < legs.forward_limit_switch[i],
               "index outside the switches" + leg);
    FUZZ_CHECK(legs.backlash[i] >= 0, "negative backlash" + leg);
  }
  FUZZ_CHECK(finite_positive(legs.encoder_counts_per_mm) && finite_positive(legs.motor_steps_per_mm) &&
                 finite_positive(legs.max_speed) && finite_positive(legs.max_acceleration) &&
                 finite_positive(legs.max_jerk),
             "a drive rate not finite and positive");
  for (int a = 0; a < 6; ++a) {
    const auto& range = c.workspace.axes[a];
    FUZZ_CHECK(std::isfinite(range.min) && std::isfinite(range.max) && range.min < 0 && range.max > 0,
               "axis " + std::to_string(a) + " range does not hold 0");
    FUZZ_CHECK(finite_positive(c.axes[a].resolution) && finite_positive(c.axes[a].repeatability),
               "axis " + std::to_string(a) + " resolution or repeatability not positive");
    FUZZ_CHECK(finite_positive(c.static_thresholds.pose[a]) && finite_positive(c.dynamic_thresholds.pose[a]),
               "a pose threshold not finite and positive");
  }
  FUZZ_CHECK(finite_positive(c.static_thresholds.leg) && finite_positive(c.dynamic_thresholds.leg),
             "a leg threshold not finite and positive");
  FUZZ_CHECK(finite_positive(c.workspace.max_condition_number), "max_condition_number not positive");
  FUZZ_CHECK(c.pivot.allFinite(), "a non-finite pivot");
  const auto lengths = hexapod::kin::leg_lengths(c.geometry, hexapod::kin::Pose{}, c.pivot);
  FUZZ_CHECK(lengths.allFinite(), "leg lengths at home are not finite");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(hexapod::fuzz::as_text(data, size));
  const auto result = hexapod::config::parse_hexapod_config_text(text);
  FUZZ_CHECK(result.ok() == result.error.empty(), "loaded with an error, or refused without one: " + result.error);
  if (result.ok()) {
    check_config(*result.config);
    return 0;
  }
  const std::string& error = result.error;
  // The parser's catch-all says "unexpected JSON content: "; an error that names a
  // field whose own name starts with those words is not it.
  FUZZ_CHECK(error.rfind("unexpected JSON content: ", 0) != 0, "a type check missed a field: " + error);
  const auto colon = error.find(": ");
  FUZZ_CHECK(colon != std::string::npos && colon > 0 && colon + 2 < error.size(),
             "a refusal that does not say where and why: " + error);
  return 0;
}
