#include "axis_moves.hpp"
#include "device_lifecycle.hpp"
#include "device_settings.hpp"
#include "hexapod_schema.hpp"
#include "motion_commands.hpp"

namespace hexapod::dev {

namespace {

// Commands: name, argument, result, description, moves (operator-only), stops (always
// passes), recovers (Init, Reset). Each runs with the device mutex held (run_command),
// but Stop and Abort (stop_now takes it after the drive's call).
void declare_state_commands(DeviceParts& d) {
  DeviceSchema& schema = d.schema;
  schema.add_command({.name = "Init", .in_type = "void", .out_type = "string",
                      .description = "re-initialise: reconnect and configure the drive, clear a fault whose cause is gone",
                      .moves = true, .recovers = true, .verb = "init"},
                     [&d](const Json&) { return recover(d, /*init=*/true); });
  schema.add_command({.name = "On", .in_type = "void", .out_type = "string", .description = "motors on",
                      .moves = true, .verb = "on"},
                     [&d](const Json&) { return motors_on(d); });
  schema.add_command({.name = "Off", .in_type = "void", .out_type = "string",
                      .description = "motors off (the platform holds by its gearboxes)", .moves = true, .verb = "off"},
                     [&d](const Json&) { return motors_off(d); });
}

void declare_move_commands(DeviceParts& d) {
  DeviceSchema& schema = d.schema;
  schema.add_command({.name = "MoveTo", .in_type = "{axis: value} or double[6] (mm, deg)", .out_type = "plan",
                      .description = "absolute straight-line move of any subset of axes", .moves = true,
                      .arg = ArgType::AxisValues, .result = ResultType::Object, .verb = "move"},
                     [&d](const Json& argument) { return move_axes(d, argument, /*relative=*/false); });
  schema.add_command({.name = "MoveRelative", .in_type = "{axis: delta} or double[6] (mm, deg)", .out_type = "plan",
                      .description = "relative move from the set position", .moves = true,
                      .arg = ArgType::AxisValues, .result = ResultType::Object, .verb = "mvr"},
                     [&d](const Json& argument) { return move_axes(d, argument, /*relative=*/true); });
  schema.add_command({.name = "Defer", .in_type = "bool", .out_type = "string",
                      .description = "true: axis writes only set the pending target; false: move there (one move)",
                      .moves = true, .arg = ArgType::Object, .verb = "defer"},
                     [&d](const Json& argument) -> Result<Json> {
                       if (!argument.is_boolean())
                         return Error{reason::kInvalidValue, "Defer takes true or false, got " + argument.dump()};
                       if (auto written = write_defer(d, argument.get<bool>()); !written) return written.error();
                       return Json(argument.get<bool>() ? "deferring: axis writes set the pending target"
                                                        : "defer off: " + d.status.status());
                     });
  schema.add_command({.name = "CheckMove", .in_type = "{axis: value} or double[6] (mm, deg)",
                      .out_type = "{reachable, reasons}", .description = "whether a pose is reachable; moves nothing",
                      .arg = ArgType::AxisValues, .result = ResultType::Reasons, .verb = "check"},
                     [&d](const Json& argument) { return check_move(d, argument); });
  schema.add_command({.name = "Stop", .in_type = "void", .out_type = "string",
                      .description = "orderly stop of all legs together", .stops = true, .verb = "stop"},
                     [&d](const Json&) { return stop_now(d, /*abort=*/false); });
  schema.add_command({.name = "Abort", .in_type = "void", .out_type = "string",
                      .description = "immediate stop of all legs", .stops = true, .verb = "abort"},
                     [&d](const Json&) { return stop_now(d, /*abort=*/true); });
  schema.add_command({.name = "Home", .in_type = "void", .out_type = "string",
                      .description = "find the reference of every leg and go to the home pose", .moves = true,
                      .verb = "home"},
                     [&d](const Json&) { return start_homing(d); });
  schema.add_command({.name = "SetPivot", .in_type = "double[3] (mm)", .out_type = "string",
                      .description = "rotation centre in the platform frame", .moves = true,
                      .arg = ArgType::Doubles, .arg_count = 3},
                     [&d](const Json& argument) { return set_pivot(d, argument); });
  schema.add_command({.name = "Reset", .in_type = "void", .out_type = "string",
                      .description = "clear a FAULT or ALARM whose cause is gone", .moves = true, .recovers = true,
                      .verb = "reset"},
                     [&d](const Json&) { return recover(d, /*init=*/false); });
  schema.add_command({.name = "AdoptPosition", .in_type = "void", .out_type = "{set_position, previous}",
                      .description = "make the measured pose the set point (at rest)", .moves = true,
                      .result = ResultType::Object},
                     [&d](const Json&) { return adopt_position(d); });
}

// Stored positions (Symetrie's and PI's named poses), kept with the frames they were
// saved in: a position saved in other frames goes to the same place of the platform.
void declare_position_commands(DeviceParts& d) {
  DeviceSchema& schema = d.schema;
  schema.add_command(
      {.name = "SavePosition", .in_type = "name, or {name, pose: {axis: value}} (mm, deg)", .out_type = "string",
       .description = "store a named position: the set point, or the pose given (user frame, the axes left out "
                      "from the set point)",
       .moves = true, .arg = ArgType::NameAndAxisValues, .verb = "save"},
      [&d](const Json& argument) { return save_position(d, argument); });
  schema.add_command(
      {.name = "GotoPosition", .in_type = "name", .out_type = "plan",
       .description = "MoveTo a stored position (converted through the machine frame if the frames changed)",
       .moves = true, .arg = ArgType::Object, .result = ResultType::Object, .verb = "goto"},
      [&d](const Json& argument) { return goto_position(d, argument); });
  schema.add_command({.name = "DeletePosition", .in_type = "name", .out_type = "string",
                      .description = "forget a stored position", .moves = true, .arg = ArgType::Object,
                      .verb = "forget"},
                     [&d](const Json& argument) { return delete_position(d, argument); });
  schema.add_command(
      {.name = "Reach", .in_type = "void, or {direction: double[6]} (mm, deg)", .out_type = "{axis: [min, max]}",
       .description = "from the set point: each axis' reachable interval with the others fixed, or the longest "
                      "reachable step along a direction",
       .arg = ArgType::Object, .result = ResultType::Object, .verb = "reach"},
      [&d](const Json& argument) { return reach(d, argument); });
  // For the engineer who replaces a strut (ESRF's MoveActuators).
  schema.add_command(
      {.name = "MoveLegs", .in_type = "double[6]: leg deltas (mm, as leg_deltas reads them)", .out_type = "plan",
       .description = "maintenance: move the legs to these deltas (a straight-line move to the pose they make)",
       .moves = true, .arg = ArgType::Doubles, .arg_count = 6, .result = ResultType::Object},
      [&d](const Json& argument) { return move_legs(d, argument); });
}

// The data recorder (PI's DRC/DRR?), trajectories and fly scans (docs/fly-scans.md).
void declare_recorder_commands(DeviceParts& d) {
  DeviceSchema& schema = d.schema;
  schema.add_command(
      {.name = "Record", .in_type = "{on: bool, clear: bool}", .out_type = "recorder",
       .description = "start (on: true) or stop (on: false) recording every estimate; clear: true empties the ring",
       .moves = true,  // it changes what the lock holder records: operator-only, held back by the lock
       .arg = ArgType::Object, .result = ResultType::Object, .verb = "record"},
      [&d](const Json& argument) -> Result<Json> {
        auto args = record_args(argument);
        if (!args) return args.error();
        return d.recorder.record(args.value(), d.fly.running());
      });
  schema.add_command(
      {.name = "RecordedData", .in_type = "{from: s, to: s, every: n} (drive clock; all optional)",
       .out_type = "{columns, units, rows, next}",
       .description = "the recorder's rows from..to (s, drive clock), every n-th; at most 20000 rows per call, "
                      "next says where to go on",
       .arg = ArgType::Object, .result = ResultType::Object},
      [&d](const Json& argument) -> Result<Json> {
        auto query = recorder_query(argument);
        if (!query) return query.error();
        return d.recorder.recorded(query.value(), d.readout);
      });
  schema.add_command(
      {.name = "Trajectory",
       .in_type = "{points: [{axis: value}, ...], speed: mm/s} or {points, times: [s, ...]}; optional "
                  "overshoot_tolerance: mm, deg",
       .out_type = "plan",
       .description = "one continuous motion through every point (no stop between), from rest to rest; the move "
                      "attribute's via_points say how close it passed each",
       .moves = true, .arg = ArgType::Object, .result = ResultType::Object},
      [&d](const Json& argument) { return start_trajectory(d, argument); });
  schema.add_command(
      {.name = "FlyScan",
       .in_type = "{axes: {axis: [start, end]}, intervals: N, time: s, output: 1-16, pulse_width: s}",
       .out_type = "{message, run_up, duration_s, ...}",
       .description = "fly scan: intervals+1 triggers one every time s at constant speed on the line from start to "
                      "end, with run-up and run-down; returns at once, progress in Status, result in fly_scan",
       .moves = true, .arg = ArgType::Object, .result = ResultType::Object},
      [&d](const Json& argument) -> Result<Json> {
        auto args = fly_scan_args(argument, d.config.workspace);  // FlyScanRun::start judges the state
        if (!args) return args.error();
        return d.fly.start(d, args.value());
      });
  schema.add_command({.name = "State", .in_type = "void", .out_type = "string", .description = "the device state"},
                     [&d](const Json&) -> Result<Json> { return Json(to_string(d.status.state())); });
  schema.add_command({.name = "Status", .in_type = "void", .out_type = "string", .description = "the device status text"},
                     [&d](const Json&) -> Result<Json> { return Json(d.status.status()); });
}

}  // namespace

void declare_command_rows(DeviceParts& d) {
  declare_state_commands(d);
  declare_move_commands(d);
  declare_position_commands(d);
  declare_recorder_commands(d);
}

}  // namespace hexapod::dev
