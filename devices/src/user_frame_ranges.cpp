#include "user_frame_ranges.hpp"

#include <cmath>
#include <string>

namespace hexapod::dev {
namespace {

// Below this a rotation entry or angle counts as zero: 1e-12 of a 40 mm stroke is
// 40 fm, far below any axis resolution.
constexpr double kZero = 1e-12;

struct Interval {
  std::optional<double> lo, hi;
};

// [lo, hi] through scale and offset (a mirror swaps the ends).
Interval mapped(const AxisMap& m, std::optional<double> lo, std::optional<double> hi) {
  auto through = [&](std::optional<double> v) -> std::optional<double> {
    if (!v) return std::nullopt;
    if (m.offset == 0) return m.scale * *v + 0.0;  // + 0.0: no -0 in a reply
    // A frame typed in degrees comes back from radians 4e-15 off (29.999999999999996):
    // on a 1e-9 grid (mm, deg), far below any resolution.
    return std::round((m.scale * *v + m.offset) * 1e9) / 1e9 + 0.0;
  };
  if (m.scale > 0) return {through(lo), through(hi)};
  return {through(hi), through(lo)};
}

bool within_half_turn(const Interval& i) {
  auto ok = [](std::optional<double> v) { return !v || std::abs(*v) <= 180.0; };
  return ok(i.lo) && ok(i.hi);
}

}  // namespace

std::array<std::optional<AxisMap>, 6> user_axis_maps(const kin::Frames& frames) {
  std::array<std::optional<AxisMap>, 6> maps{};
  const kin::Mat3 r = kin::Transform::from_pose(frames.user).rotation;  // R_U
  const kin::Vec3 u(frames.user.x, frames.user.y, frames.user.z);
  const kin::Vec3 shift = frames.pivot() - u;  // c - u, in M
  for (int i = 0; i < 3; ++i) {
    // User translation i = (column i of R_U) . (d + c - u): one machine axis when the
    // column has a single non-zero entry (then +-1).
    int source = -1;
    bool single = true;
    for (int j = 0; j < 3; ++j) {
      if (std::abs(r(j, i)) <= kZero) continue;
      if (source >= 0) single = false;
      source = j;
    }
    if (!single || source < 0) continue;
    maps[i] = AxisMap{source, r(source, i) > 0 ? 1.0 : -1.0, r.col(i).dot(shift)};
  }
  // Rz(-a) * Rz(psi) Ry(theta) Rx(phi) * Rx(b) = Rz(psi - a) Ry(theta) Rx(phi + b).
  const bool user_about_z = std::abs(frames.user.theta) <= kZero && std::abs(frames.user.phi) <= kZero;
  const bool object_about_x = std::abs(frames.object.theta) <= kZero && std::abs(frames.object.psi) <= kZero;
  if (user_about_z && object_about_x) {
    maps[3] = AxisMap{3, 1, 0};
    maps[4] = AxisMap{4, 1, frames.object.phi};
    maps[5] = AxisMap{5, 1, -frames.user.psi};
  }
  return maps;
}

void ranges_in_user_frame(std::vector<AttributeInfo>& infos, const kin::Frames& frames) {
  std::array<AttributeInfo*, 6> axis{};
  for (auto& info : infos)
    for (int a = 0; a < 6; ++a)
      if (info.name == kin::kAxisNames[a]) axis[a] = &info;
  for (const AttributeInfo* a : axis)
    if (!a) return;  // not a hexapod's axes
  std::array<AttributeInfo, 6> machine;
  for (int a = 0; a < 6; ++a) machine[a] = *axis[a];
  const auto maps = user_axis_maps(frames);
  for (int a = 0; a < 6; ++a) {
    AttributeInfo& out = *axis[a];
    Interval range, warning, alarm;
    if (maps[a]) {
      AxisMap m = *maps[a];
      if (kin::is_angular(a)) m.offset = kin::rad_to_deg(m.offset);  // the infos are in deg
      const AttributeInfo& from = machine[m.source];
      range = mapped(m, from.min_value, from.max_value);
      warning = mapped(m, from.min_warning, from.max_warning);
      alarm = mapped(m, from.min_alarm, from.max_alarm);
      // An angle range across +-180 deg would wrap: no range then.
      if (kin::is_angular(a) && !(within_half_turn(range) && within_half_turn(warning) && within_half_turn(alarm)))
        range = warning = alarm = Interval{};
    }
    out.min_value = range.lo;
    out.max_value = range.hi;
    out.min_warning = warning.lo;
    out.max_warning = warning.hi;
    out.min_alarm = alarm.lo;
    out.max_alarm = alarm.hi;
  }
}

}  // namespace hexapod::dev
