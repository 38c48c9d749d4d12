#include "hexapod/devices/hexapod_device.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <deque>
#include <exception>
#include <fmt/format.h>
#include <limits>
#include <optional>

#include "hexapod/devices/data_recorder.hpp"
#include "hexapod/devices/device_schema.hpp"
#include "hexapod/devices/move_supervisor.hpp"
#include "hexapod/devices/stored_positions.hpp"
#include "hexapod/devices/user_limits.hpp"
#include "hexapod/kinematics/forward.hpp"
#include "hexapod/kinematics/frames.hpp"
#include "hexapod/kinematics/inverse.hpp"
#include "hexapod/kinematics/workspace.hpp"
#include "hexapod/motion/fly_scan.hpp"
#include "hexapod/motion/trajectory.hpp"
#include "plan_adapter.hpp"
#include "user_frame_ranges.hpp"

namespace hexapod::dev {

namespace {

using kin::Pose;
using kin::PoseVector;
using Clock = std::chrono::steady_clock;

double wall_now() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

// The stop fence of the write being served on this thread (write_fenced): the move a
// write makes runs through run_command on the same thread, within the call.
thread_local std::optional<std::uint64_t> t_write_fence;

// Protocol units: mm and degrees; internal: mm and radians.
double to_protocol(int axis, double v) { return kin::is_angular(axis) ? kin::rad_to_deg(v) : v; }
double from_protocol(int axis, double v) { return kin::is_angular(axis) ? kin::deg_to_rad(v) : v; }

Json pose_json(const Pose& p) {
  const PoseVector v = p.vector();
  Json out = Json::array();
  for (int a = 0; a < 6; ++a) out.push_back(to_protocol(a, v[a]));
  return out;
}

Json legs_json(const LegVector& v, double scale = 1.0) {
  Json out = Json::array();
  for (int i = 0; i < 6; ++i) out.push_back(v[i] * scale);
  return out;
}

// `v` on the grid of 1/`per_unit` (an integer such as 10000): dividing by it, not
// multiplying by a step, gives the double nearest the decimal (753.9998, not
// 753.9997999999999; 0.02 stays 0.02), and no -0.
double on_grid(double v, double per_unit) { return std::round(v * per_unit) / per_unit + 0.0; }

// The finest power of ten not finer than `step`, as its inverse (1e-4 -> 10000).
double decimal_grid(double step) { return std::pow(10.0, std::ceil(-std::log10(step) - 1e-9)); }

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

int axis_index(const std::string& name) {
  for (int a = 0; a < 6; ++a)
    if (kin::kAxisNames[a] == name) return a;
  return -1;
}

Error not_finite(const std::string& what, const Json& value) {
  return Error{reason::kInvalidValue, what + " must be a finite number, got " + value.dump()};
}

// A number from a protocol value: JSON numbers, and the strings the text console
// may pass through ("nan", "inf" are refused by name).
std::optional<double> finite_number(const Json& value) {
  if (!value.is_number()) return std::nullopt;
  const double v = value.get<double>();
  if (!std::isfinite(v)) return std::nullopt;
  return v;
}

// The frames that make a pivot c (the rotation centre of earlier versions): U = O = (c, 0).
kin::Frames pivot_frames(const kin::Vec3& c) {
  const Pose at{c.x(), c.y(), c.z(), 0, 0, 0};
  return kin::Frames{at, at};
}

// A frame as the protocol writes it: [x, y, z mm, theta, phi, psi deg], translations
// within 2000 mm and angles within 180 deg.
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
      return Error{reason::kOutOfRange, fmt::format("{} {} = {} {} is beyond {} {}", name, kin::kAxisNames[a], *n,
                                                    kin::is_angular(a) ? "deg" : "mm", bound,
                                                    kin::is_angular(a) ? "deg" : "mm")};
    v[a] = from_protocol(a, *n);
  }
  return Pose::from_vector(v);
}

// A frame as the user gives it: degrees back from radians on a 1e-9 grid, so that 30
// reads 30, not 29.999999999999996.
Json frame_json(const Pose& frame) {
  const PoseVector v = frame.vector();
  Json out = Json::array();
  for (int a = 0; a < 6; ++a) out.push_back(on_grid(to_protocol(a, v[a]), 1e9));
  return out;
}

// A rotation centre in the platform frame: [x, y, z] mm, each finite and within 2000 mm.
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

// The lowest speed and acceleration a move may be planned with: well above the
// controller's granularity (SP 2 steps/s, AC 1024 steps/s^2), so that rounding to it
// stays under 1 %, and a full-stroke move still ends within hours, not years.
constexpr double kMinSpeedSteps = 200;           // steps/s
constexpr double kMinAccelerationSteps = 10240;  // steps/s^2
// Faults kept in the `faults` attribute, newest last.
constexpr std::size_t kFaultHistory = 16;
// A value beyond this (mm or deg) is no position of any hexapod: refused by name
// before any unit conversion can turn it into inf.
constexpr double kAbsurdCoordinate = 1e6;

// The drive as the device and its supervisor use it: no motion start overtakes a Stop
// or Abort. A start already on its way to the controller finishes first (the stop is
// sent after it and stops it); one that comes while a Stop or Abort command is on its
// way (`stops_in_flight` > 0: HexapodDevice::Impl::stop_now) is refused, so that a
// command that was starting motion as the Stop went out moves nothing. Every Drive
// function is passed on: one added to Drive must be added here.
class StopFirstDrive final : public Drive {
 public:
  StopFirstDrive(std::unique_ptr<Drive> inner, const std::atomic<int>& stops_in_flight)
      : inner_(std::move(inner)), stops_in_flight_(stops_in_flight) {}

  std::string describe() const override { return inner_->describe(); }
  DriveResult configure(const config::HexapodConfig& config) override { return inner_->configure(config); }
  DriveResult activate() override { return inner_->activate(); }
  DriveResult deactivate() override { return inner_->deactivate(); }
  DriveResult read(LegReadings& out) override { return inner_->read(out); }
  DriveResult execute(const motion::MovePlan& plan) override {
    return start([&] { return inner_->execute(plan); });
  }
  DriveResult move_legs(const LegVector& target_deltas, double speed, double acceleration) override {
    return start([&] { return inner_->move_legs(target_deltas, speed, acceleration); });
  }
  DriveResult jog(const LegVector& speeds) override {
    return start([&] { return inner_->jog(speeds); });
  }
  DriveResult find_index(const std::array<bool, 6>& legs, double speed) override {
    return start([&] { return inner_->find_index(legs, speed); });
  }
  DriveResult define_position(const LegVector& deltas) override { return inner_->define_position(deltas); }
  DriveResult arm_triggers(const TriggerPlan& triggers) override { return inner_->arm_triggers(triggers); }
  bool has_trigger_output() const override { return inner_->has_trigger_output(); }
  DriveResult fired_triggers(std::vector<double>& edges) override { return inner_->fired_triggers(edges); }
  DriveResult stop() override {
    std::lock_guard gate(gate_);
    return inner_->stop();
  }
  DriveResult abort() override {
    std::lock_guard gate(gate_);
    return inner_->abort();
  }
  void declare_rows(DeviceSchema& schema, const DriveRowContext& device) override {
    inner_->declare_rows(schema, device);
  }
  bool positions_known() const override { return inner_->positions_known(); }
  DriveResult set_positions_known(bool known) override { return inner_->set_positions_known(known); }

 private:
  template <class Start>
  DriveResult start(Start&& begin) {
    std::lock_guard gate(gate_);
    if (stops_in_flight_.load() > 0)
      return {DriveStatus::rejected, "not started: a Stop or Abort came first"};
    return begin();
  }

  std::unique_ptr<Drive> inner_;
  const std::atomic<int>& stops_in_flight_;
  std::mutex gate_;  // orders motion starts and stops; held across the drive's call
};

}  // namespace

struct HexapodDevice::Impl {
  Impl(config::HexapodConfig c, std::unique_ptr<Drive> d, const HexapodDeviceOptions& o)
      : config(std::move(c)),
        drive(std::make_unique<StopFirstDrive>(std::move(d), stops_in_flight)),  // only its reference is kept
        options(o),
        store(o.properties_file),
        estimator(config.geometry, config.pivot),
        supervisor(config, *drive,
                   {.name = o.name, .max_correction_tries = o.max_correction_tries,
                    .settle_timeout_s = o.settle_timeout_s}),
        recorder(std::size_t(std::max(1.0, o.recorder_seconds * o.estimate_rate_hz))) {
    frames = pivot_frames(config.pivot);
    speed = config.legs.max_speed;
    acceleration = config.legs.max_acceleration;
  }

  config::HexapodConfig config;
  std::unique_ptr<Drive> drive;
  HexapodDeviceOptions options;
  PropertyStore store;

  mutable std::mutex mutex;  // guards everything below but the worker's own
  DevState state = DevState::INIT;
  std::string status_text = "initialising";
  Estimate estimate;
  EstimatorStats stats;
  Pose set_pose;        // about pivot(): the platform's place, not the axes (frames.hpp)
  kin::Frames frames;   // U in M, O in P: the axes are the pose of O in U
  UserLimits user_limits;             // {axis: [min, max]} in the user frame (mm, deg)
  Json positions = Json::object();    // name -> {pose, user_frame, object_frame, time}
  double speed = 0;         // mm/s, leg speed limit in force
  double acceleration = 0;  // mm/s^2
  bool have_estimate = false;
  bool set_pose_known = false;

  Estimator estimator;  // worker thread only (pivot changes go through pending_pivot)
  std::optional<kin::Vec3> pending_pivot;
  // Counts frame changes: an estimate solved about the pivot before one is not published.
  std::uint64_t frames_epoch = 0;
  MoveSupervisor supervisor;  // under mutex
  // Counts commands given to the drive; a reading taken before the latest command
  // must not be judged against it (it would show the legs not yet moving).
  std::uint64_t command_epoch = 0;
  // Counts Init and Reset: a drive failure read before one of them is not a fault of
  // the state it made (the worker's read may have begun before the controller recovered).
  std::uint64_t recoveries = 0;
  // `recoveries` when the estimate's read began: a move plans only from a reading taken
  // after the latest Init or Reset (one from before may show where the legs were before
  // the controller went on moving or stopped), and the command waits for it.
  std::uint64_t recoveries_at_estimate = 0;
  std::condition_variable estimate_after_recovery;  // with `mutex`
  // The stop fence (Device::stop_sent): Stops and Aborts sent, counted as they arrive at
  // the server and again as they run.
  std::atomic<std::uint64_t> stops_sent{0};
  // Stops and Aborts whose drive call went out (without `mutex`) and whose state change
  // is not yet made (under it): meanwhile the worker starts nothing and a move waits.
  std::atomic<int> stops_in_flight{0};
  // The last drive read failed: readings show the last good values, INVALID.
  bool readings_stale = false;
  struct FaultRecord {
    double time = 0;    // s since the Unix epoch
    std::string cause;  // the status text of the fault
    bool link = false;  // a fault of the link to the controller (clears itself once it is back)
  };
  // The FAULT in force: the first cause stays in Status, later ones join the history.
  std::deque<FaultRecord> fault_history;
  bool fault_needs_init = false;  // a fault of the hexapod itself is among the causes
  std::string first_fault;
  // Set by whatever may have reset the platform (start, Init, Reset, a link back): the
  // next valid estimate reconciles the set point with the measured pose.
  std::optional<std::string> reconcile_pending = std::string("start-up");

  std::thread worker;
  std::atomic<bool> running{false};
  std::mutex wake_mutex;
  std::condition_variable wake;
  // Something moves: the worker reads at the supervision rate (watch_motion).
  std::atomic<bool> supervising{false};
  std::atomic<double> supervision_rate_hz{1000};  // Hz, the supervisor's, as of the last cycle

  std::mutex listener_mutex;
  std::function<void()> listener;
  std::vector<std::function<void()>> observers;  // add_update_observer (the Tango front end)

  // --- the data recorder and fly scans ------------------------------------------
  DataRecorder recorder;
  bool recording = false;  // Record on: every estimate is recorded (a fly scan records itself)
  struct FlyRun {
    enum class Stage { approach, line };
    Stage stage = Stage::approach;
    motion::FlyScanRequest request;      // first, last, intervals, interval_s (about the pivot)
    motion::FlyScanPlan planned;          // as planned before anything moved (run-up start, triggers)
    std::vector<double> trigger_times;    // s, plan times of the line as started
    TriggerPlan output;                   // the trigger output's number and pulse width
    Json axes = Json::object();           // as asked: {axis: [start, end]} (protocol units)
    double line_started = kNaN;           // s, drive time when the line move began
    std::shared_ptr<const motion::MovePlan> line_plan;  // the line as started (its reference poses)
    std::uint64_t line_plan_serial = 0;   // its number: the recorder's rows of it
    std::size_t announced = 0;            // triggers the status text has counted
    std::optional<std::string> interrupted;  // Stop or Abort during the scan
  };
  std::optional<FlyRun> fly;
  Json fly_result = Json::object();  // the running or last scan: state, triggers, run-up
  std::optional<FlyRun> lost_fly;    // failed on a lost link: its edges are read once the drive answers

  // --- helpers, called with `mutex` held -------------------------------------

  void set_state(DevState s, std::string text) {
    if (s != state || text != status_text) spdlog::info("{}: {} - {}", options.name, to_string(s), text);
    state = s;
    status_text = std::move(text);
    if (s == DevState::MOVING) watch_motion();  // supervised from the next supervision period on
  }

  bool homed() const { return drive->positions_known(); }

  double min_speed() const { return kMinSpeedSteps / config.legs.motor_steps_per_mm; }
  double min_acceleration() const { return kMinAccelerationSteps / config.legs.motor_steps_per_mm; }

  // Enters FAULT with `cause`, or, when already in FAULT, keeps the first cause in
  // Status and adds this one to the history: the root cause is what a person needs.
  void raise_fault(const std::string& cause, bool link) {
    fault_history.push_back({wall_now(), cause, link});
    while (fault_history.size() > kFaultHistory) fault_history.pop_front();
    if (!link) fault_needs_init = true;
    if (state == DevState::FAULT) {
      spdlog::error("{}: further fault while in FAULT ({}): {}", options.name, first_fault, cause);
      return;
    }
    first_fault = cause;
    set_state(DevState::FAULT, cause);
  }

  void leave_fault() {
    fault_needs_init = false;
    first_fault.clear();
  }

  Json faults_json() const {
    Json out = Json::array();
    for (const auto& f : fault_history)
      out.push_back({{"time", f.time}, {"cause", f.cause}, {"kind", f.link ? "link" : "hexapod"}});
    return out;
  }

