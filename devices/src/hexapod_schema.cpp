#include "hexapod_schema.hpp"

#include <spdlog/spdlog.h>

#include "device_lifecycle.hpp"
#include "device_parts.hpp"
#include "device_settings.hpp"
#include "axis_moves.hpp"
#include "motion_commands.hpp"

namespace hexapod::dev {

namespace {

void declare_axes(DeviceParts& d) {
  static const char* kDescriptions[6] = {"lateral position",  "longitudinal position (beam direction)",
                                         "vertical position", "roll about y",
                                         "pitch about x",     "yaw about z"};
  for (int a = 0; a < 6; ++a) {
    AttributeInfo axis = info(std::string(kin::kAxisNames[a]), "double", unit_of(a),
                              std::string(kDescriptions[a]) + " (estimate from the leg encoders); write to move");
    axis.format = kin::is_angular(a) ? "%.7f" : "%.6f";
    axis.min_value = to_protocol(a, d.config.workspace.axes[a].min);
    axis.max_value = to_protocol(a, d.config.workspace.axes[a].max);
    const auto b = bands(d, a);
    axis.min_warning = to_protocol(a, b.min_warning);
    axis.max_warning = to_protocol(a, b.max_warning);
    axis.min_alarm = to_protocol(a, b.min_alarm);
    axis.max_alarm = to_protocol(a, b.max_alarm);
    axis.abs_change = to_protocol(a, d.config.axes[a].resolution);
    d.schema.add_attribute(
        axis,
        [&d, a] {
          AttributeReading out = reading(d);
          out.value = d.latest.valid() ? Json(d.readout.axis(a, d.place.axes_of(d.estimate().pose).vector()[a])) : Json();
          out.w_value = d.readout.axis(a, d.place.axes_of(written_target(d)).vector()[a]);
          out.quality = axis_quality(d, a);
          return out;
        },
        [&d, a](const Json& value) {
          // MoveTo's rules, and the merge window: a per-axis client's writes of other axes join.
          return ok_if(run_named(d, "MoveTo", Json{{std::string(kin::kAxisNames[a]), value}}, [&d](const Json& arg) {
            return move_axes(d, arg, /*relative=*/false, AxisWrite::merged);
          }));
        }).answers_at_once();
  }
  d.schema.add_attribute(
      info("position", "double[6]", "mm,deg", "x, y, z (mm), theta, phi, psi (deg); write to move all six"),
      [&d] {
        AttributeReading out = reading(d);
        out.value = d.latest.valid() ? d.readout.pose(d.place, d.estimate().pose) : Json(nullptr);
        out.w_value = d.readout.pose(d.place, written_target(d));
        out.quality = position_quality(d);
        return out;
      },
      [&d](const Json& value) -> Status {
        if (!value.is_array())
          return Error{reason::kInvalidValue, "position takes 6 numbers (x, y, z mm, theta, phi, psi deg)"};
        return ok_if(run_named(d, "MoveTo", value));
      }).answers_at_once();
}

// Per-axis clients (axis_moves.hpp): which axes move, deferred moves.
void declare_axis_motion(DeviceParts& d) {
  d.schema.add_attribute(info("moving", "bool[6]", "",
                              "per axis (x, y, z, theta, phi, psi): whether it changes along the present path"),
                         value_of(d, [&d] {
                           Json out = Json::array();
                           for (int a = 0; a < 6; ++a) out.push_back(axis_moving(d, a));
                           return out;
                         })).answers_at_once();
  d.schema.add_attribute(
      info("defer", "bool", "",
           "deferred moves: while true, axis writes only set the pending target; writing false moves there"),
      setting_of(d, [&d] { return d.moves.deferring(); }),
      [&d](const Json& value) { return ok_if(run_named(d, "Defer", value)); }).answers_at_once();
  d.schema.add_attribute(info("pending_target", "double[6]", "mm,deg",
                              "the target axis writes have set that no move runs to yet (defer, merge window); "
                              "the set point when none"),
                         value_of(d, [&d] { return d.readout.pose(d.place, written_target(d)); })).answers_at_once();
}

void declare_legs(DeviceParts& d) {
  // Leg readings are relative to wherever the encoders were at power-up until homed.
  d.schema.add_attribute(info("leg_lengths", "double[6]", "mm", "absolute leg lengths from the encoders"), [&d] {
    return legs_reading(d, d.readout.legs(d.estimate().legs.encoder + d.config.geometry.length_at_zero));
  }).answers_at_once();
  d.schema.add_attribute(info("leg_deltas", "double[6]", "mm", "leg length minus the length at zero, from the encoders"),
                         [&d] { return legs_reading(d, d.readout.legs(d.estimate().legs.encoder)); }).answers_at_once();
  d.schema.add_attribute(info("leg_errors", "double[6]", "um", "encoder minus reference leg position"), [&d] {
    // In um on a 1 nm grid: far below an encoder count (50 nm), no float noise.
    LegVector errors = d.supervisor.leg_errors(d.estimate(), d.place.pose(), d.place.pivot()) * 1e3;
    for (int i = 0; i < 6; ++i) errors[i] = on_grid(errors[i], 1e3);
    return legs_reading(d, legs_json(errors));
  }).answers_at_once();
}

// The frames (frames.hpp, docs/frames.md): written at rest, the platform stays where
// it is and the axes report it in the new frames.
void declare_frames(DeviceParts& d) {
  d.schema.add_attribute(
      info("pivot", "double[3]", "mm",
           "rotation centre in the platform frame: the object frame's origin (writing it sets user and object "
           "frames to it, unrotated)"),
      setting_of(d, [&d] {
        const kin::Vec3 c = d.place.pivot();
        return Json{c.x(), c.y(), c.z()};
      }),
      [&d](const Json& value) { return ok_if(run_named(d, "SetPivot", value)); }).answers_at_once();
  for (const bool user : {true, false}) {
    const std::string name = user ? "user_frame" : "object_frame";
    AttributeInfo frame = info(name, "double[6]", "mm,deg",
                               user ? "the user frame U as a pose in the machine frame: the axes are the object in U"
                                    : "the object frame O as a pose in the platform frame: rotations are about its "
                                      "origin");
    d.schema
        .add_attribute(frame, setting_of(d, [&d, user] { return frame_json(user ? d.place.frames().user : d.place.frames().object); }),
                       locked(d, [&d, user](const Json& value) { return write_frame(d, user, value); }))
        .answers_at_once()
        .persist(name, [&d, user, name](const Json& saved) -> Status {
          auto pose = frame_from(name, saved);
          if (!pose) return pose.error();
          d.place.restore_frame(user, pose.value());
          return ok_status();
        });
  }
  d.schema.add_attribute(
      info("machine_position", "double[6]", "mm,deg",
           "the platform in the machine frame (T_MP as x, y, z mm, theta, phi, psi deg), whatever the frames"),
      [&d] {
        AttributeReading out = reading(d);
        if (d.latest.valid()) out.value = d.readout.machine_pose(d.place, d.estimate().pose);
        out.quality = quality_of_estimate(d);
        return out;
      }).answers_at_once();
}

void declare_limits(DeviceParts& d) {
  d.schema
      .add_attribute(info("user_limits", "json", "",
                          "limits of your own on the axes, in the user frame, on top of the machine's: {axis: [min, max]} "
                          "(mm, deg); {} for none"),
                     setting_of(d, [&d] { return d.settings.user_limits.json(); }),
                     locked(d, [&d](const Json& value) { return write_user_limits(d, value); }))
        .answers_at_once()
      .persist("user_limits", [&d](const Json& saved) -> Status {
        // Taken even when the platform is outside them: moves may bring it back in.
        auto limits = UserLimits::from_json(saved);
        if (!limits) return limits.error();
        d.settings.user_limits = limits.value();
        return ok_status();
      });
  d.schema
      .add_attribute(info("positions", "json", "",
                          "stored positions: name -> {pose (user frame), user_frame, object_frame, time}; "
                          "SavePosition, GotoPosition, DeletePosition"),
                     value_of(d, [&d] { return d.positions.json(); }))
        .answers_at_once()
      .persist("positions", [&d](const Json& saved) -> Status {
        auto positions = StoredPositions::from_json(saved);
        if (!positions) return positions.error();
        d.positions = positions.value();
        return ok_status();
      });
  for (const bool is_speed : {true, false}) {
    const LegLimitRange range = leg_limit_range(d, is_speed);
    AttributeInfo limit = is_speed ? info("velocity", "double", "mm/s", "leg speed limit for moves")
                                   : info("acceleration", "double", "mm/s^2", "leg acceleration limit for moves");
    limit.min_value = range.min;
    limit.max_value = range.max;
    d.schema
        .add_attribute(limit, setting_of(d, [&d, is_speed] { return is_speed ? d.settings.speed : d.settings.acceleration; }),
                       locked(d, [&d, is_speed](const Json& value) { return write_leg_limit(d, is_speed, value); }))
        .answers_at_once()
        .persist(is_speed ? "velocity_mm_s" : "acceleration_mm_s2", [&d, is_speed, range](const Json& saved) -> Status {
          const auto n = leg_limit_value(saved, range);
          if (!n) return n.error();
          (is_speed ? d.settings.speed : d.settings.acceleration) = n.value();
          return ok_status();
        });
  }
  d.schema
      .add_attribute(info("thresholds", "json", "",
                          "the supervisor's static (end of move) and dynamic (during a move) thresholds"),
                     value_of(d, [&d] { return d.supervisor.thresholds_json(); }))
        .answers_at_once()
      .persist("thresholds", [&d](const Json& saved) -> Status {
        try {
          d.supervisor.restore_thresholds(saved);
        } catch (const std::exception& e) {
          return Error{reason::kInvalidValue, e.what()};
        }
        return ok_status();
      });
}

}  // namespace

void declare_hexapod_schema(DeviceParts& d) {
  declare_axes(d);
  declare_axis_motion(d);
  declare_legs(d);
  declare_frames(d);
  declare_limits(d);
  declare_state_rows(d);
  declare_command_rows(d);
  d.drive->declare_rows(d.schema, DriveRowContext{.device_name = d.options.name,
                                                  .reading = [&d] { return reading(d); },
                                                  .reported = [&d](const Pose& pose) {
                                                    // The plant's pose is about the configured pivot.
                                                    return d.readout.pose(d.place, d.place.about_our_pivot(pose, d.config.pivot));
                                                  }});
}

}  // namespace hexapod::dev
