#pragma once
// The one sequence of a planned move, for both drives: backlash take-up, then each
// cam move on the virtual master M (or the PVT segments, topped up while they run),
// over a ControllerPort. The drive calls step() whenever it looks at the controller
// (GalilDrive on every read, SimDrive on every servo sample) and owns what happens
// when a step is refused (it aborts). The sequencer also keeps the plan's own clock:
// the plan time at which the present stage began, on the controller's clock, so that
// the host's latency between stages is not counted as plan time.
#include <array>
#include <cstddef>
#include <optional>
#include <vector>

#include "hexapod/devices/controller_port.hpp"
#include "hexapod/devices/drive.hpp"
#include "hexapod/motion/move_plan.hpp"

namespace hexapod::dev {

// A cam move as a DMC-4080 runs it by Galil's documents (docs/galil.md, "ECAM on the
// documented controller"). EB1 modularizes the master to its EM, so a master that
// reached the end of its cycle would read 0 and send the slaves back to ET[0]; and an
// engaging slave's position is redefined into its own cycle. So: the master's cycle is
// one interval longer than the move, the table holds its last point over that extra
// interval, the master stops inside its cycle (never wraps), and every slave's change
// per cycle is 0 (no redefinition, absolute step tables). A table of 256 segments has
// no room for the held point: its master cycle is the table's span and the master
// stops one count short of it (the legs a fraction of the last segment's step short).
struct CamLayout {
  std::int64_t interval = 1;       // EP m, master counts per segment
  std::int64_t master_cycle = 2;   // EM of the master
  std::int64_t master_end = 0;     // PA of the master, and where the slaves disengage (EQ)
  std::vector<motion::LegSteps> points;  // ET[0..], absolute motor steps of legs 1-6
};
CamLayout cam_layout(const motion::CamMove& cam);

// The deceleration of each leg's motor (microsteps/s^2, on the controller's 1024 grid)
// that stops every leg at once from where `plan` commands them at plan time `t`: each
// brakes in proportion to its speed, the fastest at the plan's acceleration limit, so
// the platform stops on its line (to first order) and no leg brakes harder than allowed.
motion::LegSteps braking_together(const motion::MovePlan& plan, double t);
// Decelerations (steps/s^2, on the controller's granularity) that stop legs running at
// `speeds` (steps/s) in one common time, the fastest at `maximum` (steps/s^2).
motion::LegSteps braking_in_one_time(const std::array<double, 6>& speeds, double maximum);

class PlanSequencer {
 public:
  enum class Stage { idle, take_up, cam, pvt, stopping };

  explicit PlanSequencer(ControllerPort& port) : port_(port) {}

  // Sends what goes ahead of the take-up (the first cam table and master move, or
  // empty PVT buffers), begins the take-up, and starts the move proper at once when
  // no leg takes up. A refusal leaves no sequence running. `plan` must move.
  DriveResult begin(const motion::MovePlan& plan);
  // One look at the controller: `time` its clock (s), `legs_moving` whether any leg
  // profiler runs. Starts the next stage when the present one is over; a refused
  // command ends the sequence and is returned.
  DriveResult step(double time, bool legs_moving);
  // Stop: a running cam stops its master (the legs follow it down, on the line),
  // anything else stops every leg and the master. The sequence then ends the cam.
  DriveResult stop();
  // The sequence is over without its ending (abort, motors off, a new link). The plan
  // clock stays.
  void end() { stage_ = Stage::idle; }
  void forget_clock() { clock_.reset(); }

  bool running() const { return stage_ != Stage::idle; }
  Stage stage() const { return stage_; }
  // Time into the plan (s) at controller time `time`; kept after the sequence ends,
  // so that the plan is seen to finish when the legs do. Empty before any plan. After
  // a Stop it is the plan time of where the legs brake to on the plan's path: a cam's
  // master decelerating at its DC from where it was, mapped back through its profile;
  // a PVT move's legs braking in one common time, the plan's clock slowing evenly to a
  // halt; so that the reference the legs follow down the braking is the plan there.
  std::optional<double> plan_time(double time) const;

 private:
  // How the plan's clock runs down after a Stop.
  struct Braking {
    double started = 0;    // s, controller time of the stop
    double plan_time = 0;  // s, the plan time then
    int cam = -1;          // the cam move whose master brakes, -1: none
    double master_position = 0, master_speed = 0, master_deceleration = 0;  // counts, counts/s, counts/s^2
    double duration = 0;   // s, a PVT move's common braking time (0: the clock stops at once)
  };
  struct PlanClock {
    double stage_started = -1;   // s, controller time; negative: the next step's time
    double stage_plan_time = 0;  // s, from the start of the plan
    std::optional<Braking> braking;  // since a Stop
  };
  // The braking clock from the stop at controller time `now` (negative: unknown, the
  // last step's time stands in), for the stage that is stopping.
  void start_braking(double now, Stage stopped, const motion::LegSteps& decelerations);
  std::optional<double> running_plan_time(double time) const;  // the clock before any Stop
  double last_step_time_ = -1;  // s, controller time of the last step
  DriveResult advance(bool legs_moving);
  DriveResult start_move_proper();  // the first cam, or the PVT segments
  DriveResult start_cam(const motion::CamMove& cam);
  DriveResult top_up_pvt();
  void start_stage(Stage stage, double plan_time, double started = -1);  // started: controller time, < 0 unknown

  ControllerPort& port_;
  motion::MovePlan plan_;
  Stage stage_ = Stage::idle;
  std::size_t cam_index_ = 0;
  std::array<std::size_t, 6> pvt_sent_{};  // PV segments sent, per leg
  std::optional<PlanClock> clock_;
};

}  // namespace hexapod::dev