  // A set point is the user's last request, valid only while it agrees with the
  // platform: an axis whose measured value is beyond its static threshold from the set
  // point takes the measured value (logged, with both); the others keep theirs, so
  // that the axes a Stop did not concern keep their exact set point, not the noise.
  void reconcile_set_point(const std::string& why) {
    if (!have_estimate || !estimate.valid() || readings_stale || !estimate_since_recovery()) {
      reconcile_pending = why;  // at the next valid estimate
      return;
    }
    reconcile_pending.reset();
    if (!set_pose_known) {
      set_pose = estimate.pose;
      set_pose_known = true;
      spdlog::info("{}: set point = measured pose {} ({})", options.name, reported_pose(set_pose).dump(), why);
      return;
    }
    PoseVector set = set_pose.vector();
    const PoseVector measured = estimate.pose.vector();
    const PoseVector& tolerance = supervisor.static_thresholds().pose;
    std::string replaced;
    for (int a = 0; a < 6; ++a) {
      if (std::abs(measured[a] - set[a]) <= tolerance[a]) continue;
      replaced += fmt::format("{}{} {:.7g} -> {:.7g} {}", replaced.empty() ? "" : ", ", kin::kAxisNames[a],
                              to_protocol(a, set[a]), to_protocol(a, measured[a]), kin::is_angular(a) ? "deg" : "mm");
      set[a] = measured[a];
    }
    if (replaced.empty()) return;
    set_pose = Pose::from_vector(set);
    spdlog::warn("{}: set point replaced by the measured pose after {}: {}", options.name, why, replaced);
  }

  // The persisted attributes' set values (values, for read-only ones), by their keys.
  Json properties() const {
    Json p = Json::object();
    for (const AttributeSpec& spec : schema.attributes()) {
      if (spec.persisted_as.empty()) continue;
      const AttributeReading r = spec.read();
      p[spec.persisted_as] = r.w_value.is_null() ? r.value : r.w_value;
    }
    return p;
  }

  // Saves the properties; a failure is logged and returned, naming the file.
  Status persist() {
    if (options.properties_file.empty()) return ok_status();
    const Status s = store.save(properties());
    if (!s) spdlog::error("{}: {}", options.name, s.error().desc);
    return s;
  }

  // Restores what the file holds, each value checked against the configuration: a
  // bad value is named and left at the configuration's, the others still restored.
  void restore_properties() {
    if (options.properties_file.empty()) return;
    auto loaded = store.load();
    if (!loaded) {
      spdlog::error("{}: {}; using the configuration's values", options.name, loaded.error().desc);
      return;
    }
    const LoadedProperties& file = loaded.value();
    if (!file.warning.empty()) spdlog::error("{}: {}", options.name, file.warning);
    if (file.from.empty()) {
      spdlog::info("{}: no properties file {} yet: using the configuration's values", options.name,
                   options.properties_file.string());
      return;
    }
    const Json& p = file.values;
    const std::string where = file.from.string();
    std::vector<std::string> restored;
    auto refuse = [&](const char* key, const std::string& why) {
      spdlog::error("{}: {}: '{}' refused ({}); the configuration's value stays", options.name, where, key, why);
    };
    // Files of earlier versions held a pivot, not frames: it is the frames U = O = (c, 0).
    if (p.contains("pivot_mm") && !p.contains("object_frame")) {
      if (auto c = pivot_from(p.at("pivot_mm")); !c) {
        refuse("pivot_mm", c.error().desc);
      } else {
        frames = pivot_frames(c.value());
        pending_pivot = pivot();
        restored.push_back("pivot " + p.at("pivot_mm").dump() + " (as user and object frames)");
      }
    }
    // Each persisted attribute takes its saved value back through its own checks.
    for (const AttributeSpec& spec : schema.attributes()) {
      if (spec.persisted_as.empty() || !p.contains(spec.persisted_as)) continue;
      const Json& saved = p.at(spec.persisted_as);
      if (const Status taken = spec.restore(saved); !taken)
        refuse(spec.persisted_as.c_str(), taken.error().desc);
      else
        restored.push_back(fmt::format("{} {}", spec.info.name, saved.dump()));
    }
    // Files of earlier versions held the set point: it belonged to a pose the platform
    // may have left since (a restart, another program, a power cycle), so it is never
    // restored; the set point starts at the measured pose.
    if (p.contains("set_position_mm_deg"))
      spdlog::warn("{}: {}: the stored set point {} is ignored: a set point never outlives its pose; it starts at "
                   "the measured pose",
                   options.name, where, p.at("set_position_mm_deg").dump());
    std::string list;
    for (const auto& r : restored) list += (list.empty() ? "" : ", ") + r;
    spdlog::info("{}: restored from {}: {}", options.name, where, list.empty() ? "nothing" : list);
  }

  // --- frames -------------------------------------------------------------------

  // New frames, at rest: the platform stays where it is (its set point and estimate are
  // the same place, about the new pivot), which must stay reachable; then saved.
  Status change_frames(const kin::Frames& next, const std::string& what) {
    if (state == DevState::MOVING)
      return Error{reason::kNotAllowed, what + " cannot change during a move: Stop or wait for it"};
    const kin::Vec3 to = next.pivot();
    const Pose set_there = kin::pose_about(kin::platform_in_machine(set_pose, pivot()), to);
    const kin::PoseCheck check = kin::check_pose(config.geometry, config.workspace, set_there, to);
    if (!check.reachable) {
      Error refused = out_of_range(check);
      refused.desc = what + " refused: the present pose would be out of range in it: " + refused.desc;
      return refused;
    }
    // The user limits are in the user frame: new frames move the axes against them.
    if (place_known()) {
      const auto beyond = user_limits.reasons(user_axes(set_there, next),
                                              user_limits.excess(user_axes(set_pose, frames)), config.workspace);
      if (!beyond.empty())
        return Error{reason::kOutOfRange, what + " refused: the platform would be outside the user limits in it: " +
                                              join_reasons(beyond) + ". Change user_limits first, or move"};
    }
    const kin::Frames before = frames;
    const Pose estimate_there = kin::pose_about(kin::platform_in_machine(estimate.pose, pivot()), to);
    frames = next;
    set_pose = set_there;
    estimate.pose = estimate_there;
    pending_pivot = to;
    ++frames_epoch;
    if (const Status saved = persist(); !saved) {
      frames = before;
      set_pose = kin::pose_about(kin::platform_in_machine(set_pose, to), pivot());
      estimate.pose = kin::pose_about(kin::platform_in_machine(estimate.pose, to), pivot());
      pending_pivot = pivot();
      ++frames_epoch;
      return Error{saved.error().reason, what + " not changed: " + saved.error().desc};
    }
    spdlog::info("{}: frames now user {} object {} (mm, deg); the platform stays where it is", options.name,
                 frame_json(frames.user).dump(), frame_json(frames.object).dump());
    return ok_status();
  }

  kin::Vec3 pivot() const { return frames.pivot(); }
  Pose axes_of(const Pose& about_pivot) const { return kin::axes_from_platform(frames, about_pivot); }
  Pose platform_of(const Pose& axes) const { return kin::platform_from_axes(frames, axes); }
  // A pose about another pivot (the plant's, a stored position's) as a pose about ours.
  Pose about_our_pivot(const Pose& pose, const kin::Vec3& its_pivot) const {
    return kin::pose_about(kin::platform_in_machine(pose, its_pivot), pivot());
  }

  // The user limits the axes of `target` (about the pivot) break, each in words.
  std::vector<kin::Reason> user_limit_reasons(const Pose& target) const {
    return user_limits.reasons(user_axes(target, frames), config.workspace);
  }
  // The same for a move from the set point: an axis the set point has outside its user
  // limit (limits loaded at start-up, a platform homed there) may come closer, not go
  // farther, so that the platform can always be brought back inside.
  std::vector<kin::Reason> user_limit_reasons_from_set_point(const Pose& target) const {
    return user_limits.reasons(user_axes(target, frames), set_point_excess(), config.workspace);
  }
  AxisValues set_point_excess() const { return user_limits.excess(user_axes(set_pose, frames)); }
  // A platform pose (about `in`'s pivot) as the axes in the frames `in` (mm, deg).
  AxisValues user_axes(const Pose& about_pivot, const kin::Frames& in) const {
    const PoseVector v = kin::axes_from_platform(in, about_pivot).vector();
    AxisValues out{};
    for (int a = 0; a < 6; ++a) out[a] = to_protocol(a, v[a]);
    return out;
  }
  // Whether the platform's place is known: the user-limit checks of a frame or limit
  // write judge it (a platform not homed is nowhere yet).
  bool place_known() const { return set_pose_known && homed() && !readings_stale; }

  // Whether the axes `axes` (user frame, internal units) can be reached from the set
  // point: the user's limits as a move from it judges them (`allowed`: its
  // set_point_excess(), once for the many calls of a Reach) and every machine check.
  bool reachable_axes(const PoseVector& axes, const AxisValues& allowed) const {
    AxisValues asked{};
    for (int a = 0; a < 6; ++a) asked[a] = to_protocol(a, axes[a]);
    if (!user_limits.reasons(asked, allowed, config.workspace).empty()) return false;
    const Pose platform = platform_of(Pose::from_vector(axes));
    return kin::check_pose(config.geometry, config.workspace, platform, pivot()).reachable;
  }

  // The farthest t in [0, t_max] with `from + t * direction` reachable, from a
  // reachable `from`: doubling out, then halving the bracket to `resolution` of t.
  double reach_along(const PoseVector& from, const PoseVector& direction, double t_max, double resolution,
                     const AxisValues& allowed) const {
    double lo = 0, hi = t_max / 256;
    while (hi < t_max && reachable_axes(from + hi * direction, allowed)) {
      lo = hi;
      hi *= 2;
    }
    if (hi >= t_max) {
      hi = t_max;
      if (reachable_axes(from + hi * direction, allowed)) return hi;
    }
    while (hi - lo > resolution) {
      const double mid = 0.5 * (lo + hi);
      (reachable_axes(from + mid * direction, allowed) ? lo : hi) = mid;
    }
    return lo;
  }

  // Each axis' reachable interval from the set point with the other five fixed
  // (protocol units), as far as the reachable set is one interval around it.
  Json reach_json() const {
    const PoseVector from = axes_of(set_pose).vector();
    Json out = Json::object();
    const AxisValues allowed = set_point_excess();
    if (!reachable_axes(from, allowed)) return out;
    for (int a = 0; a < 6; ++a) {
      const auto& range = config.workspace.axes[a];
      const double span = 2 * (range.max - range.min) + 1e-3;
      PoseVector unit = PoseVector::Zero();
      unit[a] = 1;
      const double resolution = config.axes[a].resolution / 1e5;
      const double up = reach_along(from, unit, span, resolution, allowed);
      const double down = reach_along(from, -unit, span, resolution, allowed);
      // On the readings' grid, each bound itself reachable: a bound that the halving left
      // a hair inside a grid point (a limit typed as a round number) is that point.
      const double per_unit = decimal_grid(to_protocol(a, config.axes[a].resolution / 10));
      auto on_grid_inside = [&](double internal_bound, bool upper) {
        const double v = to_protocol(a, internal_bound) * per_unit;
        const double snapped = (upper ? std::floor(v + 1e-3) : std::ceil(v - 1e-3)) / per_unit + 0.0;
        PoseVector at = from;
        at[a] = from_protocol(a, snapped);
        if (reachable_axes(at, allowed)) return snapped;
        return (upper ? std::floor(v) : std::ceil(v)) / per_unit + 0.0;
      };
      out[std::string(kin::kAxisNames[a])] = {on_grid_inside(from[a] - down, false), on_grid_inside(from[a] + up, true)};
    }
    return out;
  }

  bool estimate_since_recovery() const { return recoveries_at_estimate == recoveries; }

  // A command that plans from the estimate, given just after Init or Reset, waits for
  // the first reading taken after it (usually one estimate period) instead of planning
  // from the pose before. Stop and Abort never wait, and one given meanwhile cancels
  // the waiting command: it was sent before the Stop, so it must not begin after it.
  // `stops_when_sent`: stops_sent when the command was sent (the stop fence): one that
  // would start motion is refused once a Stop or Abort was sent after it, even if it
  // waited on the device's lane behind another command.
  Result<Json> run_command(const CommandSpec& spec, const Json& argument, std::unique_lock<std::mutex>& lock,
                           std::uint64_t stops_when_sent) {
    ++command_epoch;
    const bool plans = spec.info.moves && !spec.info.stops && spec.info.name != "Init" && spec.info.name != "Reset";
    const auto stop_sent_since = [&] { return stops_sent.load() != stops_when_sent; };
    if (plans && stop_sent_since())
      return Error{reason::kNotAllowed, spec.info.name + " not begun: a Stop or Abort was sent after it"};
    if (plans && (!estimate_since_recovery() || stops_in_flight.load() > 0)) {
      // The first reading after Init, or the end of a Stop sent before this command.
      const std::string waited_for = estimate_since_recovery() ? "an earlier Stop to be carried out"
                                                               : "the first reading of the legs after Init";
      const auto limit = std::chrono::duration<double>(std::max(1.0, 50.0 / std::max(1.0, options.estimate_rate_hz)));
      estimate_after_recovery.wait_for(lock, limit, [&] {
        return (estimate_since_recovery() && stops_in_flight.load() == 0) || state == DevState::FAULT ||
               stop_sent_since();
      });
      if (stop_sent_since())
        return Error{reason::kNotAllowed,
                     spec.info.name + " not begun: a Stop or Abort came while it waited for " + waited_for};
      if (stops_in_flight.load() > 0)
        return Error{reason::kNotAllowed, spec.info.name + " not begun: a Stop sent before it is still being carried "
                                                           "out (the controller is slow to answer); send it again"};
    }
    return spec.run(argument);
  }

  // Stop and Abort. The drive is told at once, outside `mutex` (another command may
  // hold it across a call to a slow controller), then the device's state follows under
  // it. Meanwhile nothing starts motion (stops_in_flight): the worker skips its
  // supervision step, a move waits, and the drive refuses a start from a command that
  // was under way as the stop went out (StopFirstDrive).
  Result<Json> stop_now(bool abort) {
    ++stops_in_flight;
    ++stops_sent;
    DriveResult r = drive_ok();
    try {
      r = abort ? drive->abort() : drive->stop();
    } catch (const std::exception& e) {
      r = {DriveStatus::rejected, e.what()};
    }
    std::unique_lock lock(mutex);
    struct Landed {  // destroyed before `lock`: under the mutex, whatever returns
      Impl& d;
      ~Landed() {
        --d.stops_in_flight;
        d.estimate_after_recovery.notify_all();
      }
    } landed{*this};
    ++command_epoch;
    const bool was_moving = state == DevState::MOVING;
    supervisor.request_stop(abort);
    if (fly) fly->interrupted = abort ? "Abort" : "Stop";
    if (!r.ok()) {
      const std::string failed = std::string(abort ? "Abort" : "Stop") + " failed: " + r.message;
      // A link that is down already is the cause; a controller that refuses a stop is not.
      raise_fault(failed, r.status == DriveStatus::not_connected || r.status == DriveStatus::timeout);
      return Error{reason::kDriveError, failed + (status_text != failed ? " (device FAULT since: " + status_text + ")" : "")};
    }
    if (was_moving)
      set_state(DevState::MOVING, abort ? "aborting: all legs stopping now" : "stopping: all legs decelerating together");
    // A drive that could not send it yet says so (a controller that does not answer).
    if (!r.message.empty()) return Json(r.message);
    if (!was_moving)
      return Json(abort ? "nothing to abort: the platform was at rest" : "nothing to stop: the platform was at rest");
    return Json(abort ? "aborted" : "stopping");
  }

