// The one plan sequence of both drives, over a fake controller port: stage order,
// PVT top-up within the controller's buffer, the plan's own clock across stages, and
// a refused step ending the sequence with the port's error.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "../kinematics/test_support.hpp"
#include "hexapod/devices/plan_sequencer.hpp"
#include "hexapod/kinematics/inverse.hpp"
#include "hexapod/motion/planner.hpp"
#include "hexapod/motion/controller_limits.hpp"

namespace hexapod::dev {
namespace {

// Records every call as a short line; the master moves while `master_runs`; a call
// whose line starts with `refuse` is refused.
struct FakeControllerPort final : ControllerPort {
  std::vector<std::string> calls;
  double time = 0;             // s, the controller clock now() reads
  bool master_runs = false;
  std::int64_t master_at = 0;  // master counts _TPM reads
  std::array<std::size_t, 6> executed{};
  std::array<std::size_t, 6> segments_sent{};
  std::string refuse;

  DriveResult record(const std::string& line) {
    calls.push_back(line);
    if (!refuse.empty() && line.rfind(refuse, 0) == 0) return {DriveStatus::rejected, "'" + line + "': refused"};
    return drive_ok();
  }
  double now() override { return time; }
  DriveResult begin_take_up(const motion::TakeUp& t, bool& started) override {
    started = false;
    for (auto s : t.steps) started = started || s != 0;
    return record(started ? "take-up" : "no take-up");
  }
  DriveResult load_cam(const motion::CamMove& cam) override {
    return record("load " + std::to_string(cam.master.distance_counts));
  }
  DriveResult prepare_master(const motion::CamMove& cam) override {
    return record("master " + std::to_string(cam.master.distance_counts));
  }
  DriveResult start_cam(double& started) override {
    started = -1;
    return record("start cam");
  }
  DriveResult master_moving(bool& moving) override {
    moving = master_runs;
    return drive_ok();
  }
  DriveResult master_position(std::int64_t& counts) override {
    counts = master_at;
    return drive_ok();
  }
  DriveResult disengage_cam(std::int64_t at) override { return record("EQ " + std::to_string(at)); }
  DriveResult disable_cam() override { return record("EB0"); }
  DriveResult clear_pvt() override { return record("clear pvt"); }
  DriveResult pvt_executed(std::array<std::size_t, 6>& segments) override {
    segments = executed;
    return record("executed?");
  }
  DriveResult send_pvt(int leg, const motion::PvtSegment&) override {
    ++segments_sent[static_cast<std::size_t>(leg)];
    return drive_ok();
  }
  DriveResult end_pvt(int leg) override { return record("end pvt " + std::to_string(leg)); }
  DriveResult begin_pvt(double& started) override {
    started = -1;
    return record("BT");
  }
  DriveResult stop_master() override { return record("STM"); }
  DriveResult stop_all() override { return record("ST all"); }
  DriveResult stop_all_braking(const motion::LegSteps& d) override {
    braking = d;
    return record("ST braking");
  }
  motion::LegSteps braking{};
};

motion::CamMove sequencer_cam_move(std::int64_t distance, double start_time_s) {
  motion::CamMove cam;
  cam.master.distance_counts = distance;
  cam.start_time_s = start_time_s;
  cam.interval_counts = 10;
  cam.motor_steps.assign(2, {});
  return cam;
}

motion::MovePlan sequencer_cam_plan(bool take_up) {
  motion::MovePlan plan;
  plan.mode = motion::ExecutionMode::ecam;
  if (take_up) plan.take_up.steps[2] = 40;
  plan.cam_moves = {sequencer_cam_move(1000, 0.5), sequencer_cam_move(2000, 2.0)};
  return plan;
}

motion::MovePlan sequencer_pvt_plan(std::size_t segments) {
  motion::MovePlan plan;
  plan.mode = motion::ExecutionMode::pvt;
  plan.pvt.start_time_s = 0.25;
  for (auto& leg : plan.pvt.legs) leg.assign(segments, motion::PvtSegment{1, 0, 8});
  return plan;
}

TEST(PlanSequencer, TakeUpThenEachCamThenDone) {
  FakeControllerPort port;
  PlanSequencer seq(port);
  ASSERT_TRUE(seq.begin(sequencer_cam_plan(true)).ok());
  // The first table and master move go ahead of the take-up; nothing starts the cam yet.
  EXPECT_EQ(port.calls, (std::vector<std::string>{"load 1000", "master 1000", "take-up"}));
  EXPECT_EQ(seq.stage(), PlanSequencer::Stage::take_up);
  ASSERT_TRUE(seq.step(0.1, /*legs_moving=*/true).ok());
  EXPECT_EQ(port.calls.size(), 3u);
  port.calls.clear();
  ASSERT_TRUE(seq.step(0.2, false).ok());
  EXPECT_EQ(port.calls, (std::vector<std::string>{"start cam"}));
  EXPECT_EQ(seq.stage(), PlanSequencer::Stage::cam);
  port.master_runs = true;
  port.calls.clear();
  ASSERT_TRUE(seq.step(0.3, true).ok());
  EXPECT_TRUE(port.calls.empty());
  port.master_runs = false;
  ASSERT_TRUE(seq.step(0.4, true).ok());
  // The first cam ends at its table's span; the second is loaded and started at once.
  EXPECT_EQ(port.calls, (std::vector<std::string>{"EQ 1000", "EB0", "load 2000", "master 2000", "start cam"}));
  EXPECT_TRUE(seq.running());
  port.calls.clear();
  ASSERT_TRUE(seq.step(0.5, true).ok());
  EXPECT_EQ(port.calls, (std::vector<std::string>{"EQ 2000", "EB0"}));
  EXPECT_FALSE(seq.running());
}

TEST(PlanSequencer, WithoutTakeUpTheCamStartsAtOnce) {
  FakeControllerPort port;
  PlanSequencer seq(port);
  ASSERT_TRUE(seq.begin(sequencer_cam_plan(false)).ok());
  EXPECT_EQ(port.calls, (std::vector<std::string>{"load 1000", "master 1000", "no take-up", "start cam"}));
  EXPECT_EQ(seq.stage(), PlanSequencer::Stage::cam);
}

TEST(PlanSequencer, PlanTimeLeavesOutTheLatencyBetweenStages) {
  FakeControllerPort port;
  PlanSequencer seq(port);
  port.time = 10.0;
  ASSERT_TRUE(seq.begin(sequencer_cam_plan(true)).ok());
  EXPECT_NEAR(*seq.plan_time(10.3), 0.3, 1e-9);  // the take-up runs from plan time 0
  // The take-up ended late (host latency): the cam's start is its own plan time.
  port.time = 11.0;
  ASSERT_TRUE(seq.step(11.0, false).ok());
  EXPECT_NEAR(*seq.plan_time(11.0), 0.5, 1e-9);
  EXPECT_NEAR(*seq.plan_time(12.0), 1.5, 1e-9);
  port.time = 13.0;
  ASSERT_TRUE(seq.step(13.0, true).ok());  // the first cam is over: the second starts
  EXPECT_NEAR(*seq.plan_time(13.25), 2.25, 1e-9);
  ASSERT_TRUE(seq.step(14.0, true).ok());
  EXPECT_FALSE(seq.running());
  // The clock outlives the move, until forgotten.
  EXPECT_NEAR(*seq.plan_time(14.0), 3.0, 1e-9);
  seq.forget_clock();
  EXPECT_FALSE(seq.plan_time(14.0));
}

TEST(PlanSequencer, AnUnreadableClockTakesTheNextStepsTime) {
  FakeControllerPort port;
  PlanSequencer seq(port);
  port.time = -1;
  ASSERT_TRUE(seq.begin(sequencer_cam_plan(false)).ok());
  EXPECT_NEAR(*seq.plan_time(5.0), 0.5, 1e-9);
  port.master_runs = true;
  ASSERT_TRUE(seq.step(5.0, true).ok());
  EXPECT_NEAR(*seq.plan_time(5.5), 1.0, 1e-9);
}

TEST(PlanSequencer, PvtIsToppedUpWithinTheBufferUntilTheLegsStop) {
  FakeControllerPort port;
  PlanSequencer seq(port);
  const std::size_t total = 600;
  const auto buffer = static_cast<std::size_t>(motion::galil::kPvtMaxBuffered);
  // A stale count of executed segments (from an earlier PVT move) is not asked before BT.
  port.executed.fill(500);
  ASSERT_TRUE(seq.begin(sequencer_pvt_plan(total)).ok());
  EXPECT_EQ(port.calls, (std::vector<std::string>{"clear pvt", "no take-up", "BT"}));
  EXPECT_EQ(port.segments_sent[0], buffer);
  EXPECT_NEAR(*seq.plan_time(0.0), 0.25, 1e-9);
  port.executed.fill(100);
  ASSERT_TRUE(seq.step(0.1, true).ok());
  EXPECT_EQ(port.segments_sent[5], 100 + buffer);
  port.executed.fill(total - 10);
  port.calls.clear();
  ASSERT_TRUE(seq.step(0.2, true).ok());
  EXPECT_EQ(port.segments_sent[3], total);
  EXPECT_EQ(port.calls.size(), 7u);  // executed?, then each leg's end marker
  EXPECT_EQ(port.calls.back(), "end pvt 5");
  ASSERT_TRUE(seq.step(0.3, false).ok());
  EXPECT_FALSE(seq.running());
}

TEST(PlanSequencer, StopDuringACamStopsTheMasterThenEndsTheCamWhereItStands) {
  FakeControllerPort port;
  PlanSequencer seq(port);
  ASSERT_TRUE(seq.begin(sequencer_cam_plan(false)).ok());
  port.calls.clear();
  ASSERT_TRUE(seq.stop().ok());
  EXPECT_EQ(port.calls, (std::vector<std::string>{"STM"}));
  port.master_runs = true;
  ASSERT_TRUE(seq.step(0.1, true).ok());
  EXPECT_TRUE(seq.running());
  port.master_runs = false;
  port.master_at = 640;
  ASSERT_TRUE(seq.step(0.2, true).ok());
  EXPECT_EQ(port.calls, (std::vector<std::string>{"STM", "EQ 640", "EB0"}));
  EXPECT_FALSE(seq.running());
}

// A PVT move stops with every leg braking in one common time (its DC in proportion to
// its speed), so the platform stops on its line: speeds here from inverse kinematics of
// the plan's reference poses, independently of the sequencer's own sampling.
TEST(PlanSequencer, StopDuringPvtBrakesEveryLegInTheSameTime) {
  const config::HexapodConfig& config = hexapod::test::m3();
  motion::PlanRequest request;
  request.mode = motion::ExecutionMode::pvt;
  const motion::PlanResult planned = motion::plan_move(config, kin::Pose{},
                                                       kin::pose_from_mm_deg({0.3, 0, 0.5, 0, 0, 0}), request);
  ASSERT_TRUE(planned.ok());
  FakeControllerPort port;
  PlanSequencer seq(port);
  ASSERT_TRUE(seq.begin(planned.plan).ok());
  port.time = 0.5 * planned.plan.duration_s;  // in the cruise
  port.calls.clear();
  ASSERT_TRUE(seq.stop().ok());
  EXPECT_EQ(port.calls, (std::vector<std::string>{"ST braking"}));
  const double t = *seq.plan_time(port.time), h = 1e-4;
  const kin::LegVector speed =
      (kin::leg_deltas(config.geometry, motion::sample(planned.plan, t + h).reference_pose, config.pivot) -
       kin::leg_deltas(config.geometry, motion::sample(planned.plan, t - h).reference_pose, config.pivot))
          .cwiseAbs() * (config.legs.motor_steps_per_mm / (2 * h));
  const double maximum = config.legs.max_acceleration * config.legs.motor_steps_per_mm;
  const double fastest = speed.maxCoeff();
  for (int i = 0; i < 6; ++i) {
    EXPECT_LE(port.braking[i], maximum) << "leg " << i + 1;
    EXPECT_EQ(port.braking[i] % 1024, 0) << "leg " << i + 1;
    // Each leg's braking distance is what a stop in the common time gives, to within
    // 0.5 um (the DC grid's rounding): the legs stay in proportion, on the line.
    const double common = fastest / maximum;  // s
    const double distance = speed[i] * speed[i] / (2 * double(port.braking[i]));
    EXPECT_NEAR(distance / config.legs.motor_steps_per_mm, 0.5 * speed[i] * common / config.legs.motor_steps_per_mm,
                5e-4)
        << "leg " << i + 1;
  }
}

// After a Stop the plan's clock follows the braking, so that the reference the legs
// follow down it is the plan there (leg_errors, the recorder's set columns): a cam's
// master decelerates at its DC from where it was; a PVT move's legs brake in one time.
TEST(PlanSequencer, AfterAStopDuringACamThePlanClockFollowsTheMasterDownItsDeceleration) {
  const config::HexapodConfig& config = hexapod::test::m3();
  const motion::PlanResult planned =
      motion::plan_move(config, kin::Pose{}, kin::pose_from_mm_deg({0, 0, 2.5, 0, 0, 0}), motion::PlanRequest{});
  ASSERT_TRUE(planned.ok());
  ASSERT_EQ(planned.plan.mode, motion::ExecutionMode::ecam);
  FakeControllerPort port;
  PlanSequencer seq(port);
  port.time = 10;
  ASSERT_TRUE(seq.begin(planned.plan).ok());
  if (seq.stage() == PlanSequencer::Stage::take_up) {
    port.time += planned.plan.take_up.duration_s;
    ASSERT_TRUE(seq.step(port.time, false).ok());
  }
  ASSERT_EQ(seq.stage(), PlanSequencer::Stage::cam);
  const motion::CamMove& cam = planned.plan.cam_moves.front();
  const double cam_started = port.time;
  port.time = cam_started + 0.5 * cam.duration_s;  // in the cruise
  const double at_stop = *seq.plan_time(port.time);
  ASSERT_TRUE(seq.stop().ok());
  const double speed = cam.master.profile.velocity(0.5 * cam.duration_s);
  const double deceleration = double(cam.master.deceleration);
  ASSERT_GT(speed, 0);
  ASSERT_GT(deceleration, 0);
  EXPECT_NEAR(*seq.plan_time(port.time), at_stop, 1e-9);
  // 10 ms into the braking: the master has slowed by DC x 10 ms.
  const double u = 0.01;
  EXPECT_NEAR(*seq.plan_time(port.time + u), at_stop + u - 0.5 * deceleration / speed * u * u, 1e-6);
  // At rest the master went v^2 / 2 DC further: half the braking time at cruise speed.
  const double braking = speed / deceleration;
  EXPECT_NEAR(*seq.plan_time(port.time + braking + 5), at_stop + 0.5 * braking, 1e-6);
  EXPECT_NEAR(*seq.plan_time(port.time + braking + 50), at_stop + 0.5 * braking, 1e-6) << "the clock stays";
  // A second Stop does not restart the braking.
  port.time += 0.1;
  ASSERT_TRUE(seq.stop().ok());
  EXPECT_NEAR(*seq.plan_time(port.time + braking + 5), at_stop + 0.5 * braking, 1e-6);
}

TEST(PlanSequencer, AfterAStopDuringPvtThePlanClockSlowsEvenlyToAHalt) {
  const config::HexapodConfig& config = hexapod::test::m3();
  motion::PlanRequest request;
  request.mode = motion::ExecutionMode::pvt;
  const motion::PlanResult planned =
      motion::plan_move(config, kin::Pose{}, kin::pose_from_mm_deg({0.3, 0, 0.5, 0, 0, 0}), request);
  ASSERT_TRUE(planned.ok());
  FakeControllerPort port;
  PlanSequencer seq(port);
  ASSERT_TRUE(seq.begin(planned.plan).ok());
  port.time = 0.5 * planned.plan.duration_s;
  const double at_stop = *seq.plan_time(port.time);
  ASSERT_TRUE(seq.stop().ok());
  // Every leg brakes in the common time fastest speed / its deceleration: the legs and
  // the clock at half of it past the stop at rest; evenly slower in between.
  const double h = 1e-4;
  const motion::MoveSample before = motion::sample(planned.plan, at_stop - h), after = motion::sample(planned.plan, at_stop + h);
  double common = 0;
  for (int i = 0; i < 6; ++i)
    common = std::max(common, std::abs(after.motor_steps[i] - before.motor_steps[i]) / (2 * h) / double(port.braking[i]));
  ASSERT_GT(common, 0.05);
  EXPECT_NEAR(*seq.plan_time(port.time + common + 1), at_stop + 0.5 * common, 1e-3);
  EXPECT_NEAR(*seq.plan_time(port.time + 0.5 * common), at_stop + 0.375 * common, 1e-3);
}

TEST(PlanSequencer, StopDuringTheTakeUpStopsEverything) {
  FakeControllerPort port;
  PlanSequencer seq(port);
  ASSERT_TRUE(seq.begin(sequencer_cam_plan(true)).ok());
  port.calls.clear();
  ASSERT_TRUE(seq.stop().ok());
  EXPECT_EQ(port.calls, (std::vector<std::string>{"ST all"}));
  EXPECT_EQ(seq.stage(), PlanSequencer::Stage::stopping);
}

TEST(PlanSequencer, ARefusedStageEndsTheSequenceWithThePortsError) {
  FakeControllerPort port;
  PlanSequencer seq(port);
  ASSERT_TRUE(seq.begin(sequencer_cam_plan(true)).ok());
  port.refuse = "start cam";
  const DriveResult r = seq.step(0.1, false);
  EXPECT_EQ(r.status, DriveStatus::rejected);
  EXPECT_EQ(r.message, "'start cam': refused");
  EXPECT_FALSE(seq.running());
  // Nothing more is sent for the ended sequence.
  const auto sent = port.calls.size();
  EXPECT_TRUE(seq.step(0.2, false).ok());
  EXPECT_EQ(port.calls.size(), sent);
}

TEST(PlanSequencer, ARefusalAheadOfTheTakeUpStartsNothing) {
  FakeControllerPort port;
  PlanSequencer seq(port);
  port.refuse = "master";
  const DriveResult r = seq.begin(sequencer_cam_plan(true));
  EXPECT_EQ(r.status, DriveStatus::rejected);
  EXPECT_FALSE(seq.running());
  EXPECT_EQ(port.calls, (std::vector<std::string>{"load 1000", "master 1000"}));
}

TEST(PlanSequencer, ARefusedNextCamEndsTheSequence) {
  FakeControllerPort port;
  PlanSequencer seq(port);
  ASSERT_TRUE(seq.begin(sequencer_cam_plan(false)).ok());
  port.refuse = "load 2000";
  const DriveResult r = seq.step(0.1, true);
  EXPECT_EQ(r.status, DriveStatus::rejected);
  EXPECT_FALSE(seq.running());
}


// The cam as a documented DMC-4080 runs it (Galil, DMC-40x0 command reference EM, EB,
// EG, EQ): EB1 modularizes the master to its EM, so the master's cycle is one interval
// longer than the move, the table holds its last point over it, and the slaves are
// disengaged inside the cycle, where the master stops.
TEST(CamLayout, TheMasterCycleIsOneIntervalLongerThanTheMoveAndTheLastPointIsHeld) {
  motion::CamMove cam;
  cam.interval_counts = 500;
  cam.master.distance_counts = 3 * 500;
  cam.motor_steps = {{0, 1, 2, 3, 4, 5}, {10, 11, 12, 13, 14, 15}, {20, 21, 22, 23, 24, 25}, {30, 31, 32, 33, 34, 35}};
  const CamLayout layout = cam_layout(cam);
  EXPECT_EQ(layout.interval, 500);
  EXPECT_EQ(layout.master_cycle, 2000);  // 4 x 500: the move's 1500 plus one interval
  EXPECT_EQ(layout.master_end, 1500);    // inside 0 .. 1999: EQ there waits for the master
  ASSERT_EQ(layout.points.size(), 5u);
  EXPECT_EQ(layout.points[4], cam.motor_steps[3]);
}

TEST(CamLayout, A256SegmentTableStopsTheMasterOneCountShortOfItsCycle) {
  // 257 points leave no room for a held one (ET[0..256]); EM <= 256 x EP (TC 103).
  motion::CamMove cam;
  cam.interval_counts = 100;
  cam.master.distance_counts = 256 * 100;
  cam.motor_steps.assign(257, {});
  const CamLayout layout = cam_layout(cam);
  EXPECT_EQ(layout.master_cycle, 25600);
  EXPECT_EQ(layout.master_end, 25599);
  EXPECT_EQ(layout.points.size(), 257u);
}

}  // namespace
}  // namespace hexapod::dev
