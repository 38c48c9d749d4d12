// Per-axis motor clients (issue 26, "Done means", first list): grouped writes are one
// straight move, a write during a move retargets it (or is refused and changes nothing),
// deferred moves, per-axis qualities and `moving`, a write that changes nothing, and axis
// limits that follow the pose. hexapodd as a process over the real protocol, on its
// built-in simulator and on galil-sim (a process of its own), both in real time; judged by
// the plant's true pose and the data recorder's rows (per_axis_rig.hpp).
#include <gtest/gtest.h>

#include "per_axis_rig.hpp"

namespace hexapod::test {
namespace {

using std::chrono::milliseconds;

class PerAxisWrites : public ::testing::TestWithParam<PerAxisDrive> {};

constexpr int kX = 0, kY = 1, kZ = 2;

// A reply's result message ("" when none).
std::string message_of(const json& reply) {
  if (!reply.contains("result") || !reply["result"].is_object()) return "";
  return reply["result"].value("message", "");
}

bool starts_with(const std::string& s, const std::string& prefix) { return s.rfind(prefix, 0) == 0; }

void start_recording(LineClient& c) {
  const json r = command(c, "Record", {{"on", true}, {"clear", true}});
  ASSERT_TRUE(r.value("ok", false)) << r.dump();
}

std::vector<RecordedRow> stop_recording(LineClient& c) {
  const json r = command(c, "Record", {{"on", false}});
  EXPECT_TRUE(r.value("ok", false)) << r.dump();
  return recorded_rows(c);
}

// The legs over a recorded move: the commanded legs (the plan's reference: encoder minus
// leg error) and the encoders accelerate within the configured limit, and no leg is ever
// further from its reference than the dynamic leg threshold (the supervisor's own bound).
// Second differences over 50 ms on each side for the reference, 40 ms for the encoders
// (coarse enough for their 0.1 um counts and the backlash taken up at a reversal: a plain
// 2 mm z move reads 2.1 on the simulator, 2.4 on galil-sim, for a limit of 2). A velocity
// step dv reads about dv / span: 0.05 mm/s (of up to 0.9 mm/s) is caught on the
// reference, 0.2 mm/s on the encoders. The reference is judged within each plan, the
// encoders across plans (peak_leg_acceleration).
void expect_legs_within_limits(const std::vector<RecordedRow>& rows, double limit, double leg_threshold,
                               const char* drive) {
  ASSERT_GT(rows.size(), 200u) << "the recorder holds too few rows";
  const PeakAcceleration commanded = peak_leg_acceleration(rows, 0.05, /*reference=*/true);
  EXPECT_LE(commanded.value, 1.25 * limit + 0.1)
      << "commanded leg " << commanded.leg + 1 << " accelerates at " << commanded.value << " mm/s^2 at t = "
      << commanded.time << " s (limit " << limit << " mm/s^2)";
  const PeakAcceleration measured = peak_leg_acceleration(rows, 0.04, /*reference=*/false);
  EXPECT_LE(measured.value, 2.5 * limit)
      << "leg " << measured.leg + 1 << " (encoder) accelerates at " << measured.value << " mm/s^2 at t = "
      << measured.time << " s (limit " << limit << " mm/s^2)";
  const WorstLegError error = worst_leg_error(rows);
  EXPECT_LE(error.value, leg_threshold)
      << "leg " << error.leg + 1 << " is " << error.value * 1e3 << " um from its reference at t = "
      << rows[error.row].time << " s (row " << error.row << " of " << rows.size() << "; encoder "
      << rows[error.row].legs[error.leg] << " mm, reference " << rows[error.row].reference[error.leg]
      << " mm); the dynamic threshold is " << leg_threshold * 1e3 << " um";
  std::printf("[ measured ] %s: peak leg acceleration commanded %.3f mm/s^2 (leg %d), encoders %.3f mm/s^2 (leg %d); "
              "limit %.3f; worst leg error %.2f um\n",
              drive, commanded.value, commanded.leg + 1, measured.value, measured.leg + 1, limit, error.value * 1e3);
}

// Every recorded row on the straight line from `from` to `to`: the plan's reference
// within the static thresholds; the estimate within the dynamic ones (the supervisor's
// "on its line": even a lone MoveTo's estimate strays 6 to 7 static thresholds off the
// line while it moves, on both drives, tracking the S-curve).
void expect_on_the_line(const std::vector<RecordedRow>& rows, const Pose6& from, const Pose6& to,
                        const Pose6& static_thr, const Pose6& dynamic_thr, const char* drive) {
  ASSERT_GT(rows.size(), 100u) << "the recorder holds too few rows";
  const OffLine reference = worst_off_line(rows, from, to, static_thr, /*reference=*/true);
  EXPECT_LE(reference.worst, 1.0) << "the plan's reference at row " << reference.row << " of " << reference.rows
                                  << " lies " << reference.worst << " static thresholds off the line "
                                  << pose_text(from) << " -> " << pose_text(to) << ": "
                                  << pose_text(rows[reference.row].set_axes);
  const OffLine estimate = worst_off_line(rows, from, to, dynamic_thr, /*reference=*/false);
  EXPECT_LE(estimate.worst, 1.0) << "the estimate at row " << estimate.row << " lies " << estimate.worst
                                 << " dynamic thresholds off the line: " << pose_text(rows[estimate.row].axes);
  const OffLine estimate_static = worst_off_line(rows, from, to, static_thr, /*reference=*/false);
  std::printf("[ measured ] %s: %zu rows; off the line: reference %.3f static thresholds, estimate %.3f static "
              "(%.4f dynamic)\n",
              drive, rows.size(), reference.worst, estimate_static.worst, estimate.worst);
}

// The end of a move: ON (no FAULT, no ALARM), the estimate and the plant's true pose
// within the static thresholds of `target`.
void expect_at_rest_on(PerAxisRig& rig, LineClient& c, const Pose6& target, const Pose6& thresholds) {
  EXPECT_EQ(wait_done(c), "ON") << status_of(c);
  EXPECT_EQ(off_by_more(position(c), target, thresholds), "") << "the estimate";
  EXPECT_EQ(off_by_more(rig.truth(c), target, thresholds), "") << "the plant's true pose";
}

// MoveTo z = `z`; its reply's seconds until the motion starts plus half its duration.
double start_z_move(LineClient& c, double z) {
  const json r = command(c, "MoveTo", {{"z", z}});
  EXPECT_TRUE(r.value("ok", false)) << r.dump();
  if (!r.value("ok", false)) return 0;
  const json& result = r["result"];
  return result.value("starts_in_s", 0.0) + 0.5 * result.value("duration_s", 0.0);
}

// x written, then y from another client 2 ms later (measured after the second send); the
// gap in ms, or a negative number when a reply was an error.
double write_x_then_y(LineClient& x_motor, LineClient& y_motor, double x, double y) {
  const auto sent_x = Clock::now();
  EXPECT_TRUE(x_motor.send_line(json{{"id", 1}, {"op", "write"}, {"attr", "x"}, {"value", x}}.dump()));
  while (Clock::now() < sent_x + milliseconds(2)) {
  }  // a spin: a sleep may overshoot by a millisecond or more on a busy machine
  EXPECT_TRUE(y_motor.send_line(json{{"id", 2}, {"op", "write"}, {"attr", "y"}, {"value", y}}.dump()));
  const double gap_ms = std::chrono::duration<double, std::milli>(Clock::now() - sent_x).count();
  const auto x_reply = x_motor.read_line(milliseconds(5000));
  const auto y_reply = y_motor.read_line(milliseconds(5000));
  const bool ok = x_reply && y_reply && json::parse(*x_reply).value("ok", false) && json::parse(*y_reply).value("ok", false);
  EXPECT_TRUE(ok) << x_reply.value_or("no reply to x") << " " << y_reply.value_or("no reply to y") << " (y sent "
                  << gap_ms << " ms after x)";
  return ok ? gap_ms : -1;
}

TEST_P(PerAxisWrites, TwoWritesTwoMillisecondsApartAreOneStraightMove) {
  PerAxisRig rig("per_axis_merge", GetParam());
  LineClient c = rig.client();
  LineClient other = rig.client();  // y's motor: a client of its own
  ASSERT_EQ(state_of(c), "ON") << status_of(c);
  const Pose6 thresholds = static_thresholds(c);
  // On a loaded machine the test itself may be descheduled between the two sends: a try
  // whose writes were not 2 to 4 ms apart proves nothing and is made again, to a new
  // target (at most 8 tries).
  for (int attempt = 0; attempt < 8; ++attempt) {
    const Pose6 start = set_point(c);
    const Pose6 target = with(with(start, kX, 0.3 + 0.1 * attempt), kY, 0.2 + 0.1 * attempt);
    const int moves_before = supervisor_count(c, "moves");
    const int retargets_before = supervisor_count(c, "retargets");
    start_recording(c);
    const double gap_ms = write_x_then_y(c, other, target[kX], target[kY]);
    ASSERT_GE(gap_ms, 0);
    expect_at_rest_on(rig, c, target, thresholds);
    if (gap_ms > 4.0) {
      std::printf("[ retry    ] y was sent %.2f ms after x, not 2: again\n", gap_ms);
      continue;
    }
    EXPECT_EQ(supervisor_count(c, "moves"), moves_before + 1) << "two writes 2 ms apart are one move";
    EXPECT_EQ(supervisor_count(c, "retargets"), retargets_before) << "y joined x's move: no retarget";
    expect_on_the_line(stop_recording(c), start, target, thresholds, dynamic_thresholds(c), to_string(GetParam()));
    return;
  }
  FAIL() << "in 8 tries the test never sent y within 4 ms of x: the machine is too loaded to judge";
}

TEST_P(PerAxisWrites, RetargetingTheMovingAxisAtMidMove) {
  PerAxisRig rig("per_axis_retarget_z", GetParam());
  LineClient c = rig.client();
  ASSERT_EQ(state_of(c), "ON") << status_of(c);
  const Pose6 thresholds = static_thresholds(c);
  const Pose6 start = set_point(c);
  const double limit = acceleration_limit(c);
  const int retargets_before = supervisor_count(c, "retargets");
  start_recording(c);

  const auto asked = Clock::now();
  const double half = start_z_move(c, start[kZ] + 2.0);
  ASSERT_GT(half, 0.3);
  std::this_thread::sleep_until(asked + std::chrono::duration<double>(half));
  const double z_then = rig.truth(c)[kZ];
  const json r = write(c, "z", start[kZ] + 1.0);
  ASSERT_TRUE(r.value("ok", false)) << r.dump();
  EXPECT_TRUE(starts_with(status_of(c), "retargeting")) << status_of(c);
  EXPECT_GT(z_then - start[kZ], 0.3) << "the retarget came at mid-move";
  EXPECT_LT(z_then - start[kZ], 1.7) << "the retarget came at mid-move";

  expect_at_rest_on(rig, c, with(start, kZ, start[kZ] + 1.0), thresholds);
  EXPECT_EQ(supervisor_count(c, "retargets"), retargets_before + 1);
  EXPECT_EQ(readings(c, {"move"})["move"]["value"].value("retargets", -1), 1) << "the move attribute counts it";
  expect_legs_within_limits(stop_recording(c), limit, dynamic_leg_threshold(c), to_string(GetParam()));
}

TEST_P(PerAxisWrites, RetargetingAnotherAxisDuringAZMove) {
  PerAxisRig rig("per_axis_retarget_x", GetParam());
  LineClient c = rig.client();
  ASSERT_EQ(state_of(c), "ON") << status_of(c);
  const Pose6 thresholds = static_thresholds(c);
  const Pose6 start = set_point(c);
  const double limit = acceleration_limit(c);
  const int retargets_before = supervisor_count(c, "retargets");
  start_recording(c);

  const auto asked = Clock::now();
  const double half = start_z_move(c, start[kZ] + 2.0);
  ASSERT_GT(half, 0.3);
  std::this_thread::sleep_until(asked + std::chrono::duration<double>(half));
  const json r = command(c, "MoveTo", {{"x", 0.5}});
  ASSERT_TRUE(r.value("ok", false)) << r.dump();
  EXPECT_TRUE(starts_with(message_of(r), "retargeting:")) << r.dump();
  EXPECT_TRUE(starts_with(status_of(c), "retargeting")) << status_of(c);

  expect_at_rest_on(rig, c, with(with(start, kZ, start[kZ] + 2.0), kX, 0.5), thresholds);
  EXPECT_EQ(supervisor_count(c, "retargets"), retargets_before + 1);
  EXPECT_EQ(readings(c, {"move"})["move"]["value"].value("retargets", -1), 1) << "the move attribute counts it";
  expect_legs_within_limits(stop_recording(c), limit, dynamic_leg_threshold(c), to_string(GetParam()));
}

TEST_P(PerAxisWrites, ARefusedRetargetLeavesTheRunningMoveUnchanged) {
  PerAxisRig rig("per_axis_refused", GetParam());
  LineClient c = rig.client();
  ASSERT_EQ(state_of(c), "ON") << status_of(c);
  const Pose6 thresholds = static_thresholds(c);
  const Pose6 start = set_point(c);
  ASSERT_TRUE(write(c, "user_limits", {{"y", {-1.0, 1.0}}}).value("ok", false));
  const int moves_before = supervisor_count(c, "moves");
  const int retargets_before = supervisor_count(c, "retargets");
  start_recording(c);

  const auto asked = Clock::now();
  const double half = start_z_move(c, start[kZ] + 2.0);
  ASSERT_GT(half, 0.3);
  std::this_thread::sleep_until(asked + std::chrono::duration<double>(0.6 * half));
  // Beyond x's machine range (+-10 mm): refused, naming the axis, the value and the limit.
  const json beyond_range = write(c, "x", 20.0);
  ASSERT_FALSE(beyond_range.value("ok", true)) << beyond_range.dump();
  const std::string range_error = beyond_range["error"].value("desc", "");
  EXPECT_NE(range_error.find("x = 20"), std::string::npos) << range_error;
  EXPECT_NE(range_error.find("10 mm"), std::string::npos) << range_error;
  // Beyond the user limit on y.
  const json beyond_user = command(c, "MoveTo", {{"y", 1.5}});
  ASSERT_FALSE(beyond_user.value("ok", true)) << beyond_user.dump();
  const std::string user_error = beyond_user["error"].value("desc", "");
  EXPECT_NE(user_error.find("user limit 1 mm"), std::string::npos) << user_error;
  EXPECT_EQ(state_of(c), "MOVING") << "the move goes on";
  EXPECT_FALSE(starts_with(status_of(c), "retargeting")) << status_of(c);

  const Pose6 target = with(start, kZ, start[kZ] + 2.0);
  expect_at_rest_on(rig, c, target, thresholds);
  EXPECT_EQ(supervisor_count(c, "moves"), moves_before + 1);
  EXPECT_EQ(supervisor_count(c, "retargets"), retargets_before) << "no retarget counted";
  EXPECT_EQ(readings(c, {"move"})["move"]["value"].value("retargets", -1), 0) << "the move attribute's count";
  expect_on_the_line(stop_recording(c), start, target, thresholds, dynamic_thresholds(c), to_string(GetParam()));
}

TEST_P(PerAxisWrites, DeferredWritesMoveNothingUntilDeferIsWrittenFalse) {
  PerAxisRig rig("per_axis_defer", GetParam());
  LineClient c = rig.client();
  ASSERT_EQ(state_of(c), "ON") << status_of(c);
  const Pose6 thresholds = static_thresholds(c);
  const Pose6 start = set_point(c);
  const Pose6 true_start = rig.truth(c);
  const int moves_before = supervisor_count(c, "moves");

  ASSERT_TRUE(write(c, "defer", true).value("ok", false));
  ASSERT_TRUE(write(c, "x", 0.2).value("ok", false));
  ASSERT_TRUE(write(c, "y", 0.1).value("ok", false));
  const json refused = write(c, "x", 20.0);  // refused: changes nothing pending
  EXPECT_FALSE(refused.value("ok", true)) << refused.dump();
  sleep_s(0.2);
  const Pose6 target = with(with(start, kX, 0.2), kY, 0.1);
  EXPECT_EQ(state_of(c), "ON") << status_of(c);
  EXPECT_EQ(off_by_more(rig.truth(c), true_start, thresholds), "") << "nothing moved";
  EXPECT_EQ(supervisor_count(c, "moves"), moves_before);
  EXPECT_EQ(off_by_more(pose_of(readings(c, {"pending_target"})["pending_target"]["value"]), target,
                        {1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6}),
            "")
      << "pending_target";

  start_recording(c);
  ASSERT_TRUE(write(c, "defer", false).value("ok", false));
  EXPECT_EQ(state_of(c), "MOVING");
  expect_at_rest_on(rig, c, target, thresholds);
  EXPECT_EQ(supervisor_count(c, "moves"), moves_before + 1) << "one move to both";
  expect_on_the_line(stop_recording(c), start, target, thresholds, dynamic_thresholds(c), to_string(GetParam()));
}

TEST_P(PerAxisWrites, OnlyTheMovingAxisReadsChangingAndItsDoneFollowsItsValue) {
  PerAxisRig rig("per_axis_quality", GetParam());
  LineClient c = rig.client();
  ASSERT_EQ(state_of(c), "ON") << status_of(c);
  const Pose6 thresholds = static_thresholds(c);
  const Pose6 start = set_point(c);
  const std::vector<bool> only_z = {false, false, true, false, false, false};

  ASSERT_TRUE(write(c, "z", start[kZ] + 1.0).value("ok", false));
  struct Sample {
    std::string state, x_quality, z_quality;
    double z = 0;
    std::vector<bool> moving;
  };
  std::vector<Sample> samples;
  for (int i = 0; i < 1500; ++i) {  // every ~10 ms, at most 15 s and more than the move
    const json v = readings(c, {"State", "x", "z", "moving"});
    ASSERT_FALSE(v.empty()) << "State, x, z and moving cannot be read";
    Sample s{v["State"]["value"].get<std::string>(), v["x"]["quality"].get<std::string>(),
             v["z"]["quality"].get<std::string>(), v["z"]["value"].get<double>(),
             v["moving"]["value"].is_array() ? v["moving"]["value"].get<std::vector<bool>>() : std::vector<bool>{}};
    samples.push_back(s);
    if (s.state != "MOVING" && samples.size() > 20) break;
    std::this_thread::sleep_for(milliseconds(10));
  }
  ASSERT_GT(samples.size(), 20u);
  EXPECT_EQ(samples.front().state, "MOVING");
  EXPECT_EQ(samples.front().moving, only_z) << "moving right after the write";
  int mid_move = 0;
  std::string first_wrong, first_done_early;  // the first sample of each kind that breaks the rule
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const Sample& s = samples[i];
    const std::string where = "sample " + std::to_string(i) + " (z = " + std::to_string(s.z) + ")";
    if (s.state == "MOVING" && s.z > start[kZ] + 0.01 && s.z < start[kZ] + 0.99) {
      ++mid_move;
      if (first_wrong.empty() && (s.x_quality != "VALID" || s.z_quality != "CHANGING" || s.moving != only_z))
        first_wrong = where + ": x " + s.x_quality + ", z " + s.z_quality + ", moving " + json(s.moving).dump();
    }
    // Never done while the value still changes: once z reads not moving, it stays put.
    if (s.moving.size() == 6 && !s.moving[kZ] && first_done_early.empty())
      for (std::size_t j = i + 1; j < samples.size(); ++j)
        if (std::abs(samples[j].z - s.z) > thresholds[kZ]) {
          first_done_early = where + " read z not moving, then z = " + std::to_string(samples[j].z) + " at sample " +
                             std::to_string(j);
          break;
        }
  }
  EXPECT_EQ(first_wrong, "") << "during the z move: x VALID, z CHANGING, moving only z";
  EXPECT_EQ(first_done_early, "");
  EXPECT_GT(mid_move, 10) << "too few samples during the move";
  EXPECT_EQ(samples.back().state, "ON");
  EXPECT_EQ(samples.back().moving, std::vector<bool>(6, false));
  EXPECT_EQ(samples.back().z_quality, "VALID");
  EXPECT_EQ(off_by_more(rig.truth(c), with(start, kZ, start[kZ] + 1.0), thresholds), "");
}

// Writes that change nothing: nothing moves, no move is counted, the state stays ON, and
// the reply says so. `target` is where the platform stands (its set point), as a client
// writes it.
void expect_nothing_moves(PerAxisRig& rig, LineClient& c, const Pose6& target, const Pose6& thresholds) {
  const Pose6 true_before = rig.truth(c);
  const int moves_before = supervisor_count(c, "moves");
  ASSERT_TRUE(write(c, "z", target[kZ]).value("ok", false));
  EXPECT_EQ(state_of(c), "ON") << "after writing z its set point " << target[kZ] << ": " << status_of(c);
  const json same = command(c, "MoveTo", {{"z", target[kZ]}});
  ASSERT_TRUE(same.value("ok", false)) << same.dump();
  EXPECT_TRUE(starts_with(message_of(same), "nothing to move")) << same.dump().substr(0, 600);
  EXPECT_EQ(same["result"].value("moved", true), false) << same.dump().substr(0, 600);
  const json all_six = command(c, "MoveTo", json(target));
  ASSERT_TRUE(all_six.value("ok", false)) << all_six.dump();
  EXPECT_EQ(all_six["result"].value("moved", true), false) << all_six.dump().substr(0, 600);
  EXPECT_EQ(state_of(c), "ON") << status_of(c);
  sleep_s(0.2);
  EXPECT_EQ(supervisor_count(c, "moves"), moves_before) << "no move counted";
  EXPECT_EQ(off_by_more(rig.truth(c), true_before, thresholds), "") << "nothing moved";
}

TEST_P(PerAxisWrites, AWriteThatChangesNothingMovesNothing) {
  PerAxisRig rig("per_axis_same_value", GetParam());
  LineClient c = rig.client();
  ASSERT_EQ(state_of(c), "ON") << status_of(c);
  const Pose6 thresholds = static_thresholds(c);
  // After a move to typed values the set point is what a client reads and writes back.
  const Pose6 typed = {0.0, 0.0, 1.0, 0.0, 0.0, 0.0};
  ASSERT_TRUE(command(c, "MoveTo", json(typed)).value("ok", false));
  expect_at_rest_on(rig, c, typed, thresholds);
  {
    SCOPED_TRACE("at a set point of typed values");
    expect_nothing_moves(rig, c, typed, thresholds);
  }

  // During a move, the target it already has: a no-op, not a retarget.
  const int moves_before = supervisor_count(c, "moves");
  const int retargets_before = supervisor_count(c, "retargets");
  ASSERT_GT(start_z_move(c, 2.0), 0.1);
  sleep_s(0.2);
  const json again = command(c, "MoveTo", {{"z", 2.0}});
  ASSERT_TRUE(again.value("ok", false)) << again.dump();
  EXPECT_NE(message_of(again).find("already the target"), std::string::npos) << again.dump();
  EXPECT_EQ(again["result"].value("moved", true), false) << again.dump();
  expect_at_rest_on(rig, c, with(typed, kZ, 2.0), thresholds);
  EXPECT_EQ(supervisor_count(c, "retargets"), retargets_before);
  EXPECT_EQ(supervisor_count(c, "moves"), moves_before + 1);
}

TEST_P(PerAxisWrites, AWriteOfTheSetPointAsReadMovesNothing) {
  // At start-up the set point is the measured pose, off the readings' grid (0.1 um, 1e-6
  // deg): a client reads it rounded and writes it back, a change far below the axes'
  // resolution (1 um, 0.5 urad) that nothing can move by.
  PerAxisRig rig("per_axis_same_read", GetParam());
  LineClient c = rig.client();
  ASSERT_EQ(state_of(c), "ON") << status_of(c);
  expect_nothing_moves(rig, c, set_point(c), static_thresholds(c));
}

// An axis' AttributeInfo from `info`.
json info_of(LineClient& c, const std::string& attr) {
  const json r = ask(c, {{"id", 970}, {"op", "info"}, {"attrs", {attr}}});
  EXPECT_TRUE(r.value("ok", false)) << r.dump();
  return r.value("ok", false) && !r["attributes"].empty() ? r["attributes"][0] : json::object();
}

TEST_P(PerAxisWrites, AxisLimitsFollowThePoseAndTheMachineRangeStaysInInfo) {
  // Legs of +-5 mm: near home, theta's and phi's reach depends on z (at z = 0 theta
  // reaches +-0.907 deg, at z = 2 mm +-0.560 deg); x's stays its machine range.
  PerAxisRig rig("per_axis_limits", GetParam(), /*stroke_mm=*/5.0);
  LineClient c = rig.client();
  ASSERT_EQ(state_of(c), "ON") << status_of(c);
  const Pose6 thresholds = static_thresholds(c);
  const Pose6 start = set_point(c);
  const Pose6 machine = {10, 5, 40, 2, 2, 2};                // config/m3.json, mm and deg
  const Pose6 resolution = {1e-3, 1e-3, 1e-3, 1e-5, 1e-5, 1e-5};  // a reading's step (1 um, ~0.5 urad)

  // Each axis' info min_value/max_value is Reach's interval; machine_min/max_value the range.
  auto expect_limits_are_reach = [&](const std::string& when) -> std::array<double, 2> {
    SCOPED_TRACE(when);
    const json reach = command(c, "Reach");
    EXPECT_TRUE(reach.value("ok", false)) << reach.dump();
    for (int a = 0; a < 6 && reach.value("ok", false); ++a) {
      const json info = info_of(c, kAxes[a]);
      const json& interval = reach["result"][kAxes[a]];
      EXPECT_TRUE(info["min_value"].is_number() && info["max_value"].is_number()) << info.dump();
      if (!info["min_value"].is_number() || !info["max_value"].is_number()) continue;
      EXPECT_NEAR(info["min_value"].get<double>(), interval[0].get<double>(), resolution[a]) << kAxes[a] << " " << info.dump();
      EXPECT_NEAR(info["max_value"].get<double>(), interval[1].get<double>(), resolution[a]) << kAxes[a] << " " << info.dump();
      EXPECT_EQ(info.value("machine_min_value", 0.0), -machine[a]) << info.dump();
      EXPECT_EQ(info.value("machine_max_value", 0.0), machine[a]) << info.dump();
    }
    const json theta = info_of(c, "theta");
    return {theta.value("min_value", std::nan("")), theta.value("max_value", std::nan(""))};
  };
  const auto theta_at_home = expect_limits_are_reach("at the start");
  EXPECT_LT(theta_at_home[1], 1.9) << "theta's reach, not its machine range";

  // A user limit on x is x's limit (Reach includes user limits).
  ASSERT_TRUE(write(c, "user_limits", {{"x", {-1.0, 1.5}}}).value("ok", false));
  const json x_info = info_of(c, "x");
  EXPECT_NEAR(x_info.value("min_value", 0.0), -1.0, resolution[kX]) << x_info.dump();
  EXPECT_NEAR(x_info.value("max_value", 0.0), 1.5, resolution[kX]) << x_info.dump();
  expect_limits_are_reach("after user_limits");
  ASSERT_TRUE(write(c, "user_limits", json::object()).value("ok", false));

  // z moves: theta's reach is what z leaves it.
  ASSERT_GT(start_z_move(c, start[kZ] + 2.0), 0.1);
  expect_at_rest_on(rig, c, with(start, kZ, start[kZ] + 2.0), thresholds);
  const auto theta_at_z2 = expect_limits_are_reach("after a z move");
  EXPECT_LT(theta_at_z2[1], theta_at_home[1] - 0.1) << "theta's max_value followed the z move";
  EXPECT_GT(theta_at_z2[0], theta_at_home[0] + 0.1) << "theta's min_value followed the z move";
}

INSTANTIATE_TEST_SUITE_P(Drives, PerAxisWrites, ::testing::Values(PerAxisDrive::sim, PerAxisDrive::galil),
                         [](const ::testing::TestParamInfo<PerAxisDrive>& p) { return std::string(to_string(p.param)); });

}  // namespace
}  // namespace hexapod::test