  // Why motion may not start now, or nothing.
  std::optional<Error> motion_refusal(bool allow_unhomed = false) const {
    switch (state) {
      case DevState::MOVING:
        return Error{reason::kNotAllowed, "a move is in progress (" + status_text + "): Stop, Abort or wait for it"};
      case DevState::FAULT:
        return Error{reason::kNotAllowed, "device is in FAULT: " + status_text + ". Fix the cause, then send Init"};
      case DevState::OFF:
        return Error{reason::kNotAllowed, "motors are off: send On first"};
      case DevState::INIT:
        return Error{reason::kNotAllowed, "device is initialising: wait until it is ON"};
      default:
        break;
    }
    if (!allow_unhomed && !homed())
      return Error{reason::kNotHomed, "the platform is not homed (leg positions unknown): send Home first"};
    if (have_estimate && !estimate_since_recovery())
      return Error{reason::kNotAllowed,
                   "no reading of the legs since the last Init or Reset yet: send the command again in a moment"};
    if (!have_estimate || !estimate.valid())
      return Error{reason::kNotAllowed, std::string("the pose estimate is INVALID (forward kinematics ") +
                                            std::string(kin::to_string(estimate.status)) + "): no move can be planned"};
    return std::nullopt;
  }

  // Parses {"x": 1, "z": -2} or [x, y, z, theta, phi, psi] (mm, deg), the axes in the
  // user frame, into a platform pose: from `base`'s axes (absolute) or adding to them
  // (relative; with "frame": "object" the delta is along and about the object's own axes).
  Result<Pose> target_from(const Json& arg, const Pose& base, bool relative) const {
    const PoseVector base_axes = axes_of(base).vector();
    PoseVector v = base_axes;
    PoseVector delta = PoseVector::Zero();
    bool in_object = false;
    // Named with the value as given: a unit conversion of 1e308 deg would say "inf".
    auto absurd = [&](int a, double given) -> std::optional<Error> {
      if (std::abs(given) <= kAbsurdCoordinate) return std::nullopt;
      const auto& r = config.workspace.axes[a];
      const char* unit = kin::is_angular(a) ? "deg" : "mm";
      return Error{reason::kOutOfRange,
                   fmt::format("{} {} {:g} {} is beyond the axis range [{:g}, {:g}] {}", kin::kAxisNames[a],
                               relative ? "delta" : "=", given, unit, to_protocol(a, r.min), to_protocol(a, r.max),
                               unit)};
    };
    auto take = [&](int a, double given) {
      if (relative) delta[a] += from_protocol(a, given);
      else v[a] = from_protocol(a, given);
    };
    if (arg.is_array()) {
      if (arg.size() != 6)
        return Error{reason::kInvalidValue, "a position is 6 numbers (x, y, z mm, theta, phi, psi deg), got " +
                                                std::to_string(arg.size())};
      for (int a = 0; a < 6; ++a) {
        auto n = finite_number(arg[a]);
        if (!n) return not_finite(std::string(kin::kAxisNames[a]), arg[a]);
        if (auto e = absurd(a, *n)) return *e;
        take(a, *n);
      }
    } else {
      if (!arg.is_object() || arg.empty())
        return Error{reason::kInvalidValue,
                     "expected axes and values, e.g. {\"x\": 1, \"z\": -2} (mm, deg), got " + arg.dump()};
      bool any_axis = false;
      for (auto it = arg.begin(); it != arg.end(); ++it) {
        if (it.key() == "frame" && relative) {
          const std::string frame = it.value().is_string() ? it.value().get<std::string>() : it.value().dump();
          if (frame != "user" && frame != "object")
            return Error{reason::kInvalidValue, "frame '" + frame + "': a relative move is in the \"user\" frame "
                                                                   "(the default) or the \"object\" frame"};
          in_object = frame == "object";
          continue;
        }
        const int a = axis_index(it.key());
        if (a < 0)
          return Error{reason::kUnknownAttribute, "'" + it.key() + "' is not an axis (x, y, z, theta, phi, psi)" +
                                                      (relative ? ", nor \"frame\"" : "")};
        auto n = finite_number(it.value());
        if (!n) return not_finite(it.key(), it.value());
        if (auto e = absurd(a, *n)) return *e;
        take(a, *n);
        any_axis = true;
      }
      if (!any_axis) return Error{reason::kInvalidValue, "no axis to move, e.g. {\"x\": 1} (mm, deg)"};
    }
    if (relative)
      v = in_object ? kin::move_in_object(Pose::from_vector(base_axes), Pose::from_vector(delta)).vector()
                    : base_axes + delta;
    return platform_of(Pose::from_vector(v));
  }

  Json check_json(const kin::PoseCheck& check) const {
    Json reasons = Json::array();
    Json details = Json::array();
    for (const auto& r : check.reasons) {
      reasons.push_back(r.text);
      details.push_back({{"violation", kin::to_string(r.violation)},
                         {"index", r.index},
                         {"value", r.value},
                         {"limit", r.limit},
                         {"unit", r.unit}});
    }
    return Json{{"reachable", check.reachable}, {"reasons", reasons}, {"details", details}};
  }

  Error out_of_range(const kin::PoseCheck& check) const {
    std::string desc;
    for (const auto& r : check.reasons) desc += (desc.empty() ? "" : "; ") + r.text;
    return Error{reason::kOutOfRange, desc};
  }

  // A refusal of a move to `target` that also says how far each axis it changes could
  // go from the set point (the other axes where they are).
  Error with_reach(Error refusal, const Pose& target) const {
    const PoseVector from = axes_of(set_pose).vector(), to = axes_of(target).vector();
    if (!reachable_axes(from, set_point_excess())) return refusal;
    const Json reach = reach_json();
    std::string hints;
    for (int a = 0; a < 6; ++a) {
      if (std::abs(to[a] - from[a]) < 1e-12) continue;
      const Json& r = reach[std::string(kin::kAxisNames[a])];
      hints += fmt::format("{}{} from {:.7g} to {:.7g} {}", hints.empty() ? "" : ", ", kin::kAxisNames[a],
                           r[0].get<double>(), r[1].get<double>(), kin::is_angular(a) ? "deg" : "mm");
    }
    if (!hints.empty()) refusal.desc += "; from here (the other axes where they are) " + hints;
    return refusal;
  }

  // The supervisor's "moving to (pose) in T" names the platform about the pivot; a
  // person reads the axes: the same sentence with the target in the user frame.
  std::string in_user_frame(const std::string& description, const Pose& target) const {
    const std::string lead = "moving to (";
    const auto end = description.find(") in ");
    if (description.rfind(lead, 0) != 0 || end == std::string::npos) return description;
    const PoseVector v = axes_of(target).vector();
    auto clean = [](double x, int decimals) { return std::abs(x) < 0.5 * std::pow(10.0, -decimals) ? 0.0 : x; };
    return fmt::format("moving to ({:.4f}, {:.4f}, {:.4f} mm, {:.6f}, {:.6f}, {:.6f} deg){}", clean(v[0], 4),
                       clean(v[1], 4), clean(v[2], 4), clean(kin::rad_to_deg(v[3]), 6),
                       clean(kin::rad_to_deg(v[4]), 6), clean(kin::rad_to_deg(v[5]), 6), description.substr(end + 1));
  }
  // The machine's axis ranges are on the platform's coordinates about the pivot: in
  // frames other than a pivot's those are not the axes the user reads, so a refusal
  // says whose values it names.
  void say_whose_ranges(kin::PoseCheck& check) const {
    if (frames == pivot_frames(pivot())) return;
    for (auto& r : check.reasons)
      if (r.violation == kin::Violation::axis_range)
        r.text = "the platform in the machine frame (about the object frame's origin): " + r.text;
  }
  // A platform pose (about the pivot) as T_MP, as machine_position reads it.
  Json machine_pose_json(const Pose& about_pivot) const {
    const PoseVector mp = kin::platform_in_machine(about_pivot, pivot()).to_pose().vector();
    Json out = Json::array();
    for (int a = 0; a < 6; ++a) out.push_back(reported(a, mp[a]));
    return out;
  }

  Result<Json> move_to(const Pose& target) {
    if (auto refusal = motion_refusal()) return *refusal;
    kin::PoseCheck check = kin::check_pose(config.geometry, config.workspace, target, pivot());
    say_whose_ranges(check);
    for (auto& r : user_limit_reasons_from_set_point(target)) {
      check.reasons.push_back(std::move(r));
      check.reachable = false;
    }
    if (!check.reachable) return with_reach(out_of_range(check), target);
    const std::string below = below_resolution(target);
    auto started = supervisor.start_move(estimate, target, pivot(), speed, acceleration);
    if (!started) return started.error();
    set_pose = target;
    set_pose_known = true;
    const std::string description = in_user_frame(started.value().description, target);
    set_state(DevState::MOVING, description);
    Json reply = started.value().to_json();
    reply["message"] = description;
    reply["target"] = reported_pose(target);
    reply["machine_target"] = machine_pose_json(target);
    if (!below.empty()) {
      reply["warning"] = below;
      reply["message"] = reply["message"].get<std::string>() + "; warning: " + below;
      spdlog::warn("{}: {}", options.name, below);
    }
    return reply;
  }

  // The axes whose requested change is below what the axis resolves: such a move runs
  // (the closed loop still brings the platform inside the static thresholds) but the
  // caller should know that the change itself cannot be seen. Empty when none.
  std::string below_resolution(const Pose& target) const {
    // In the user frame: the axes the user moved, not the platform's about the pivot.
    const PoseVector change = axes_of(target).vector() - axes_of(set_pose).vector();
    std::string axes;
    for (int a = 0; a < 6; ++a) {
      const double c = std::abs(change[a]);
      const double resolution = config.axes[a].resolution;
      // An axis not asked to change may differ by the rounding of the frames' conversion.
      if (c < 1e-6 * resolution || c >= 0.5 * resolution) continue;
      axes += fmt::format("{}{} {:.3g} {} (resolution {:.3g} {})", axes.empty() ? "" : ", ", kin::kAxisNames[a],
                          kin::is_angular(a) ? c * 1e6 : c * 1e3, kin::is_angular(a) ? "urad" : "um",
                          kin::is_angular(a) ? resolution * 1e6 : resolution * 1e3, kin::is_angular(a) ? "urad" : "um");
    }
    return axes.empty() ? "" : "the change is below the axis resolution: " + axes;
  }

  Result<Json> check_move(const Json& arg) const {
    auto target = target_from(arg, set_pose, false);
    if (!target) return target.error();
    kin::PoseCheck check = kin::check_pose(config.geometry, config.workspace, target.value(), pivot());
    say_whose_ranges(check);
    for (auto& r : user_limit_reasons_from_set_point(target.value())) {
      check.reasons.push_back(std::move(r));
      check.reachable = false;
    }
    Json out = check_json(check);
    // Which limit: the user's (user_limits) or the machine's.
    for (std::size_t i = 0; i < check.reasons.size(); ++i)
      out["details"][i]["limit_kind"] =
          check.reasons[i].text.find("user limit") != std::string::npos ? "user" : "machine";
    if (check.reachable) {
      if (auto refusal = motion_refusal()) {
        out["can_start_now"] = false;
        out["refusal"] = refusal->desc;
      } else if (auto planned = supervisor.feasibility(estimate, target.value(), pivot(), speed, acceleration)) {
        out["can_start_now"] = true;
        out["duration_s"] = planned.value();
      } else {
        // The planner's own refusal, as MoveTo would meet it: reachable poses that no
        // plan can reach with the limits in force are not reachable now.
        out["reachable"] = false;
        out["can_start_now"] = false;
        out["reasons"].push_back(planned.error().desc);
        out["details"].push_back({{"violation", "plan"}, {"index", -1}, {"value", nullptr}, {"limit", nullptr},
                                  {"unit", ""}});
      }
    }
    out["leg_deltas_mm"] = legs_json(check.leg_deltas);
    return out;
  }

  // --- the worker --------------------------------------------------------------

