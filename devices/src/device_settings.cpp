#include "device_settings.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "device_parts.hpp"

namespace hexapod::dev {

namespace {

// The lowest speed and acceleration a move may be planned with: well above the
// controller's granularity (SP 2 steps/s, AC 1024 steps/s^2), so that rounding to it
// stays under 1 %, and a full-stroke move still ends within hours, not years.
constexpr double kMinSpeedSteps = 200;           // steps/s
constexpr double kMinAccelerationSteps = 10240;  // steps/s^2

// Files of earlier versions held a pivot, not frames: it is the frames U = O = (c, 0).
void restore_old_pivot(DeviceParts& d, const Json& p, std::vector<std::string>& restored,
                       const std::function<void(const char*, const std::string&)>& refuse) {
  if (!p.contains("pivot_mm") || p.contains("object_frame")) return;
  auto c = pivot_from(p.at("pivot_mm"));
  if (!c) return refuse("pivot_mm", c.error().desc);
  const kin::Frames frames = pivot_frames(c.value());
  d.place.restore_frame(true, frames.user);
  d.place.restore_frame(false, frames.object);
  restored.push_back("pivot " + p.at("pivot_mm").dump() + " (as user and object frames)");
}

}  // namespace

Json properties(const DeviceParts& d) {
  Json p = Json::object();
  for (const AttributeSpec& spec : d.schema.attributes()) {
    if (spec.persisted_as.empty()) continue;
    const AttributeReading r = spec.read();
    p[spec.persisted_as] = r.w_value.is_null() ? r.value : r.w_value;
  }
  return p;
}

Status persist(DeviceParts& d) {
  if (d.options.properties_file.empty()) return ok_status();
  const Status s = d.store.save(properties(d));
  if (!s) spdlog::error("{}: {}", d.options.name, s.error().desc);
  return s;
}

void restore_properties(DeviceParts& d) {
  const std::string& name = d.options.name;
  if (d.options.properties_file.empty()) return;
  auto loaded = d.store.load();
  if (!loaded) return spdlog::error("{}: {}; using the configuration's values", name, loaded.error().desc);
  const LoadedProperties& file = loaded.value();
  if (!file.warning.empty()) spdlog::error("{}: {}", name, file.warning);
  if (file.from.empty())
    return spdlog::info("{}: no properties file {} yet: using the configuration's values", name,
                        d.options.properties_file.string());
  const Json& p = file.values;
  const std::string where = file.from.string();
  std::vector<std::string> restored;
  auto refuse = [&](const char* key, const std::string& why) {
    spdlog::error("{}: {}: '{}' refused ({}); the configuration's value stays", name, where, key, why);
  };
  restore_old_pivot(d, p, restored, refuse);
  // Each persisted attribute takes its saved value back through its own checks.
  for (const AttributeSpec& spec : d.schema.attributes()) {
    if (spec.persisted_as.empty() || !p.contains(spec.persisted_as)) continue;
    const Json& saved = p.at(spec.persisted_as);
    if (const Status taken = spec.restore(saved); !taken) refuse(spec.persisted_as.c_str(), taken.error().desc);
    else restored.push_back(fmt::format("{} {}", spec.info.name, saved.dump()));
  }
  // Files of earlier versions held the set point: it belonged to a pose the platform
  // may have left since (a restart, another program, a power cycle), so it is never
  // restored; the set point starts at the measured pose.
  if (p.contains("set_position_mm_deg"))
    spdlog::warn("{}: {}: the stored set point {} is ignored: a set point never outlives its pose; it starts at "
                 "the measured pose",
                 name, where, p.at("set_position_mm_deg").dump());
  std::string list;
  for (const auto& r : restored) list += (list.empty() ? "" : ", ") + r;
  spdlog::info("{}: restored from {}: {}", name, where, list.empty() ? "nothing" : list);
}

Status change_frames(DeviceParts& d, const kin::Frames& next, const std::string& what) {
  if (auto refusal = d.status.refusal(Gate::configure, what)) return *refusal;
  // The pending target was written in the present frames: it would mean another place.
  if (d.moves.pending())
    return Error{reason::kNotAllowed, what + " cannot change while a deferred target is pending: write defer false "
                                             "to move there, or Stop to drop it"};
  const kin::Vec3 to = next.pivot();
  const Pose set_there = kin::pose_about(kin::platform_in_machine(d.place.pose(), d.place.pivot()), to);
  const kin::PoseCheck check = kin::check_pose(d.config.geometry, d.config.workspace, set_there, to);
  if (!check.reachable) {
    Error refused = out_of_range(check);
    refused.desc = what + " refused: the present pose would be out of range in it: " + refused.desc;
    return refused;
  }
  // The user limits are in the user frame: new frames move the axes against them.
  if (place_known(d)) {
    const UserLimits& limits = d.settings.user_limits;
    const auto beyond = limits.reasons(user_axes(set_there, next), set_point_excess(d.reach()), d.config.workspace);
    if (!beyond.empty())
      return Error{reason::kOutOfRange, what + " refused: the platform would be outside the user limits in it: " +
                                            join_reasons(beyond) + ". Change user_limits first, or move"};
  }
  const Status changed = d.place.change_frames(next, d.latest.estimate.pose, [&d] { return persist(d); });
  if (!changed) return Error{changed.error().reason, what + " not changed: " + changed.error().desc};
  spdlog::info("{}: frames now user {} object {} (mm, deg); the platform stays where it is", d.options.name,
               frame_json(d.place.frames().user).dump(), frame_json(d.place.frames().object).dump());
  return ok_status();
}

Status write_frame(DeviceParts& d, bool user, const Json& value) {
  const std::string name = user ? "user_frame" : "object_frame";
  auto pose = frame_from(name, value);
  if (!pose) return pose.error();
  kin::Frames next = d.place.frames();
  (user ? next.user : next.object) = pose.value();
  return change_frames(d, next, name);
}

Result<Json> set_pivot(DeviceParts& d, const Json& argument) {
  if (auto refusal = d.status.refusal(Gate::configure, "the pivot")) return *refusal;
  auto p = pivot_from(argument);
  if (!p) return p.error();
  if (const Status changed = change_frames(d, pivot_frames(p.value()), "the pivot"); !changed) return changed.error();
  return Json("pivot set");
}

Status write_user_limits(DeviceParts& d, const Json& value) {
  auto limits = UserLimits::from_json(value);
  if (!limits) return limits.error();
  UserLimits& in_force = d.settings.user_limits;
  // Refused when it leaves the platform outside them (farther than it was): every move
  // of another axis would then be refused because of this one.
  if (place_known(d)) {
    const AxisValues here = user_axes(d.place.pose(), d.place.frames());
    const auto beyond = limits.value().reasons(here, in_force.excess(here), d.config.workspace);
    if (!beyond.empty())
      return Error{reason::kOutOfRange,
                   "user_limits refused: the platform is outside them: " + join_reasons(beyond) + ". Move inside first"};
  }
  const UserLimits before = in_force;
  in_force = limits.value();
  if (const Status saved = persist(d); !saved) {
    in_force = before;
    return Error{saved.error().reason, "user_limits not changed: " + saved.error().desc};
  }
  spdlog::info("{}: user_limits {} (were {})", d.options.name, value.dump(), before.json().dump());
  return ok_status();
}

LegLimitRange leg_limit_range(const DeviceParts& d, bool is_speed) {
  const double steps_per_mm = d.config.legs.motor_steps_per_mm;
  if (is_speed) return {"velocity", "mm/s", kMinSpeedSteps / steps_per_mm, d.config.legs.max_speed, kMinSpeedSteps};
  return {"acceleration", "mm/s^2", kMinAccelerationSteps / steps_per_mm, d.config.legs.max_acceleration,
          kMinAccelerationSteps};
}

Status write_leg_limit(DeviceParts& d, bool is_speed, const Json& value) {
  const LegLimitRange range = leg_limit_range(d, is_speed);
  const auto n = leg_limit_value(value, range);
  if (!n) return n.error();
  if (auto refusal = d.status.refusal(Gate::configure, range.attribute)) return *refusal;
  (is_speed ? d.settings.speed : d.settings.acceleration) = n.value();
  if (const Status saved = persist(d); !saved)
    return Error{saved.error().reason, std::string(range.attribute) + " is in force but not saved: " + saved.error().desc};
  return ok_status();
}

// What is stored is a place of the platform: it must be known, and a pose of one's own
// must be one a move could go to from here.
Result<Json> save_position(DeviceParts& d, const Json& argument) {
  auto request = save_position_request(argument);
  if (!request) return request.error();
  const std::string& name = request.value().name;
  auto not_stored = [&name](const Error& why) {
    return Error{why.reason, "position '" + name + "' not stored: " + why.desc};
  };
  if (auto refusal = place_refusal(d)) return not_stored(*refusal);
  Pose platform = d.place.pose();
  if (!request.value().pose.is_null()) {
    auto given = axis_request(request.value().pose, false, d.config.workspace);
    if (!given) return not_stored(given.error());
    platform = d.place.target_of(given.value(), d.place.pose());
    const TargetCheck checked = check_target(d.reach(), platform);
    if (!checked.check.reachable) return not_stored(out_of_range(checked.check));
  }
  const StoredPositions before = d.positions;
  const StoredPosition position{frame_from("pose", d.readout.pose(d.place, platform)).value(), d.place.frames(),
                                wall_clock_now()};
  if (const Status stored = d.positions.store(name, position); !stored) return stored.error();
  if (const Status saved = persist(d); !saved) {
    d.positions = before;
    return not_stored(saved.error());
  }
  return Json("stored " + name + " " + d.positions.json(position)["pose"].dump());
}

Result<Json> delete_position(DeviceParts& d, const Json& argument) {
  if (!argument.is_string() || !d.positions.find(argument.get<std::string>()))
    return Error{reason::kInvalidValue, "no stored position " + argument.dump()};
  const StoredPositions before = d.positions;
  d.positions.erase(argument.get<std::string>());
  if (const Status saved = persist(d); !saved) {
    d.positions = before;
    return Error{saved.error().reason, "not forgotten: " + saved.error().desc};
  }
  return Json("forgot " + argument.get<std::string>());
}

Result<Json> adopt_position(DeviceParts& d) {
  if (auto refusal = d.status.refusal(Gate::at_rest)) return *refusal;
  if (!d.latest.valid() || d.latest.stale)
    return Error{reason::kNotAllowed, "the pose estimate is INVALID: there is no measured pose to adopt"};
  const Pose before = d.place.pose();
  d.place.set(d.estimate().pose);
  spdlog::info("{}: set point {} replaced by the measured pose {} (AdoptPosition)", d.options.name,
               frame_json(before).dump(), frame_json(d.place.pose()).dump());
  return Json{{"set_position", d.readout.pose(d.place, d.place.pose())},
              {"previous", d.readout.pose(d.place, before)}};
}

Result<Json> reach(const DeviceParts& d, const Json& argument) {
  if (auto refusal = place_refusal(d)) return *refusal;
  const ReachView view = d.reach();
  const PoseVector from = d.place.axes_of(d.place.pose()).vector();
  const AxisValues allowed = set_point_excess(view);
  if (!reachable_axes(view, from, allowed))
    return Error{reason::kNotAllowed, "the set point itself is out of range: nothing is reachable from it"};
  auto direction = reach_direction(argument);
  if (!direction) return direction.error();
  if (!direction.value()) return reach_intervals(view);
  const PoseVector& dir = *direction.value();
  const double norm = dir.norm();
  double span = 0;
  for (int a = 0; a < 6; ++a) span += d.config.workspace.axes[a].max - d.config.workspace.axes[a].min;
  // t scales the direction as given; the resolution is a thousandth of the finest axis step.
  const double step = reach_along(view, from, dir, 2 * span / norm + 1e-3, 1e-9 / norm, allowed);
  Json end = Json::object();
  const PoseVector to = from + step * dir;
  for (int a = 0; a < 6; ++a) end[std::string(kin::kAxisNames[a])] = to_protocol(a, to[a]);
  return Json{{"step", step}, {"end", end}};
}

}  // namespace hexapod::dev
