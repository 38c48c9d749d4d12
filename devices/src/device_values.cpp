#include "device_values.hpp"

#include <fmt/format.h>

#include <cmath>

namespace hexapod::dev {

double to_protocol(int axis, double v) { return kin::is_angular(axis) ? kin::rad_to_deg(v) : v; }
double from_protocol(int axis, double v) { return kin::is_angular(axis) ? kin::deg_to_rad(v) : v; }
const char* unit_of(int axis) { return kin::is_angular(axis) ? "deg" : "mm"; }

double on_grid(double v, double per_unit) { return std::round(v * per_unit) / per_unit + 0.0; }
double decimal_grid(double step) { return std::pow(10.0, std::ceil(-std::log10(step) - 1e-9)); }

int axis_index(const std::string& name) {
  for (int a = 0; a < 6; ++a)
    if (kin::kAxisNames[a] == name) return a;
  return -1;
}

Error not_finite(const std::string& what, const Json& value) {
  return Error{reason::kInvalidValue, what + " must be a finite number, got " + value.dump()};
}

std::optional<double> finite_number(const Json& value) {
  if (!value.is_number()) return std::nullopt;
  const double v = value.get<double>();
  if (!std::isfinite(v)) return std::nullopt;
  return v;
}

Json legs_json(const LegVector& v, double scale) {
  Json out = Json::array();
  for (int i = 0; i < 6; ++i) out.push_back(v[i] * scale);
  return out;
}

Json frame_json(const Pose& frame) {
  const PoseVector v = frame.vector();
  Json out = Json::array();
  for (int a = 0; a < 6; ++a) out.push_back(on_grid(to_protocol(a, v[a]), 1e9));
  return out;
}

Result<Pose> frame_from(const std::string& name, const Json& value) {
  if (!value.is_array() || value.size() != 6)
    return Error{reason::kInvalidValue,
                 name + " is 6 numbers [x, y, z mm, theta, phi, psi deg], got " + value.dump()};
  PoseVector v;
  for (int a = 0; a < 6; ++a) {
    auto n = finite_number(value[a]);
    if (!n) return not_finite(fmt::format("{}[{}] ({})", name, a, kin::kAxisNames[a]), value[a]);
    const double bound = kin::is_angular(a) ? 180 : 2000;
    if (std::abs(*n) > bound)
      return Error{reason::kOutOfRange,
                   fmt::format("{} {} = {} {} is beyond {} {}", name, kin::kAxisNames[a], *n, unit_of(a), bound, unit_of(a))};
    v[a] = from_protocol(a, *n);
  }
  return Pose::from_vector(v);
}

Result<kin::Vec3> pivot_from(const Json& value) {
  if (!value.is_array() || value.size() != 3)
    return Error{reason::kInvalidValue, "the pivot is [x, y, z] in mm (platform frame), got " + value.dump()};
  kin::Vec3 p;
  for (int i = 0; i < 3; ++i) {
    auto n = finite_number(value[i]);
    if (!n) return not_finite("pivot[" + std::to_string(i) + "]", value[i]);
    if (std::abs(*n) > 2000) return Error{reason::kOutOfRange, fmt::format("pivot[{}] = {} mm is beyond 2000 mm", i, *n)};
    p[i] = *n;
  }
  return p;
}

kin::Frames pivot_frames(const kin::Vec3& c) {
  const Pose at{c.x(), c.y(), c.z(), 0, 0, 0};
  return kin::Frames{at, at};
}

}  // namespace hexapod::dev