  // Reads and supervises at the supervision rate while anything moves, whatever the
  // estimate rate (a leg that stops following its motor is caught within a fraction of
  // the dynamic threshold, not after a second of travel at 1 Hz), and at the estimate
  // rate at rest; the recorder's rows and the update events follow the estimate rate.
  void run_worker() {
    const auto period_of = [](double hz) {
      return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / std::max(1.0, hz)));
    };
    const auto estimate_period = period_of(options.estimate_rate_hz);
    auto next_estimate = Clock::now() + estimate_period;
    auto last_cycle = Clock::now();
    while (running.load()) {
      {
        std::unique_lock lock(wake_mutex);
        for (;;) {
          // A move begun meanwhile (set_state MOVING) wakes the worker: its next cycle is
          // then one supervision period after the last.
          const auto due = supervising.load() ? std::min(next_estimate, last_cycle + period_of(supervision_rate_hz))
                                              : next_estimate;
          if (!running.load() || Clock::now() >= due) break;
          wake.wait_until(lock, due);
        }
      }
      if (!running.load()) break;
      last_cycle = Clock::now();
      const bool publish = last_cycle >= next_estimate;
      if (publish) {
        next_estimate += estimate_period;
        if (last_cycle > next_estimate + 10 * estimate_period) next_estimate = last_cycle + estimate_period;  // do not burst after a stall
      }
      cycle(publish);
    }
  }

  // With `mutex` held: whether the worker must read at the supervision rate (a move, a
  // Stop braking, a fly scan, a leg the drive reports moving); wakes it when it must.
  void watch_motion() {
    const bool moving = state == DevState::MOVING || supervisor.phase() != Phase::idle || fly.has_value() ||
                        (have_estimate && estimate.legs.any_moving());
    if (!moving) {
      supervising.store(false);
      return;
    }
    if (supervising.exchange(true)) return;
    std::lock_guard lock(wake_mutex);
    wake.notify_all();
  }

  // `publish`: an estimate period is due: the recorder's row and the update events (a
  // cycle in between, at the supervision rate, supervises and records only a plan's end
  // or a change of state).
  void cycle(bool publish = true) {
    LegReadings readings;
    std::uint64_t epoch_at_read = 0;
    std::uint64_t recoveries_at_read = 0;
    {
      std::lock_guard lock(mutex);
      epoch_at_read = command_epoch;
      recoveries_at_read = recoveries;
    }
    const DriveResult r = drive->read(readings);
    const double now = wall_now();
    std::uint64_t frames_at_solve = 0;
    DevState state_before = DevState::UNKNOWN;
    std::string status_before;
    bool changed = false;
    {
      std::lock_guard lock(mutex);
      state_before = state;
      status_before = status_text;
      if (pending_pivot) {
        estimator.set_pivot(*pending_pivot);
        pending_pivot.reset();
      }
      frames_at_solve = frames_epoch;
    }
    std::optional<Estimate> e;
    if (r.ok()) e = estimator.update(readings, now);
    {
      std::lock_guard lock(mutex);
      stats = estimator.stats();
      readings_stale = !r.ok();
      if (!r.ok()) {
        if (state != DevState::FAULT && recoveries_at_read == recoveries) {
          if (fly) fail_fly_on_lost_link(std::string(to_string(r.status)) + ": " + r.message);
          supervisor.abandon();
          raise_fault(std::string("drive: ") + to_string(r.status) + ": " + r.message +
                          ". The device recovers by itself once the controller answers again (or send Init)",
                      /*link=*/true);
        }
      } else if (frames_at_solve != frames_epoch) {
        // Solved about the pivot before a frame change: the next cycle solves about the new one.
      } else {
        estimate = *e;
        have_estimate = true;
        recoveries_at_estimate = recoveries_at_read;
        if (state == DevState::FAULT && !fault_needs_init && !first_fault.empty() && recoveries_at_read == recoveries)
          link_back();
        if (reconcile_pending) reconcile_set_point(*reconcile_pending);  // or again at the next one
        if (lost_fly) amend_lost_fly();
        // The row first, with the plan the reading was taken under: the reading that shows
        // a plan's end (the step below ends its phase) is the last row of that plan, and a
        // fly scan's last trigger is interpolated between it and the one before.
        const std::optional<RecorderRow> row = row_now();
        const Phase phase_before = supervisor.phase();
        // Nothing starts while a Stop is on its way (stop_now): the drive would refuse it.
        const bool stop_on_its_way = stops_in_flight.load() > 0;
        if (epoch_at_read == command_epoch && !stop_on_its_way) apply(supervisor.step(estimate, state));
        if (row && (publish || supervisor.phase() != phase_before)) recorder.add(*row);
        if (!stop_on_its_way) step_fly();
      }
      changed = state != state_before || status_text != status_before;
      supervision_rate_hz = supervisor.supervision_rate_hz();
      watch_motion();
    }
    estimate_after_recovery.notify_all();
    if (publish || changed) notify();
  }

  // --- the data recorder and fly scans (with `mutex` held) ----------------------

  // The estimate's row for the recorder, when it records.
  std::optional<RecorderRow> row_now() const {
    if (!recording && !fly) return std::nullopt;
    const std::optional<double> t = supervisor.running_plan_time(estimate);
    return make_row(t ? *t : -1, supervisor.reference_pose(estimate));
  }

  void record_row(double plan_time, const std::optional<Pose>& reference) { recorder.add(make_row(plan_time, reference)); }

  // The estimate as a row at `plan_time` (-1: no plan runs) of the running plan, whose
  // reference pose then is `reference` (none: the set pose).
  RecorderRow make_row(double plan_time, const std::optional<Pose>& reference) const {
    RecorderRow row;
    row.time = estimate.legs.time;
    row.plan_time = plan_time;
    row.plan = plan_time >= 0 ? supervisor.plan_serial() : 0;
    row.axes = axes_of(estimate.pose).vector();
    row.set_axes = axes_of(reference ? *reference : set_pose).vector();
    row.encoder = estimate.legs.encoder;
    row.leg_error = supervisor.leg_errors(estimate, set_pose, pivot());
    return row;
  }

  Json recorder_json() const {
    const auto oldest = recorder.oldest_time(), newest = recorder.newest_time();
    return Json{{"on", recording},
                {"fly_scan", fly.has_value()},
                {"rows", recorder.size()},
                {"capacity", recorder.capacity()},
                {"seconds", double(recorder.capacity()) / std::max(1.0, options.estimate_rate_hz)},
                {"oldest", oldest ? Json(*oldest) : Json(nullptr)},
                {"newest", newest ? Json(*newest) : Json(nullptr)}};
  }

  static Json recorder_columns() {
    Json c = Json::array({"time", "plan_time"});
    for (std::string_view a : kin::kAxisNames) c.push_back(std::string(a));
    for (std::string_view a : kin::kAxisNames) c.push_back(std::string(a) + "_set");
    for (int i = 1; i <= 6; ++i) c.push_back(fmt::format("leg{}", i));
    for (int i = 1; i <= 6; ++i) c.push_back(fmt::format("leg{}_error", i));
    return c;
  }

  Json recorder_row_json(const RecorderRow& r) const {
    Json row = Json::array({r.time, r.plan_time >= 0 ? Json(r.plan_time) : Json(nullptr)});
    for (int a = 0; a < 6; ++a) row.push_back(reported(a, r.axes[a]));
    for (int a = 0; a < 6; ++a) row.push_back(reported(a, r.set_axes[a]));
    for (int i = 0; i < 6; ++i) row.push_back(on_grid(r.encoder[i], config.legs.encoder_counts_per_mm));
    for (int i = 0; i < 6; ++i) row.push_back(on_grid(r.leg_error[i], 100 * config.legs.encoder_counts_per_mm));
    return row;
  }

  // The fly scan's text for Status while its line runs.
  std::string fly_progress(const FlyRun& f, std::size_t fired) const {
    const double now = supervisor.running_plan_time(estimate).value_or(0);
    const double left = std::max(0.0, f.trigger_times.empty() ? 0.0 : f.trigger_times.back() - now);
    return fmt::format("fly scan {}: trigger {} of {}, {:.2f} s of scanning left", fly_axes_text(f.axes), fired,
                       f.request.intervals + 1, left);
  }

  static std::string fly_axes_text(const Json& axes) {
    std::string text;
    for (const auto& [name, range] : axes.items()) {
      text += fmt::format("{}{} {:g} to {:g} {}", text.empty() ? "" : ", ", name, range[0].get<double>(),
                          range[1].get<double>(), kin::is_angular(axis_index(name)) ? "deg" : "mm");
    }
    return text;
  }

  void step_fly() {
    if (!fly) return;
    FlyRun& f = *fly;
    if (f.stage == FlyRun::Stage::approach) {
      if (supervisor.phase() != Phase::idle) return;
      if (f.interrupted || state != DevState::ON) {
        end_fly(f.interrupted ? "stopped" : "failed",
                fmt::format("{} before the line began ({})", f.interrupted ? *f.interrupted : "ended", status_text));
        return;
      }
      start_fly_line();
      return;
    }
    if (supervisor.phase() != Phase::idle) {
      const double now = supervisor.running_plan_time(estimate).value_or(0);
      const std::size_t fired = std::size_t(
          std::upper_bound(f.trigger_times.begin(), f.trigger_times.end(), now) - f.trigger_times.begin());
      if (fired != f.announced && state == DevState::MOVING && !f.interrupted) {
        f.announced = fired;
        status_text = fly_progress(f, fired);
      }
      return;
    }
    const bool done = !f.interrupted && state == DevState::ON;
    end_fly(done ? "done" : f.interrupted ? "stopped" : "failed",
            done ? "" : fmt::format("{} during the line ({})", f.interrupted ? *f.interrupted : "ended", status_text));
  }

  void start_fly_line() {
    FlyRun& f = *fly;
    std::vector<double> times;
    std::shared_ptr<const motion::MovePlan> line_plan;
    const auto planner = [&](const Pose& from, const motion::PlanRequest& request)
        -> Result<std::shared_ptr<const motion::MovePlan>> {
      motion::FlyScanRequest r = f.request;
      r.plan = request;
      r.line_from = from;
      r.run_up_fraction = f.planned.run_up_fraction;
      motion::FlyScanResult planned = motion::plan_fly_scan(config, r);
      if (!planned.ok()) return plan::refusal(planned.status, planned.reasons);
      TriggerPlan triggers = f.output;
      triggers.times = planned.plan.trigger_times;
      const DriveResult armed = drive->arm_triggers(triggers);
      if (!armed.ok()) return Error{reason::kDriveError, "the trigger output could not be armed: " + armed.message};
      times = planned.plan.trigger_times;
      line_plan = std::make_shared<const motion::MovePlan>(std::move(planned.plan.line));
      return line_plan;
    };
    auto started = supervisor.start_path(estimate, pivot(), speed, acceleration, planner, /*straight=*/true);
    if (!started) {
      end_fly("failed", "the line could not start: " + started.error().desc);
      return;
    }
    f.trigger_times = std::move(times);
    f.line_plan = std::move(line_plan);
    f.line_plan_serial = supervisor.plan_serial();
    f.stage = FlyRun::Stage::line;
    f.line_started = estimate.legs.time;
    // The line's plan time 0 is this reading: the platform stands at the run-up start
    // until the drive begins the plan. A host that reads late after that (a loaded one)
    // still has a row before the first trigger to interpolate from.
    record_row(0, estimate.pose);
    set_pose = *supervisor.target();
    set_pose_known = true;
    set_state(DevState::MOVING, fly_progress(f, 0));
  }


  // The scan's result: per trigger the time the drive fired it and the estimate then:
  // the line's reference pose at that plan time plus the estimate's deviation from it,
  // interpolated from the recorder. The deviation is small and smooth where the pose is
  // not (the run-up and run-down accelerate): rows far apart on a loaded host still
  // place a trigger in them on the measured path.
  // `known`: the edges known to have fired when the drive cannot be asked (a lost link).
  void end_fly(const std::string& outcome, const std::string& why,
               const std::optional<std::vector<double>>& known = std::nullopt) {
    FlyRun f = std::move(*fly);
    fly.reset();
    std::vector<double> edges;
    DriveResult got = drive_ok();
    if (known) edges = *known;
    else if (f.stage == FlyRun::Stage::line) got = drive->fired_triggers(edges);
    std::size_t missing = 0;
    Json rows = fly_rows(f, edges, missing);
    const std::size_t planned = std::size_t(f.request.intervals) + 1;
    std::string message =
        outcome == "done"
            ? fmt::format("fly scan done: {} of {} triggers, {}", edges.size(), planned, fly_axes_text(f.axes))
            : fmt::format("fly scan {}: {} of {} triggers fired; {}", outcome, edges.size(), planned, why);
    if (!got.ok()) message += "; the fired triggers could not be read: " + got.message;
    if (missing > 0) message += fmt::format("; {} trigger poses are not in the recorder", missing);
    Json columns = Json::array({"time"});
    for (std::string_view a : kin::kAxisNames) columns.push_back(std::string(a));
    fly_result["state"] = outcome;
    fly_result["message"] = message;
    fly_result["triggers_fired"] = edges.size();
    fly_result["columns"] = columns;
    fly_result["rows"] = rows;
    fly_result["recorded"] = {{"from", std::isnan(f.line_started) ? Json(nullptr) : Json(f.line_started)},
                              {"to", estimate.legs.time}};
    spdlog::info("{}: {}", options.name, message);
    if (outcome == "done") status_text = message;
  }

  // The link to the controller was lost while a fly scan ran (with `cause`): the scan
  // fails now, so that no client waits for a link that may not come back, with the
  // triggers the last reading shows fired (the drive fires them on its own clock at
  // their plan times, and that reading's plan time had passed them). The controller
  // may fire more until the link is back and the drive stops it: the edges it kept
  // replace the known ones then (amend_lost_fly). Called before the supervisor forgets
  // the line.
  void fail_fly_on_lost_link(const std::string& cause) {
    FlyRun& f = *fly;
    if (f.stage != FlyRun::Stage::line) {
      end_fly("failed", "the link to the controller was lost before the line began (" + cause + ")");
      return;
    }
    const double reached = supervisor.running_plan_time(estimate).value_or(-1);
    const std::vector<double> known(f.trigger_times.begin(),
                                    std::upper_bound(f.trigger_times.begin(), f.trigger_times.end(), reached));
    lost_fly = f;
    end_fly("failed",
            fmt::format("the link to the controller was lost during the line ({}). These {} are known to have fired: "
                        "the last reading was at plan time {:.4f} s, past them (their times as planned); the "
                        "controller may have fired more before the link came back and its motion was stopped, read "
                        "from it then",
                        cause, known.size(), reached),
            known);
  }

  // The first reading after a fly scan's link was lost: the edges the controller fired
  // (up to the stop that ended its motion) replace the ones known at the loss; a pose
  // after the last reading before the loss is not known (null), the platform was not
  // supervised then.
  void amend_lost_fly() {
    FlyRun f = std::move(*lost_fly);
    lost_fly.reset();
    std::vector<double> edges;
    const DriveResult got = drive->fired_triggers(edges);
    const std::size_t known = fly_result.value("triggers_fired", std::size_t(0));
    std::string message = fly_result.value("message", std::string());
    if (!got.ok()) {
      message += "; after the link came back its edges could not be read: " + got.message;
    } else if (edges.size() < known) {
      message += fmt::format("; after the link came back the controller reported {} edges, fewer than the {} known: "
                             "the known ones are kept", edges.size(), known);
    } else {
      std::size_t missing = 0;
      fly_result["rows"] = fly_rows(f, edges, missing);
      fly_result["triggers_fired"] = edges.size();
      message = fmt::format("fly scan failed: {} of {} triggers fired, as the controller reported once the link was "
                            "back ({} known before); the link to the controller was lost during the line{}",
                            edges.size(), f.request.intervals + 1, known,
                            missing > 0 ? fmt::format("; {} trigger poses are not known (fired after the last reading "
                                                      "before the link was lost)", missing)
                                        : std::string());
    }
    fly_result["message"] = message;
    spdlog::warn("{}: {}", options.name, message);
  }

  // One row per edge (s of plan time): the time from the first trigger fired (as the
  // drive timed it: the first row reads 0, not the first pulse's lateness against its
  // planned time) and the pose there, null where the recorder does not hold it
  // (`missing` counts those).
  Json fly_rows(const FlyRun& f, const std::vector<double>& edges, std::size_t& missing) const {
    Json rows = Json::array();
    const double first = !edges.empty() ? edges.front() : f.trigger_times.empty() ? 0 : f.trigger_times.front();
    for (double edge : edges) {
      Json row = Json::array({std::round((edge - first) * 1e6) / 1e6});
      std::optional<PoseVector> axes;
      if (f.line_plan) {
        if (const auto deviation = recorder.deviation_at_plan_time(edge, f.line_plan_serial))
          axes = axes_of(plan::reference_pose(*f.line_plan, edge)).vector() + *deviation;
      }
      if (!axes) ++missing;
      for (int a = 0; a < 6; ++a) row.push_back(axes ? Json(reported(a, (*axes)[a])) : Json(nullptr));
      rows.push_back(row);
    }
    return rows;
  }

  // Trajectory: one continuous motion through every point (motion::plan_trajectory),
  // supervised as a move; the move attribute's via_points say how close it passed each.
  Result<Json> start_trajectory(const Json& arg) {
    if (auto refusal = motion_refusal()) return *refusal;
    const char* usage =
        "Trajectory takes {\"points\": [{\"x\": 1, \"z\": 0.2}, ...], \"speed\": mm/s} or with \"times\": "
        "[s, ...] (one per point, from the start) instead of speed; axes a point leaves out keep the previous "
        "point's value; optional \"overshoot_tolerance\": how far (mm, deg) an axis may pass beyond two "
        "consecutive points between them, default 0";
    if (!arg.is_object() || !arg.contains("points") || !arg["points"].is_array() || arg["points"].empty())
      return Error{reason::kInvalidValue, std::string(usage) + ", got " + arg.dump()};
    for (const auto& [key, value] : arg.items()) {
      if (key != "points" && key != "speed" && key != "times" && key != "overshoot_tolerance")
        return Error{reason::kInvalidValue, "'" + key + "' is not a Trajectory field: " + usage};
    }
    constexpr std::size_t kMaxPoints = 1000;
    const Json& given = arg["points"];
    if (given.size() > kMaxPoints)
      return Error{reason::kInvalidValue, fmt::format("{} points: a trajectory takes at most {}", given.size(), kMaxPoints)};
    std::vector<Pose> points;
    Pose previous = set_pose;
    for (std::size_t k = 0; k < given.size(); ++k) {
      auto point = target_from(given[k], previous, false);
      if (!point) {
        Error e = point.error();
        e.desc = fmt::format("point {}: {}", k + 1, e.desc);
        return e;
      }
      const auto beyond = user_limit_reasons(point.value());
      if (!beyond.empty()) return Error{reason::kOutOfRange, fmt::format("point {}: {}", k + 1, beyond.front().text)};
      points.push_back(point.value());
      previous = point.value();
    }
    motion::TrajectoryTiming timing;
    if (arg.contains("speed") == arg.contains("times"))
      return Error{reason::kInvalidValue, std::string("give either speed or times: ") + usage};
    if (arg.contains("speed")) {
      const auto v = finite_number(arg["speed"]);
      if (!v || !(*v > 0)) return Error{reason::kInvalidValue, "speed must be a number above 0 (mm/s), got " + arg["speed"].dump()};
      timing.speed_mm_s = *v;
    } else {
      if (!arg["times"].is_array() || arg["times"].size() != given.size())
        return Error{reason::kInvalidValue, fmt::format("times must hold one time per point ({}), got {}", given.size(),
                                                        arg["times"].dump())};
      timing.times_s.push_back(0);
      for (const auto& t : arg["times"]) {
        const auto n = finite_number(t);
        if (!n) return not_finite("times", t);
        timing.times_s.push_back(*n);
      }
    }
    motion::TrajectoryShape shape;  // 0: shape-preserving, never past the points
    if (arg.contains("overshoot_tolerance")) {
      const auto v = finite_number(arg["overshoot_tolerance"]);
      if (!v || !(*v >= 0))
        return Error{reason::kInvalidValue, "overshoot_tolerance must be a number of 0 or more (mm, deg), got " +
                                                arg["overshoot_tolerance"].dump()};
      shape.overshoot_mm = from_protocol(0, *v);
      shape.overshoot_rad = from_protocol(3, *v);
    }
    const auto planner = [&](const Pose& from, const motion::PlanRequest& base)
        -> Result<std::shared_ptr<const motion::MovePlan>> {
      std::vector<Pose> path{from};
      path.insert(path.end(), points.begin(), points.end());
      motion::PlanRequest request = base;
      request.mode = motion::ExecutionMode::pvt;
      motion::PlanResult planned = motion::plan_trajectory(config, path, timing, request, shape);
      if (!planned.ok()) return plan::refusal(planned.status, planned.reasons);
      return std::shared_ptr<const motion::MovePlan>(std::make_shared<motion::MovePlan>(std::move(planned.plan)));
    };
    // The via times come from the plan; a first planning gives them (and every refusal)
    // before anything moves; start_path plans again from the same start.
    auto dry = planner(supervisor.path_start(estimate), supervisor.path_request(estimate, pivot(), speed, acceleration));
    if (!dry) return dry.error();
    std::vector<double> vias;
    for (std::size_t j = 1; j < dry.value()->via.size(); ++j) vias.push_back(dry.value()->via[j].time_s);
    auto started = supervisor.start_path(estimate, pivot(), speed, acceleration, planner, /*straight=*/false, vias);
    if (!started) return started.error();
    set_pose = points.back();
    set_pose_known = true;
    const std::string text = fmt::format("trajectory through {} points in {:.3f} s", points.size(),
                                         dry.value()->duration_s);
    set_state(DevState::MOVING, text);
    Json reply = started.value().to_json();
    reply["message"] = text;
    reply["via_times_s"] = vias;
    return reply;
  }

  Result<Json> start_fly_scan(const Json& arg) {
    if (auto refusal = motion_refusal()) return *refusal;
    const char* usage =
        "FlyScan takes {\"axes\": {\"z\": [start, end]}, \"intervals\": N, \"time\": s per interval} "
        "(mm, deg; optional \"output\": 1-16, \"pulse_width\": s)";
    if (!arg.is_object() || !arg.contains("axes") || !arg["axes"].is_object() || arg["axes"].empty())
      return Error{reason::kInvalidValue, std::string(usage) + ", got " + arg.dump()};
    for (const auto& [key, value] : arg.items()) {
      if (key != "axes" && key != "intervals" && key != "time" && key != "output" && key != "pulse_width")
        return Error{reason::kInvalidValue, "'" + key + "' is not a FlyScan field: " + usage};
    }
    Json first = Json::object(), last = Json::object();
    for (const auto& [name, range] : arg["axes"].items()) {
      if (axis_index(name) < 0)
        return Error{reason::kUnknownAttribute, "'" + name + "' is not an axis (x, y, z, theta, phi, psi)"};
      if (!range.is_array() || range.size() != 2)
        return Error{reason::kInvalidValue, name + " takes [start, end] (" +
                                                (kin::is_angular(axis_index(name)) ? "deg" : "mm") + "), got " +
                                                range.dump()};
      first[name] = range[0];
      last[name] = range[1];
    }
    if (!arg.contains("intervals") || !arg["intervals"].is_number_integer())
      return Error{reason::kInvalidValue, "intervals must be a whole number (triggers = intervals + 1): " +
                                              std::string(usage)};
    const auto time = arg.contains("time") ? finite_number(arg["time"]) : std::nullopt;
    if (!time) return Error{reason::kInvalidValue, "time (s per interval) must be a finite number: " + std::string(usage)};
    TriggerPlan output;
    if (arg.contains("output")) {
      if (!arg["output"].is_number_integer())
        return Error{reason::kInvalidValue, "output must be a whole number (1-16), got " + arg["output"].dump()};
      output.output = arg["output"].get<int>();
    }
    if (arg.contains("pulse_width")) {
      const auto width = finite_number(arg["pulse_width"]);
      if (!width) return not_finite("pulse_width", arg["pulse_width"]);
      output.pulse_width = *width;
    }
    if (!drive->has_trigger_output())
      return Error{reason::kNotAllowed, "the drive (" + drive->describe() +
                                            ") has no trigger output: a fly scan needs one to time its triggers"};
    const auto start = target_from(first, set_pose, false);
    if (!start) return start.error();
    const auto end = target_from(last, set_pose, false);
    if (!end) return end.error();
    motion::FlyScanRequest request;
    request.first = start.value();
    request.last = end.value();
    request.intervals = arg["intervals"].get<int>();
    request.interval_s = *time;
    request.start_tolerance = supervisor.static_thresholds().pose;
    TriggerPlan spaced = output;
    spaced.times = {0.0, *time};
    if (auto refusal = check_trigger_plan(spaced, 1.0 / 1024)) return Error{reason::kInvalidValue, refusal->message};
    request.plan = supervisor.path_request(estimate, pivot(), speed, acceleration);
    const motion::FlyScanResult planned = motion::plan_fly_scan(config, request);
    if (!planned.ok()) return plan::refusal(planned.status, planned.reasons);
    motion::FlyScanPlan p = planned.plan;
    // After start-up no leg's place in its lash is known, so the line could not take it
    // up: the platform then goes further back first, far enough for every leg to cross
    // twice its lash in the scan's direction before the first point.
    if (!supervisor.backlash_known()) {
      const kin::PoseVector d = request.last.vector() - request.first.vector();
      const double h = 1e-3;
      const kin::LegVector slope = (kin::leg_deltas(config.geometry, Pose::from_vector(request.first.vector() + h * d),
                                                    pivot()) -
                                    kin::leg_deltas(config.geometry, request.first, pivot())) / h;
      double back = 0;
      for (int i = 0; i < 6; ++i) {
        if (std::abs(slope[i]) > 1e-9) back = std::max(back, 2 * config.legs.backlash[i] / std::abs(slope[i]));
      }
      back = std::min(back, 1.0);
      motion::FlyScanRequest further = request;
      further.line_from = Pose::from_vector(p.run_up_start.vector() - back * d);
      further.run_up_fraction = p.run_up_fraction;
      const motion::FlyScanResult again = motion::plan_fly_scan(config, further);
      if (!again.ok()) return plan::refusal(again.status, again.reasons);
      const double fraction = p.run_up_fraction;
      p = again.plan;
      p.run_up_start = *further.line_from;
      p.run_up_fraction = fraction;
    }
    for (const auto& [pose, part] : {std::pair{&p.run_up_start, "the run-up start"},
                                     std::pair{&p.run_down_end, "the run-down end"}}) {
      const auto beyond = user_limit_reasons(*pose);
      if (!beyond.empty()) return Error{reason::kOutOfRange, std::string(part) + ": " + beyond.front().text};
    }
    auto approach = move_to(p.run_up_start);
    if (!approach) {
      Error e = approach.error();
      e.desc = "the move to the run-up start: " + e.desc;
      return e;
    }
    FlyRun run;
    run.request = request;
    run.planned = p;
    run.output = output;
    run.axes = arg["axes"];
    fly = std::move(run);
    Json run_up = Json::object();
    const PoseVector scanned = axes_of(request.last).vector() - axes_of(request.first).vector();
    for (const auto& [name, range] : arg["axes"].items()) {
      const int a = axis_index(name);
      run_up[name] = to_protocol(a, scanned[a] * p.run_up_fraction);
    }
    const double approach_s = approach.value().value("duration_s", 0.0);
    fly_result = Json{{"state", "running"},
                      {"axes", arg["axes"]},
                      {"intervals", request.intervals},
                      {"time", request.interval_s},
                      {"output", output.output},
                      {"pulse_width", output.pulse_width},
                      {"run_up", run_up},
                      {"run_up_s", p.run_up_s},
                      {"min_run_up_s", p.min_run_up_s},
                      {"line_duration_s", p.line.duration_s},
                      {"approach_duration_s", approach_s}};
    status_text = "fly scan " + fly_axes_text(arg["axes"]) + ": moving to the run-up start";
    Json reply = fly_result;
    reply["message"] = fmt::format("fly scan of {} triggers: moving to the run-up start, then {:.3f} s of line move",
                                   request.intervals + 1, p.line.duration_s);
    reply["duration_s"] = approach_s + p.line.duration_s;
    return reply;
  }

  // A fault of the link alone (the hexapod did nothing wrong) ends when the drive
  // reads again: the drive has re-synchronised (stopped leftover motion, re-read its
  // state), and the set point follows the pose the platform is at now.
  void link_back() {
    const std::string was = first_fault;
    leave_fault();
    reconcile_set_point("the link came back");
    const std::optional<std::string> rest = supervisor.rest_off_abandoned_line(estimate);
    if (rest) spdlog::warn("{}: the platform {}, where the motion left on the controller was stopped", options.name, *rest);
    set_state(idle_state(), "link to the controller is back and re-synchronised: " +
                                std::string(homed() ? "ready" : "ready, not homed: send Home before moving") +
                                (rest ? "; the platform " + *rest : std::string()) + " (the fault was: " + was + ")");
  }

  void apply(const SupervisorOutcome& outcome) {
    if (!outcome.new_state) {
      if (outcome.progress && state == DevState::MOVING) status_text = *outcome.progress;
      return;
    }
    if (*outcome.new_state == DevState::FAULT) raise_fault(outcome.status, !outcome.hexapod_fault);
    else set_state(*outcome.new_state, outcome.status);
    if (outcome.reconcile_set_point) reconcile_set_point(std::string("'") + outcome.status + "'");
    if (outcome.persist) persist();
  }

  void notify() {
    std::function<void()> l;
    {
      std::lock_guard lock(listener_mutex);
      l = listener;
      for (const auto& observer : observers) observer();
    }
    if (l) l();
  }

  DevState idle_state() const { return homed() ? DevState::ON : DevState::STANDBY; }

  DeviceSchema schema;  // declared once in declare_schema(), then only read

  // --- what readings share (with `mutex` held) ---------------------------------

  AttributeReading reading() const {
    AttributeReading out;
    out.time = have_estimate ? estimate.wall_time : wall_now();
    return out;
  }
  bool estimate_valid() const { return have_estimate && estimate.valid(); }
  // A drive that cannot be read leaves the last real values, marked INVALID: never a
  // guess. Positions are unknown too while the platform is not homed (the encoders count
  // from wherever they were at power-up): unknown means INVALID, never a plausible number.
  bool positions_unknown() const { return readings_stale || !homed(); }
  Quality quality_of_estimate() const {
    return !estimate_valid() || positions_unknown() ? Quality::INVALID
           : state == DevState::MOVING              ? Quality::CHANGING
                                                    : Quality::VALID;
  }
  // An axis's quality: its machine bands (about the pivot, the platform's side), and
  // ALARM outside the user limits (user frame) by more than the static threshold, as a
  // pose at a limit ends anywhere within that threshold of it.
  Quality axis_quality(int a) const {
    if (!estimate_valid() || positions_unknown()) return Quality::INVALID;
    if (state == DevState::MOVING) return Quality::CHANGING;
    const auto b = bands(a);
    const double internal = estimate.pose.vector()[a];
    const double user_excess = std::abs(user_limits.excess(user_axes(estimate.pose, frames))[a]);
    const double tolerance = to_protocol(a, supervisor.static_thresholds().pose[a]);
    if (internal > b.max_alarm || internal < b.min_alarm || user_excess > tolerance) return Quality::ALARM;
    if (internal > b.max_warning || internal < b.min_warning) return Quality::WARNING;
    return Quality::VALID;
  }
  // `position`'s quality: the worst of its axes'.
  Quality position_quality() const {
    auto severity = [](Quality q) {
      switch (q) {
        case Quality::INVALID: return 4;
        case Quality::ALARM: return 3;
        case Quality::WARNING: return 2;
        case Quality::CHANGING: return 1;
        case Quality::VALID: return 0;
      }
      return 0;
    };
    Quality worst = Quality::VALID;
    for (int a = 0; a < 6; ++a) {
      const Quality q = axis_quality(a);
      if (severity(q) > severity(worst)) worst = q;
    }
    return worst;
  }
  // Why the platform's place is not known well enough to answer Reach or store it as a
  // position, in the words a move's refusal uses; nothing when it is. (A move in
  // progress is no reason: its set point is its target.)
  std::optional<Error> place_refusal() const {
    if (state == DevState::FAULT)
      return Error{reason::kNotAllowed, "device is in FAULT: " + status_text + ". Fix the cause, then send Init"};
    if (state == DevState::INIT) return Error{reason::kNotAllowed, "device is initialising: wait until it is ON"};
    if (!homed())
      return Error{reason::kNotHomed, "the platform is not homed (leg positions unknown): send Home first"};
    if (readings_stale || !estimate_valid())
      return Error{reason::kNotAllowed, std::string("the pose estimate is INVALID (forward kinematics ") +
                                            std::string(kin::to_string(estimate.status)) +
                                            (readings_stale ? ", the controller cannot be read" : "") +
                                            "): the platform's place is not known"};
    if (!set_pose_known) return Error{reason::kNotAllowed, "no set point yet: wait for the first reading of the legs"};
    return std::nullopt;
  }
  Quality quality_of_legs() const {
    return positions_unknown() ? Quality::INVALID : state == DevState::MOVING ? Quality::CHANGING : Quality::VALID;
  }
  AttributeReading legs_reading(Json value) const {
    AttributeReading out = reading();
    out.value = std::move(value);
    out.quality = quality_of_legs();
    return out;
  }

  // What readings report: an axis on the decimal grid just finer than a tenth of its
  // resolution (0.1 um, 1e-6 deg on the M3: finer digits are below anything the axis
  // resolves, and a value typed by a user stays as typed), a leg to one encoder count.
  // An axis value (internal units) as reported.
  double reported(int a, double axis_value) const {
    return on_grid(to_protocol(a, axis_value), decimal_grid(to_protocol(a, config.axes[a].resolution / 10)));
  }
  // A platform pose (about the pivot) as the six axes report it, in the user frame.
  Json reported_pose(const Pose& p) const {
    const PoseVector v = axes_of(p).vector();
    Json out = Json::array();
    for (int a = 0; a < 6; ++a) out.push_back(reported(a, v[a]));
    return out;
  }
  Json reported_legs(const LegVector& v) const {
    Json out = Json::array();
    for (int i = 0; i < 6; ++i) out.push_back(on_grid(v[i], config.legs.encoder_counts_per_mm));
    return out;
  }

  // An axis's quality bands (internal units): WARNING in the last 5 % of the range, as
  // an operator wants before a limit; ALARM only beyond the static threshold past the
  // limit, since a pose at its limit ends anywhere within that threshold of it.
  struct AxisBands {
    double min_warning, max_warning, min_alarm, max_alarm;
  };
  AxisBands bands(int a) const {
    const auto& r = config.workspace.axes[a];
    const double span = r.max - r.min;
    const double tolerance = supervisor.static_thresholds().pose[a];
    return {r.min + 0.05 * span, r.max - 0.05 * span, r.min - tolerance, r.max + tolerance};
  }
};

HexapodDevice::HexapodDevice(config::HexapodConfig config, std::unique_ptr<Drive> drive, HexapodDeviceOptions options)
    : impl_(std::make_unique<Impl>(std::move(config), std::move(drive), options)), options_(std::move(options)) {
  declare_schema();
}

HexapodDevice::~HexapodDevice() { shutdown(); }

Status HexapodDevice::start() {
  Impl& d = *impl_;
  {
    std::lock_guard lock(d.mutex);
    d.restore_properties();
    DriveResult r = d.drive->configure(d.config);
    if (r.ok()) r = d.drive->activate();
    if (!r.ok()) {
      // Not a link fault that clears itself: the drive was never configured.
      d.raise_fault(std::string("drive ") + d.drive->describe() + ": " + r.message +
                        ". Fix the connection or configuration, then send Init",
                    /*link=*/false);
    } else {
      d.set_state(d.idle_state(), d.homed() ? "ready" : "ready, not homed: send Home before moving");
    }
  }
  // One estimate before anyone can ask: the device is usable as soon as start() returns.
  d.cycle();
  d.running = true;
  d.worker = std::thread([&d] { d.run_worker(); });
  std::lock_guard lock(d.mutex);
  if (d.state == DevState::FAULT) return Error{reason::kDriveError, d.status_text};
  return ok_status();
}

void HexapodDevice::shutdown() {
  Impl& d = *impl_;
  if (!d.running.exchange(false)) return;
  {
    std::lock_guard lock(d.mutex);
    if (d.state == DevState::MOVING) {
      d.drive->stop();
      d.supervisor.abandon();
      d.set_state(DevState::ON, "stopped: the daemon is shutting down");
    }
    d.persist();
  }
  d.wake.notify_all();
  if (d.worker.joinable()) d.worker.join();
}

DevState HexapodDevice::state() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->state;
}

std::string HexapodDevice::status() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->status_text;
}

Estimate HexapodDevice::estimate() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->estimate;
}

void HexapodDevice::set_update_listener(std::function<void()> listener) {
  std::lock_guard lock(impl_->listener_mutex);
  impl_->listener = std::move(listener);
}

bool HexapodDevice::add_update_observer(std::function<void()> observer) {
  std::lock_guard lock(impl_->listener_mutex);
  impl_->observers.push_back(std::move(observer));
  return true;
}

// The schema: every attribute and command of the device, declared once with how it is
// read, written or run (docs/architecture.md says how to add one).
void HexapodDevice::declare_schema() {
  Impl& d = *impl_;
  DeviceSchema& schema = d.schema;
  auto info = [](std::string name, std::string type, std::string unit, std::string description) {
    AttributeInfo i;
    i.name = std::move(name);
    i.type = std::move(type);
    i.unit = std::move(unit);
    i.format = "%.6f";
    i.description = std::move(description);
    return i;
  };
  // Commands of the device, run with its lock held; a write that moves goes through one.
  auto run = [&d](const std::string& name, const Json& argument) -> Result<Json> {
    const std::uint64_t fence = t_write_fence.value_or(d.stops_sent.load());
    std::unique_lock lock(d.mutex);
    return d.run_command(*d.schema.command(name), argument, lock, fence);
  };
  auto ok_if = [](const Result<Json>& r) -> Status {
    if (!r) return r.error();
    return ok_status();
  };

  static const char* kDescriptions[6] = {"lateral position",  "longitudinal position (beam direction)",
                                         "vertical position", "roll about y",
                                         "pitch about x",     "yaw about z"};
  for (int a = 0; a < 6; ++a) {
    AttributeInfo axis = info(std::string(kin::kAxisNames[a]), "double", kin::is_angular(a) ? "deg" : "mm",
                              std::string(kDescriptions[a]) + " (estimate from the leg encoders); write to move");
    axis.format = kin::is_angular(a) ? "%.7f" : "%.6f";
    axis.min_value = to_protocol(a, d.config.workspace.axes[a].min);
    axis.max_value = to_protocol(a, d.config.workspace.axes[a].max);
    const auto b = d.bands(a);
    axis.min_warning = to_protocol(a, b.min_warning);
    axis.max_warning = to_protocol(a, b.max_warning);
    axis.min_alarm = to_protocol(a, b.min_alarm);
    axis.max_alarm = to_protocol(a, b.max_alarm);
    axis.abs_change = to_protocol(a, d.config.axes[a].resolution);
    schema.add_attribute(
        axis,
        [&d, a] {
          AttributeReading out = d.reading();
          const bool valid = d.estimate_valid();
          out.value = valid ? Json(d.reported(a, d.axes_of(d.estimate.pose).vector()[a])) : Json(nullptr);
          out.w_value = d.reported(a, d.axes_of(d.set_pose).vector()[a]);
          out.quality = d.axis_quality(a);
          return out;
        },
        [run, ok_if, a](const Json& value) {
          return ok_if(run("MoveTo", Json{{std::string(kin::kAxisNames[a]), value}}));
        });
  }
  schema.add_attribute(
      info("position", "double[6]", "mm,deg", "x, y, z (mm), theta, phi, psi (deg); write to move all six"),
      [&d] {
        AttributeReading out = d.reading();
        out.value = d.estimate_valid() ? d.reported_pose(d.estimate.pose) : Json(nullptr);
        out.w_value = d.reported_pose(d.set_pose);
        out.quality = d.position_quality();
        return out;
      },
      [run, ok_if](const Json& value) -> Status {
        if (!value.is_array())
          return Error{reason::kInvalidValue, "position takes 6 numbers (x, y, z mm, theta, phi, psi deg)"};
        return ok_if(run("MoveTo", value));
      });
  // Leg readings are relative to wherever the encoders were at power-up until homed.
  schema.add_attribute(info("leg_lengths", "double[6]", "mm", "absolute leg lengths from the encoders"), [&d] {
    return d.legs_reading(d.reported_legs(d.estimate.legs.encoder + d.config.geometry.length_at_zero));
  });
  schema.add_attribute(info("leg_deltas", "double[6]", "mm", "leg length minus the length at zero, from the encoders"),
                       [&d] { return d.legs_reading(d.reported_legs(d.estimate.legs.encoder)); });
  schema.add_attribute(info("leg_errors", "double[6]", "um", "encoder minus reference leg position"), [&d] {
    // In um on a 1 nm grid: far below an encoder count (50 nm), no float noise.
    LegVector errors = d.supervisor.leg_errors(d.estimate, d.set_pose, d.pivot()) * 1e3;
    for (int i = 0; i < 6; ++i) errors[i] = on_grid(errors[i], 1e3);
    return d.legs_reading(legs_json(errors));
  });
  schema.add_attribute(
      info("pivot", "double[3]", "mm",
           "rotation centre in the platform frame: the object frame's origin (writing it sets user and object "
           "frames to it, unrotated)"),
      [&d] {
        AttributeReading out = d.reading();
        const kin::Vec3 c = d.pivot();
        out.value = Json{c.x(), c.y(), c.z()};
        out.w_value = out.value;
        return out;
      },
      [run, ok_if](const Json& value) { return ok_if(run("SetPivot", value)); });
  // The frames (frames.hpp, docs/frames.md): written at rest, the platform stays where
  // it is and the axes report it in the new frames.
  for (const bool user : {true, false}) {
    const std::string name = user ? "user_frame" : "object_frame";
    AttributeInfo frame = info(name, "double[6]", "mm,deg",
                               user ? "the user frame U as a pose in the machine frame: the axes are the object in U"
                                    : "the object frame O as a pose in the platform frame: rotations are about its "
                                      "origin");
    schema
        .add_attribute(
            frame,
            [&d, user] {
              AttributeReading out = d.reading();
              out.value = frame_json(user ? d.frames.user : d.frames.object);
              out.w_value = out.value;
              return out;
            },
            [&d, user, name](const Json& value) -> Status {
              auto pose = frame_from(name, value);
              if (!pose) return pose.error();
              std::lock_guard lock(d.mutex);
              kin::Frames next = d.frames;
              (user ? next.user : next.object) = pose.value();
              return d.change_frames(next, name);
            })
        .persist(name, [&d, user, name](const Json& saved) -> Status {
          auto pose = frame_from(name, saved);
          if (!pose) return pose.error();
          (user ? d.frames.user : d.frames.object) = pose.value();
          d.pending_pivot = d.pivot();
          return ok_status();
        });
  }
  schema.add_attribute(
      info("machine_position", "double[6]", "mm,deg",
           "the platform in the machine frame (T_MP as x, y, z mm, theta, phi, psi deg), whatever the frames"),
      [&d] {
        AttributeReading out = d.reading();
        if (d.estimate_valid()) {
          const PoseVector mp = kin::platform_in_machine(d.estimate.pose, d.pivot()).to_pose().vector();
          out.value = Json::array();
          for (int a = 0; a < 6; ++a) out.value.push_back(d.reported(a, mp[a]));
        }
        out.quality = d.quality_of_estimate();
        return out;
      });
  schema
      .add_attribute(
          info("user_limits", "json", "",
               "limits of your own on the axes, in the user frame, on top of the machine's: {axis: [min, max]} "
               "(mm, deg); {} for none"),
          [&d] {
            AttributeReading out = d.reading();
            out.value = d.user_limits.json();
            out.w_value = d.user_limits.json();
            return out;
          },
          [&d](const Json& value) -> Status {
            auto limits = UserLimits::from_json(value);
            if (!limits) return limits.error();
            std::lock_guard lock(d.mutex);
            // Refused when it leaves the platform outside them (farther than it was):
            // every move of another axis would then be refused because of this one.
            if (d.place_known()) {
              const AxisValues here = d.user_axes(d.set_pose, d.frames);
              const auto beyond = limits.value().reasons(here, d.user_limits.excess(here), d.config.workspace);
              if (!beyond.empty())
                return Error{reason::kOutOfRange, "user_limits refused: the platform is outside them: " +
                                                      join_reasons(beyond) + ". Move inside first"};
            }
            const UserLimits before = d.user_limits;
            d.user_limits = limits.value();
            if (const Status saved = d.persist(); !saved) {
              d.user_limits = before;
              return Error{saved.error().reason, "user_limits not changed: " + saved.error().desc};
            }
            spdlog::info("{}: user_limits {} (were {})", d.options.name, value.dump(), before.json().dump());
            return ok_status();
          })
      .persist("user_limits", [&d](const Json& saved) -> Status {
        // Taken even when the platform is outside them: moves may bring it back in.
        auto limits = UserLimits::from_json(saved);
        if (!limits) return limits.error();
        d.user_limits = limits.value();
        return ok_status();
      });
  schema
      .add_attribute(info("positions", "json", "",
                          "stored positions: name -> {pose (user frame), user_frame, object_frame, time}; "
                          "SavePosition, GotoPosition, DeletePosition"),
                     [&d] {
                       AttributeReading out = d.reading();
                       out.value = d.positions;
                       return out;
                     })
      .persist("positions", [&d](const Json& saved) -> Status {
        if (!saved.is_object()) return Error{reason::kInvalidValue, "positions is an object, got " + saved.dump()};
        for (const auto& [name, stored] : saved.items()) {
          if (const Status good = check_position_name(name); !good) return good;
          if (!stored.is_object() || !stored.contains("pose") || !frame_from("pose", stored["pose"]) ||
              !frame_from("user_frame", stored.value("user_frame", Json())) ||
              !frame_from("object_frame", stored.value("object_frame", Json())))
            return Error{reason::kInvalidValue, "position '" + name + "' is not {pose, user_frame, object_frame}"};
        }
        d.positions = saved;
        return ok_status();
      });
  for (const bool is_speed : {true, false}) {
    const std::string attribute = is_speed ? "velocity" : "acceleration";
    // A limit within what the legs and the controller's granularity allow.
    auto checked = [&d, is_speed, attribute](const Json& value) -> Result<double> {
      const auto n = finite_number(value);
      if (!n) return not_finite(attribute, value);
      const double max = is_speed ? d.config.legs.max_speed : d.config.legs.max_acceleration;
      const double min = is_speed ? d.min_speed() : d.min_acceleration();
      const char* unit = is_speed ? "mm/s" : "mm/s^2";
      if (*n < min)
        return Error{reason::kOutOfRange,
                     fmt::format("{} = {:g} {} is below the minimum {:g} {} ({:g} motor steps/s{}, well above the "
                                 "controller's granularity)",
                                 attribute, *n, unit, min, unit, is_speed ? kMinSpeedSteps : kMinAccelerationSteps,
                                 is_speed ? "" : "^2")};
      if (*n > max)
        return Error{reason::kOutOfRange, fmt::format("{} = {} {} is above the leg limit {} {}", attribute, *n, unit, max, unit)};
      return *n;
    };
    AttributeInfo limit = is_speed ? info("velocity", "double", "mm/s", "leg speed limit for moves")
                                   : info("acceleration", "double", "mm/s^2", "leg acceleration limit for moves");
    limit.min_value = is_speed ? d.min_speed() : d.min_acceleration();
    limit.max_value = is_speed ? d.config.legs.max_speed : d.config.legs.max_acceleration;
    schema.add_attribute(
        limit,
        [&d, is_speed] {
          AttributeReading out = d.reading();
          out.value = is_speed ? d.speed : d.acceleration;
          out.w_value = out.value;
          return out;
        },
        [&d, is_speed, attribute, checked](const Json& value) -> Status {
          std::lock_guard lock(d.mutex);
          const auto n = checked(value);
          if (!n) return n.error();
          if (d.state == DevState::MOVING)
            return Error{reason::kNotAllowed, attribute + " cannot change during a move: Stop or wait for it"};
          (is_speed ? d.speed : d.acceleration) = n.value();
          if (const Status saved = d.persist(); !saved)
            return Error{saved.error().reason, attribute + " is in force but not saved: " + saved.error().desc};
          return ok_status();
        })
        .persist(is_speed ? "velocity_mm_s" : "acceleration_mm_s2", [&d, is_speed, checked](const Json& saved) -> Status {
          const auto n = checked(saved);
          if (!n) return n.error();
          (is_speed ? d.speed : d.acceleration) = n.value();
          return ok_status();
        });
  }
  schema
      .add_attribute(info("thresholds", "json", "",
                          "the supervisor's static (end of move) and dynamic (during a move) thresholds"),
                     [&d] {
                       AttributeReading out = d.reading();
                       out.value = d.supervisor.thresholds_json();
                       return out;
                     })
      .persist("thresholds", [&d](const Json& saved) -> Status {
        try {
          d.supervisor.restore_thresholds(saved);
        } catch (const std::exception& e) {
          return Error{reason::kInvalidValue, e.what()};
        }
        return ok_status();
      });
  schema.add_attribute(info("homed", "bool", "", "leg positions are known (homed in this power cycle)"), [&d] {
    AttributeReading out = d.reading();
    out.value = d.homed();
    if (d.readings_stale) out.quality = Quality::INVALID;  // the controller's flag cannot be read now
    return out;
  });
  schema.add_attribute(info("State", "state", "", "device state"), [&d] {
    AttributeReading out = d.reading();
    out.value = to_string(d.state);
    return out;
  });
  schema.add_attribute(info("Status", "string", "", "device status text"), [&d] {
    AttributeReading out = d.reading();
    out.value = d.status_text;
    return out;
  });
  schema.add_attribute(
      info("limit_switches", "string[6]", "", "per leg: 'none', or 'reverse' or 'forward' when that switch is active"),
      [&d] {
        AttributeReading out = d.reading();
        Json s = Json::array();
        for (int i = 0; i < 6; ++i)
          s.push_back(d.estimate.legs.reverse_limit[i]   ? "reverse"
                      : d.estimate.legs.forward_limit[i] ? "forward"
                                                         : "none");
        out.value = s;
        if (d.readings_stale) out.quality = Quality::INVALID;
        return out;
      });
  schema.add_attribute(info("estimate_rate", "double", "Hz", "achieved rate of the forward-kinematics worker"), [&d] {
    AttributeReading out = d.reading();
    out.value = d.stats.rate_hz;
    return out;
  });
  schema.add_attribute(
      info("fk_solve_time", "double", "us", "last forward-kinematics solve time (mean and max in diagnostics)"), [&d] {
        AttributeReading out = d.reading();
        out.value = d.stats.last_solve_seconds * 1e6;
        return out;
      });
  schema.add_attribute(info("diagnostics", "json", "", "estimator, supervisor and drive statistics"), [&d] {
    AttributeReading out = d.reading();
    out.value = Json{{"estimator",
                      {{"solves", d.stats.solves},
                       {"failures", d.stats.failures},
                       {"rate_hz", d.stats.rate_hz},
                       {"last_solve_us", d.stats.last_solve_seconds * 1e6},
                       {"mean_solve_us", d.stats.mean_solve_seconds * 1e6},
                       {"max_solve_us", d.stats.max_solve_seconds * 1e6},
                       {"last_status", kin::to_string(d.estimate.status)},
                       {"last_iterations", d.estimate.iterations},
                       {"last_residual_mm", d.estimate.residual}}},
                     {"supervisor", d.supervisor.diagnostics()},
                     {"drive", d.drive->describe()}};
    return out;
  });
  schema.add_attribute(info("move", "json", "", "the active or last move: plan, phase, corrections"), [&d] {
    AttributeReading out = d.reading();
    out.value = d.supervisor.move_json();
    return out;
  });
  // What a client needs to draw the hexapod to scale (the web panel's 3D view): fixed.
  schema.add_attribute(
      info("geometry", "json", "",
           "the hexapod as configured, to draw it: base_joints_mm (base frame), plate_joints_mm (platform frame), "
           "home_height_mm, and per leg length_at_zero_mm, stroke_min_mm, stroke_max_mm and the limit switches' deltas"),
      [&d] {
        const kin::Geometry& g = d.config.geometry;
        auto points = [](const auto& joints) {
          Json out = Json::array();
          for (const auto& p : joints) out.push_back(Json{p.x(), p.y(), p.z()});
          return out;
        };
        AttributeReading out = d.reading();
        out.value = Json{{"base_joints_mm", points(g.base_joints)},
                         {"plate_joints_mm", points(g.plate_joints)},
                         {"home_height_mm", g.home_height},
                         {"length_at_zero_mm", legs_json(g.length_at_zero)},
                         {"stroke_min_mm", legs_json(g.stroke_min)},
                         {"stroke_max_mm", legs_json(g.stroke_max)},
                         {"reverse_limit_switch_mm", legs_json(d.config.legs.reverse_limit_switch)},
                         {"forward_limit_switch_mm", legs_json(d.config.legs.forward_limit_switch)}};
        return out;
      });
  schema.add_attribute(info("faults", "json", "", "the last faults, oldest first: [{time, cause, kind: link|hexapod}]"),
                       [&d] {
                         AttributeReading out = d.reading();
                         out.value = d.faults_json();
                         return out;
                       });

  // Commands: name, argument, result, description, moves (operator-only), stops (always passes).
  auto move = [&d](bool relative) {
    return [&d, relative](const Json& argument) -> Result<Json> {
      if (auto refusal = d.motion_refusal()) return *refusal;
      auto target = d.target_from(argument, d.set_pose, relative);
      if (!target) return target.error();
      return d.move_to(target.value());
    };
  };
  auto halt = [&d](bool abort) {
    return [&d, abort](const Json&) -> Result<Json> { return d.stop_now(abort); };  // without the mutex
  };
  auto recover = [&d](bool init) {
    return [&d, init](const Json&) -> Result<Json> {
      const std::string command = init ? "Init" : "Reset";
      if (d.state == DevState::MOVING) return Error{reason::kNotAllowed, "a move is in progress: Stop it first"};
      d.supervisor.abandon();
      ++d.recoveries;
      DriveResult r = drive_ok();
      if (init) {
        d.set_state(DevState::INIT, "initialising the drive");
        r = d.drive->configure(d.config);
        if (r.ok()) r = d.drive->activate();
      }
      d.leave_fault();
      if (!r.ok()) {
        d.raise_fault("Init failed: " + r.message, /*link=*/false);
        return Error{reason::kDriveError, d.status_text};
      }
      if (auto still = d.supervisor.standing_fault(d.estimate)) {
        d.raise_fault(*still, /*link=*/false);
        return Error{reason::kNotAllowed, "the cause is still there: " + *still};
      }
      d.reconcile_pending = command;
      d.set_state(d.idle_state(), d.homed() ? "ready" : "ready, not homed: send Home before moving");
      return Json(d.status_text);
    };
  };
  schema.add_command({.name = "Init", .in_type = "void", .out_type = "string",
                      .description = "re-initialise: reconnect and configure the drive, clear a fault whose cause is gone",
                      .moves = true, .verb = "init"},
                     recover(true));
  schema.add_command({.name = "On", .in_type = "void", .out_type = "string", .description = "motors on", .moves = true,
                      .verb = "on"}, [&d](const Json&) -> Result<Json> {
    if (d.state == DevState::MOVING) return Error{reason::kNotAllowed, "already on and moving"};
    if (d.state == DevState::FAULT)
      return Error{reason::kNotAllowed, "device is in FAULT: " + d.status_text + ". Send Init"};
    const DriveResult r = d.drive->activate();
    if (!r.ok()) return Error{reason::kDriveError, "motors on failed: " + r.message};
    d.set_state(d.idle_state(), d.homed() ? "ready" : "ready, not homed: send Home before moving");
    return Json("on");
  });
  schema.add_command({.name = "Off", .in_type = "void", .out_type = "string",
                      .description = "motors off (the platform holds by its gearboxes)", .moves = true, .verb = "off"},
                     [&d](const Json&) -> Result<Json> {
                       if (d.state == DevState::MOVING)
                         return Error{reason::kNotAllowed, "a move is in progress: Stop it first"};
                       const DriveResult r = d.drive->deactivate();
                       if (!r.ok()) return Error{reason::kDriveError, "motors off failed: " + r.message};
                       d.set_state(DevState::OFF, "motors off: send On to move again");
                       return Json("off");
                     });
  schema.add_command({.name = "MoveTo", .in_type = "{axis: value} or double[6] (mm, deg)", .out_type = "plan",
                      .description = "absolute straight-line move of any subset of axes", .moves = true,
                      .arg = ArgType::AxisValues, .result = ResultType::Object, .verb = "move"},
                     move(false));
  schema.add_command(
      {.name = "MoveRelative", .in_type = "{axis: delta} or double[6] (mm, deg)", .out_type = "plan",
       .description = "relative move from the set position", .moves = true, .arg = ArgType::AxisValues,
       .result = ResultType::Object, .verb = "mvr"},
      move(true));
  schema.add_command({.name = "CheckMove", .in_type = "{axis: value} or double[6] (mm, deg)",
                      .out_type = "{reachable, reasons}", .description = "whether a pose is reachable; moves nothing",
                      .arg = ArgType::AxisValues, .result = ResultType::Reasons, .verb = "check"},
                     [&d](const Json& argument) -> Result<Json> { return d.check_move(argument); });
  schema.add_command({.name = "Stop", .in_type = "void", .out_type = "string",
                      .description = "orderly stop of all legs together", .stops = true, .verb = "stop"},
                     halt(false));
  schema.add_command({.name = "Abort", .in_type = "void", .out_type = "string",
                      .description = "immediate stop of all legs", .stops = true, .verb = "abort"},
                     halt(true));
  schema.add_command({.name = "Home", .in_type = "void", .out_type = "string",
                      .description = "find the reference of every leg and go to the home pose", .moves = true,
                      .verb = "home"},
                     [&d](const Json&) -> Result<Json> {
                       if (auto refusal = d.motion_refusal(/*allow_unhomed=*/true)) {
                         if (refusal->reason != reason::kNotAllowed || d.state != DevState::ALARM) return *refusal;
                       }
                       auto started = d.supervisor.start_homing(d.estimate, d.pivot(), d.speed, d.acceleration);
                       if (!started) return started.error();
                       d.set_pose = kin::Pose{};  // homing ends at the home pose
                       d.set_pose_known = true;
                       d.set_state(DevState::MOVING, started.value());
                       return Json(started.value());
                     });
  schema.add_command({.name = "SetPivot", .in_type = "double[3] (mm)", .out_type = "string",
                      .description = "rotation centre in the platform frame", .moves = true,
                      .arg = ArgType::Doubles, .arg_count = 3},
                     [&d](const Json& argument) -> Result<Json> {
                       if (d.state == DevState::MOVING)
                         return Error{reason::kNotAllowed, "the pivot cannot change during a move"};
                       auto p = pivot_from(argument);
                       if (!p) return p.error();
                       if (const Status changed = d.change_frames(pivot_frames(p.value()), "the pivot"); !changed)
                         return changed.error();
                       return Json("pivot set");
                     });
  schema.add_command({.name = "Reset", .in_type = "void", .out_type = "string",
                      .description = "clear a FAULT or ALARM whose cause is gone", .moves = true, .verb = "reset"},
                     recover(false));
  schema.add_command(
      {.name = "AdoptPosition", .in_type = "void", .out_type = "{set_position, previous}",
       .description = "make the measured pose the set point (at rest)", .moves = true,
       .result = ResultType::Object},
      [&d](const Json&) -> Result<Json> {
        if (d.state == DevState::MOVING) return Error{reason::kNotAllowed, "a move is in progress: Stop it first"};
        if (!d.have_estimate || !d.estimate.valid() || d.readings_stale)
          return Error{reason::kNotAllowed, "the pose estimate is INVALID: there is no measured pose to adopt"};
        const Pose before = d.set_pose;
        d.set_pose = d.estimate.pose;
        d.set_pose_known = true;
        spdlog::info("{}: set point {} replaced by the measured pose {} (AdoptPosition)", d.options.name,
                     pose_json(before).dump(), pose_json(d.set_pose).dump());
        return Json{{"set_position", d.reported_pose(d.set_pose)}, {"previous", d.reported_pose(before)}};
      });
  // Stored positions (Symetrie's and PI's named poses), kept with the frames they were
  // saved in: a position saved in other frames goes to the same place of the platform.
  schema.add_command(
      {.name = "SavePosition", .in_type = "name, or {name, pose: {axis: value}} (mm, deg)", .out_type = "string",
       .description = "store a named position: the set point, or the pose given (user frame, the axes left out "
                      "from the set point)",
       .moves = true, .arg = ArgType::NameAndAxisValues, .verb = "save"},
      [&d](const Json& argument) -> Result<Json> {
        auto request = save_position_request(argument);
        if (!request) return request.error();
        const std::string& name = request.value().name;
        auto not_stored = [&name](const Error& why) {
          return Error{why.reason, "position '" + name + "' not stored: " + why.desc};
        };
        // What is stored is a place of the platform: it must be known, and a pose of
        // one's own must be one a move could go to from here.
        if (auto refusal = d.place_refusal()) return not_stored(*refusal);
        Pose platform = d.set_pose;
        if (!request.value().pose.is_null()) {
          auto given = d.target_from(request.value().pose, d.set_pose, false);
          if (!given) return not_stored(given.error());
          kin::PoseCheck check = kin::check_pose(d.config.geometry, d.config.workspace, given.value(), d.pivot());
          d.say_whose_ranges(check);
          for (auto& r : d.user_limit_reasons_from_set_point(given.value())) {
            check.reasons.push_back(std::move(r));
            check.reachable = false;
          }
          if (!check.reachable) return not_stored(d.out_of_range(check));
          platform = given.value();
        }
        if (!d.positions.contains(name) && d.positions.size() >= 256)
          return Error{reason::kNotAllowed, "256 positions are stored already: DeletePosition one first"};
        const Json before = d.positions;
        d.positions[name] = {{"pose", d.reported_pose(platform)},
                             {"user_frame", frame_json(d.frames.user)},
                             {"object_frame", frame_json(d.frames.object)},
                             {"time", wall_now()}};
        if (const Status saved = d.persist(); !saved) {
          d.positions = before;
          return Error{saved.error().reason, "position '" + name + "' not stored: " + saved.error().desc};
        }
        return Json("stored " + name + " " + d.positions[name]["pose"].dump());
      });
  schema.add_command(
      {.name = "GotoPosition", .in_type = "name", .out_type = "plan",
       .description = "MoveTo a stored position (converted through the machine frame if the frames changed)",
       .moves = true, .arg = ArgType::Object, .result = ResultType::Object, .verb = "goto"},
      [&d](const Json& argument) -> Result<Json> {
        if (!argument.is_string()) return Error{reason::kInvalidValue, "GotoPosition takes a name, got " + argument.dump()};
        const std::string name = argument.get<std::string>();
        if (!d.positions.contains(name)) {
          std::string names;
          for (const auto& [known, stored] : d.positions.items()) names += (names.empty() ? "" : ", ") + known;
          return Error{reason::kInvalidValue,
                       "no position '" + name + "' (stored: " + (names.empty() ? "none" : names) + ")"};
        }
        if (auto refusal = d.motion_refusal()) return *refusal;
        const Json& stored = d.positions[name];
        const kin::Frames saved_in{frame_from("user_frame", stored["user_frame"]).value(),
                                   frame_from("object_frame", stored["object_frame"]).value()};
        const Pose axes = frame_from("pose", stored["pose"]).value();
        const Pose there = d.about_our_pivot(kin::platform_from_axes(saved_in, axes), saved_in.pivot());
        auto reply = d.move_to(there);
        if (reply && saved_in != d.frames) {
          reply.value()["converted"] = "saved in other frames: the same place of the platform, now " +
                                       d.reported_pose(there).dump() + " in the present frames";
          spdlog::info("{}: position '{}' was saved in other frames: going to the same place of the platform",
                       d.options.name, name);
        }
        return reply;
      });
  schema.add_command({.name = "DeletePosition", .in_type = "name", .out_type = "string",
                      .description = "forget a stored position", .moves = true, .arg = ArgType::Object,
                      .verb = "forget"},
                     [&d](const Json& argument) -> Result<Json> {
                       if (!argument.is_string() || !d.positions.contains(argument.get<std::string>()))
                         return Error{reason::kInvalidValue, "no stored position " + argument.dump()};
                       const Json before = d.positions;
                       d.positions.erase(argument.get<std::string>());
                       if (const Status saved = d.persist(); !saved) {
                         d.positions = before;
                         return Error{saved.error().reason, "not forgotten: " + saved.error().desc};
                       }
                       return Json("forgot " + argument.get<std::string>());
                     });
  schema.add_command(
      {.name = "Reach", .in_type = "void, or {direction: double[6]} (mm, deg)", .out_type = "{axis: [min, max]}",
       .description = "from the set point: each axis' reachable interval with the others fixed, or the longest "
                      "reachable step along a direction",
       .arg = ArgType::Object, .result = ResultType::Object, .verb = "reach"},
      [&d](const Json& argument) -> Result<Json> {
        if (auto refusal = d.place_refusal()) return *refusal;
        const PoseVector from = d.axes_of(d.set_pose).vector();
        const AxisValues allowed = d.set_point_excess();
        if (!d.reachable_axes(from, allowed))
          return Error{reason::kNotAllowed, "the set point itself is out of range: nothing is reachable from it"};
        if (argument.is_null()) return d.reach_json();
        if (!argument.is_object() || !argument.contains("direction") || !argument["direction"].is_array() ||
            argument["direction"].size() != 6)
          return Error{reason::kInvalidValue, "Reach takes nothing, or {\"direction\": [6 numbers]} (mm, deg)"};
        PoseVector direction;
        for (int a = 0; a < 6; ++a) {
          auto n = finite_number(argument["direction"][a]);
          if (!n) return not_finite(fmt::format("direction[{}]", a), argument["direction"][a]);
          direction[a] = from_protocol(a, *n);
        }
        const double norm = direction.norm();
        if (norm == 0) return Error{reason::kInvalidValue, "the direction is all zeros"};
        double span = 0;
        for (int a = 0; a < 6; ++a) span += d.config.workspace.axes[a].max - d.config.workspace.axes[a].min;
        // t scales the direction as given; the resolution is a thousandth of the finest axis step.
        const double step = d.reach_along(from, direction, 2 * span / norm + 1e-3, 1e-9 / norm, allowed);
        Json end = Json::object();
        const PoseVector to = from + step * direction;
        for (int a = 0; a < 6; ++a) end[std::string(kin::kAxisNames[a])] = to_protocol(a, to[a]);
        return Json{{"step", step}, {"end", end}};
      });
  // For the engineer who replaces a strut (ESRF's MoveActuators): the legs to lengths
  // of one's own, reached as a move to the pose they make, with every check of a move.
  schema.add_command(
      {.name = "MoveLegs", .in_type = "double[6]: leg deltas (mm, as leg_deltas reads them)", .out_type = "plan",
       .description = "maintenance: move the legs to these deltas (a straight-line move to the pose they make)",
       .moves = true, .arg = ArgType::Doubles, .arg_count = 6, .result = ResultType::Object},
      [&d](const Json& argument) -> Result<Json> {
        if (auto refusal = d.motion_refusal()) return *refusal;
        if (!argument.is_array() || argument.size() != 6)
          return Error{reason::kInvalidValue,
                       "MoveLegs takes six leg deltas (mm, as leg_deltas reads them), got " + argument.dump()};
        kin::LegVector legs;
        std::string beyond;
        const kin::Geometry& g = d.config.geometry;
        for (int i = 0; i < 6; ++i) {
          auto n = finite_number(argument[i]);
          if (!n) return not_finite(fmt::format("leg {}", i + 1), argument[i]);
          legs[i] = *n;
          if (*n > g.stroke_max[i] || *n < g.stroke_min[i])
            beyond += fmt::format("{}leg {} delta {} mm is outside its stroke [{}, {}] mm", beyond.empty() ? "" : "; ",
                                  i + 1, *n, g.stroke_min[i], g.stroke_max[i]);
        }
        if (!beyond.empty()) return Error{reason::kOutOfRange, beyond};
        const kin::ForwardResult pose = kin::forward_from_deltas(d.config.geometry, legs, d.set_pose, d.pivot());
        if (!pose.ok())
          return Error{reason::kOutOfRange, fmt::format("no pose of the platform has these leg deltas {} mm "
                                                        "(forward kinematics: {})",
                                                        argument.dump(), kin::to_string(pose.status))};
        return d.move_to(pose.pose);
      });
  // The data recorder (PI's DRC/DRR?) and fly scans (docs/fly-scans.md).
  schema.add_attribute(info("recorder", "json", "",
                            "the data recorder: on, rows, capacity, seconds, oldest and newest row time (s, drive clock)"),
                       [&d] {
                         AttributeReading out = d.reading();
                         out.value = d.recorder_json();
                         return out;
                       });
  schema.add_attribute(info("fly_scan", "json", "",
                            "the running or last fly scan: state, run-up, and per trigger its time (s from the first "
                            "trigger) and the axes then"),
                       [&d] {
                         AttributeReading out = d.reading();
                         out.value = d.fly_result;
                         return out;
                       });
  schema.add_command(
      {.name = "Record", .in_type = "{on: bool, clear: bool}", .out_type = "recorder",
       .description = "start (on: true) or stop (on: false) recording every estimate; clear: true empties the ring",
       .moves = true,  // it changes what the lock holder records: operator-only, held back by the lock
       .arg = ArgType::Object, .result = ResultType::Object, .verb = "record"},
      [&d](const Json& argument) -> Result<Json> {
        if (!argument.is_object() || argument.empty())
          return Error{reason::kInvalidValue, "Record takes {\"on\": true|false} and/or {\"clear\": true}, got " +
                                                  argument.dump()};
        for (const auto& [key, value] : argument.items()) {
          if ((key != "on" && key != "clear") || !value.is_boolean())
            return Error{reason::kInvalidValue,
                         "Record takes {\"on\": true|false, \"clear\": true|false}: '" + key + "': " + value.dump()};
        }
        if (argument.value("clear", false)) d.recorder.clear();
        if (argument.contains("on")) d.recording = argument["on"].get<bool>();
        return d.recorder_json();
      });
  schema.add_command(
      {.name = "RecordedData", .in_type = "{from: s, to: s, every: n} (drive clock; all optional)",
       .out_type = "{columns, units, rows, next}",
       .description = "the recorder's rows from..to (s, drive clock), every n-th; at most 20000 rows per call, "
                      "next says where to go on",
       .arg = ArgType::Object, .result = ResultType::Object},
      [&d](const Json& argument) -> Result<Json> {
        const Json arg = argument.is_null() ? Json::object() : argument;
        if (!arg.is_object())
          return Error{reason::kInvalidValue, "RecordedData takes {\"from\": s, \"to\": s, \"every\": n}, got " +
                                                  arg.dump()};
        double from = -std::numeric_limits<double>::infinity(), to = std::numeric_limits<double>::infinity();
        std::size_t every = 1;
        for (const auto& [key, value] : arg.items()) {
          if (key == "from" || key == "to") {
            const auto t = finite_number(value);
            if (!t) return not_finite(key, value);
            (key == "from" ? from : to) = *t;
          } else if (key == "every") {
            if (!value.is_number_integer() || value.get<long long>() < 1 || value.get<long long>() > 1000000)
              return Error{reason::kInvalidValue, "every must be a whole number from 1 to 1000000, got " + value.dump()};
            every = std::size_t(value.get<long long>());
          } else {
            return Error{reason::kInvalidValue, "'" + key + "' is not a RecordedData field (from, to, every)"};
          }
        }
        if (from > to)
          return Error{reason::kInvalidValue, fmt::format("from {} s is after to {} s", from, to)};
        constexpr std::size_t kMaxRows = 20000;
        std::vector<RecorderRow> rows = d.recorder.rows(from, to, every);
        Json next = nullptr;
        if (rows.size() > kMaxRows) {
          next = rows[kMaxRows].time;
          rows.resize(kMaxRows);
        }
        Json out_rows = Json::array();
        for (const auto& r : rows) out_rows.push_back(d.recorder_row_json(r));
        Json units = Json::array({"s", "s"});
        for (int k = 0; k < 2; ++k)
          for (int a = 0; a < 6; ++a) units.push_back(kin::is_angular(a) ? "deg" : "mm");
        for (int i = 0; i < 12; ++i) units.push_back("mm");
        return Json{{"columns", Impl::recorder_columns()}, {"units", units}, {"rows", out_rows}, {"next", next}};
      });
  schema.add_command(
      {.name = "Trajectory",
       .in_type = "{points: [{axis: value}, ...], speed: mm/s} or {points, times: [s, ...]}; optional "
                  "overshoot_tolerance: mm, deg",
       .out_type = "plan",
       .description = "one continuous motion through every point (no stop between), from rest to rest; the move "
                      "attribute's via_points say how close it passed each",
       .moves = true, .arg = ArgType::Object, .result = ResultType::Object},
      [&d](const Json& argument) -> Result<Json> { return d.start_trajectory(argument); });
  schema.add_command(
      {.name = "FlyScan",
       .in_type = "{axes: {axis: [start, end]}, intervals: N, time: s, output: 1-16, pulse_width: s}",
       .out_type = "{message, run_up, duration_s, ...}",
       .description = "fly scan: intervals+1 triggers one every time s at constant speed on the line from start to "
                      "end, with run-up and run-down; returns at once, progress in Status, result in fly_scan",
       .moves = true, .arg = ArgType::Object, .result = ResultType::Object},
      [&d](const Json& argument) -> Result<Json> { return d.start_fly_scan(argument); });
  schema.add_command({.name = "State", .in_type = "void", .out_type = "string", .description = "the device state"},
                     [&d](const Json&) -> Result<Json> { return Json(to_string(d.state)); });
  schema.add_command({.name = "Status", .in_type = "void", .out_type = "string",
                      .description = "the device status text"},
                     [&d](const Json&) -> Result<Json> { return Json(d.status_text); });

  d.drive->declare_rows(schema, DriveRowContext{.device_name = d.options.name,
                                                .reading = [&d] { return d.reading(); },
                                                .reported = [&d](const Pose& pose) {
                                                  // The plant's pose is about the configured pivot.
                                                  return d.reported_pose(d.about_our_pivot(pose, d.config.pivot));
                                                }});
}

// The axes' ranges and bands are the user frame's (declared in the machine's): they
// follow the frames (user_frame_ranges.hpp).
std::vector<AttributeInfo> HexapodDevice::attribute_infos() const {
  std::vector<AttributeInfo> infos = impl_->schema.attribute_infos();
  kin::Frames frames;
  {
    std::lock_guard lock(impl_->mutex);
    frames = impl_->frames;
  }
  ranges_in_user_frame(infos, frames);
  return infos;
}

std::vector<CommandInfo> HexapodDevice::command_infos() const { return impl_->schema.command_infos(); }

Result<AttributeReading> HexapodDevice::read(const std::string& attribute) {
  Impl& d = *impl_;
  const AttributeSpec* spec = d.schema.attribute(attribute);
  if (!spec)
    return Error{reason::kUnknownAttribute, "no attribute '" + attribute + "' on " + d.options.name +
                                                " (try: list, or x y z theta phi psi position leg_lengths ...)"};
  std::lock_guard lock(d.mutex);
  return spec->read();
}

Status HexapodDevice::write(const std::string& attribute, const Json& value) {
  return write_fenced(attribute, value, impl_->stops_sent.load());
}

Status HexapodDevice::write_fenced(const std::string& attribute, const Json& value, std::uint64_t stops_when_sent) {
  Impl& d = *impl_;
  const AttributeSpec* spec = d.schema.attribute(attribute);
  if (!spec) return Error{reason::kUnknownAttribute, "no attribute '" + attribute + "' on " + d.options.name};
  if (!spec->write) return Error{reason::kReadOnly, "attribute '" + attribute + "' is read-only"};
  t_write_fence = stops_when_sent;
  struct Clear {
    ~Clear() { t_write_fence.reset(); }
  } clear;
  return spec->write(value);
}

Result<Json> HexapodDevice::command(const std::string& command, const Json& argument) {
  return command_fenced(command, argument, impl_->stops_sent.load());
}

Result<Json> HexapodDevice::command_fenced(const std::string& command, const Json& argument,
                                           std::uint64_t stops_when_sent) {
  Impl& d = *impl_;
  const CommandSpec* spec = d.schema.command(command);
  if (!spec)
    return Error{reason::kUnknownCommand,
                 "no command '" + command + "' on " + d.options.name + " (commands: " + d.schema.command_names() + ")"};
  if (spec->info.stops) return spec->run(argument);  // Impl::stop_now: the drive first, then the mutex
  std::unique_lock lock(d.mutex);
  return d.run_command(*spec, argument, lock, stops_when_sent);
}

void HexapodDevice::stop_sent() { ++impl_->stops_sent; }

std::uint64_t HexapodDevice::stops_sent() const { return impl_->stops_sent.load(); }

}  // namespace hexapod::dev
