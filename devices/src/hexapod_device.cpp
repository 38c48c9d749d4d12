#include "hexapod/devices/hexapod_device.hpp"

#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <deque>
#include <fmt/format.h>
#include <optional>

#include "hexapod/devices/device_schema.hpp"
#include "hexapod/devices/move_supervisor.hpp"
#include "hexapod/kinematics/inverse.hpp"
#include "hexapod/kinematics/workspace.hpp"

namespace hexapod::dev {

namespace {

using kin::Pose;
using kin::PoseVector;
using Clock = std::chrono::steady_clock;

double wall_now() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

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

}  // namespace

struct HexapodDevice::Impl {
  Impl(config::HexapodConfig c, std::unique_ptr<Drive> d, const HexapodDeviceOptions& o)
      : config(std::move(c)),
        drive(std::move(d)),
        options(o),
        store(o.properties_file),
        estimator(config.geometry, config.pivot),
        supervisor(config, *drive, options) {
    pivot = config.pivot;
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
  Pose set_pose;
  kin::Vec3 pivot;
  double speed = 0;         // mm/s, leg speed limit in force
  double acceleration = 0;  // mm/s^2
  bool have_estimate = false;
  bool set_pose_known = false;

  Estimator estimator;  // worker thread only (pivot changes go through pending_pivot)
  std::optional<kin::Vec3> pending_pivot;
  MoveSupervisor supervisor;  // under mutex
  // Counts commands given to the drive; a reading taken before the latest command
  // must not be judged against it (it would show the legs not yet moving).
  std::uint64_t command_epoch = 0;
  // Counts Init and Reset: a drive failure read before one of them is not a fault of
  // the state it made (the worker's read may have begun before the controller recovered).
  std::uint64_t recoveries = 0;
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

  std::mutex listener_mutex;
  std::function<void()> listener;
  std::vector<std::function<void()>> observers;  // add_update_observer (the Tango front end)

  // --- helpers, called with `mutex` held -------------------------------------

  void set_state(DevState s, std::string text) {
    if (s != state || text != status_text) spdlog::info("{}: {} - {}", options.name, to_string(s), text);
    state = s;
    status_text = std::move(text);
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
    if (!have_estimate || !estimate.valid() || readings_stale) {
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
    if (!have_estimate || !estimate.valid())
      return Error{reason::kNotAllowed, std::string("the pose estimate is INVALID (forward kinematics ") +
                                            std::string(kin::to_string(estimate.status)) + "): no move can be planned"};
    return std::nullopt;
  }

  // Parses {"x": 1, "z": -2} or [x, y, z, theta, phi, psi] (mm, deg) into a pose,
  // starting from `base` (absolute) or adding to it (relative).
  Result<Pose> target_from(const Json& arg, const Pose& base, bool relative) const {
    PoseVector v = base.vector();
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
    if (arg.is_array()) {
      if (arg.size() != 6)
        return Error{reason::kInvalidValue, "a position is 6 numbers (x, y, z mm, theta, phi, psi deg), got " +
                                                std::to_string(arg.size())};
      for (int a = 0; a < 6; ++a) {
        auto n = finite_number(arg[a]);
        if (!n) return not_finite(std::string(kin::kAxisNames[a]), arg[a]);
        if (auto e = absurd(a, *n)) return *e;
        v[a] = relative ? v[a] + from_protocol(a, *n) : from_protocol(a, *n);
      }
      return Pose::from_vector(v);
    }
    if (!arg.is_object() || arg.empty())
      return Error{reason::kInvalidValue,
                   "expected axes and values, e.g. {\"x\": 1, \"z\": -2} (mm, deg), got " + arg.dump()};
    for (auto it = arg.begin(); it != arg.end(); ++it) {
      const int a = axis_index(it.key());
      if (a < 0)
        return Error{reason::kUnknownAttribute, "'" + it.key() + "' is not an axis (x, y, z, theta, phi, psi)"};
      auto n = finite_number(it.value());
      if (!n) return not_finite(it.key(), it.value());
      if (auto e = absurd(a, *n)) return *e;
      v[a] = relative ? v[a] + from_protocol(a, *n) : from_protocol(a, *n);
    }
    return Pose::from_vector(v);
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

  Result<Json> move_to(const Pose& target) {
    if (auto refusal = motion_refusal()) return *refusal;
    const kin::PoseCheck check = kin::check_pose(config.geometry, config.workspace, target, pivot);
    if (!check.reachable) return out_of_range(check);
    const std::string below = below_resolution(target);
    auto started = supervisor.start_move(estimate, target, pivot, speed, acceleration);
    if (!started) return started.error();
    set_pose = target;
    set_pose_known = true;
    set_state(DevState::MOVING, started.value().description);
    Json reply = started.value().to_json();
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
    const PoseVector change = target.vector() - set_pose.vector();
    std::string axes;
    for (int a = 0; a < 6; ++a) {
      const double c = std::abs(change[a]);
      const double resolution = config.axes[a].resolution;
      if (c == 0 || c >= 0.5 * resolution) continue;
      axes += fmt::format("{}{} {:.3g} {} (resolution {:.3g} {})", axes.empty() ? "" : ", ", kin::kAxisNames[a],
                          kin::is_angular(a) ? c * 1e6 : c * 1e3, kin::is_angular(a) ? "urad" : "um",
                          kin::is_angular(a) ? resolution * 1e6 : resolution * 1e3, kin::is_angular(a) ? "urad" : "um");
    }
    return axes.empty() ? "" : "the change is below the axis resolution: " + axes;
  }

  Result<Json> check_move(const Json& arg) const {
    auto target = target_from(arg, set_pose, false);
    if (!target) return target.error();
    const kin::PoseCheck check = kin::check_pose(config.geometry, config.workspace, target.value(), pivot);
    Json out = check_json(check);
    if (check.reachable) {
      if (auto refusal = motion_refusal()) {
        out["can_start_now"] = false;
        out["refusal"] = refusal->desc;
      } else if (auto planned = supervisor.feasibility(estimate, target.value(), pivot, speed, acceleration)) {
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

  void run_worker() {
    const auto period = std::chrono::duration_cast<Clock::duration>(
        std::chrono::duration<double>(1.0 / std::max(1.0, options.estimate_rate_hz)));
    auto next = Clock::now();
    while (running.load()) {
      next += period;
      {
        std::unique_lock lock(wake_mutex);
        wake.wait_until(lock, next, [&] { return !running.load(); });
      }
      if (!running.load()) break;
      if (Clock::now() > next + 10 * period) next = Clock::now();  // do not burst after a stall
      cycle();
    }
  }

  void cycle() {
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
    {
      std::lock_guard lock(mutex);
      if (pending_pivot) {
        estimator.set_pivot(*pending_pivot);
        pending_pivot.reset();
      }
    }
    std::optional<Estimate> e;
    if (r.ok()) e = estimator.update(readings, now);
    {
      std::lock_guard lock(mutex);
      stats = estimator.stats();
      readings_stale = !r.ok();
      if (!r.ok()) {
        if (state != DevState::FAULT && recoveries_at_read == recoveries) {
          supervisor.abandon();
          raise_fault(std::string("drive: ") + to_string(r.status) + ": " + r.message +
                          ". The device recovers by itself once the controller answers again (or send Init)",
                      /*link=*/true);
        }
      } else {
        estimate = *e;
        have_estimate = true;
        if (state == DevState::FAULT && !fault_needs_init && !first_fault.empty() && recoveries_at_read == recoveries)
          link_back();
        if (reconcile_pending && estimate.valid()) reconcile_set_point(*reconcile_pending);
        if (epoch_at_read == command_epoch) apply(supervisor.step(estimate, state));
      }
    }
    notify();
  }

  // A fault of the link alone (the hexapod did nothing wrong) ends when the drive
  // reads again: the drive has re-synchronised (stopped leftover motion, re-read its
  // state), and the set point follows the pose the platform is at now.
  void link_back() {
    const std::string was = first_fault;
    leave_fault();
    reconcile_set_point("the link came back");
    set_state(idle_state(), "link to the controller is back and re-synchronised: " +
                                std::string(homed() ? "ready" : "ready, not homed: send Home before moving") +
                                " (the fault was: " + was + ")");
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
  Quality quality_of_legs() const {
    return positions_unknown() ? Quality::INVALID : state == DevState::MOVING ? Quality::CHANGING : Quality::VALID;
  }

  // What readings report: an axis on the decimal grid just finer than a tenth of its
  // resolution (0.1 um, 1e-6 deg on the M3: finer digits are below anything the axis
  // resolves, and a value typed by a user stays as typed), a leg to one encoder count.
  double reported(int a, double internal) const {
    return on_grid(to_protocol(a, internal), decimal_grid(to_protocol(a, config.axes[a].resolution / 10)));
  }
  Json reported_pose(const Pose& p) const {
    const PoseVector v = p.vector();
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
    std::unique_lock lock(d.mutex);
    ++d.command_epoch;
    return d.schema.command(name)->run(argument);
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
          out.value = valid ? Json(d.reported(a, d.estimate.pose.vector()[a])) : Json(nullptr);
          out.w_value = d.reported(a, d.set_pose.vector()[a]);
          const auto b = d.bands(a);
          const double internal = d.estimate.pose.vector()[a];
          if (!valid || d.positions_unknown())
            out.quality = Quality::INVALID;
          else if (d.state == DevState::MOVING)
            out.quality = Quality::CHANGING;
          else if (internal > b.max_alarm || internal < b.min_alarm)
            out.quality = Quality::ALARM;
          else if (internal > b.max_warning || internal < b.min_warning)
            out.quality = Quality::WARNING;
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
        out.quality = d.quality_of_estimate();
        return out;
      },
      [run, ok_if](const Json& value) -> Status {
        if (!value.is_array())
          return Error{reason::kInvalidValue, "position takes 6 numbers (x, y, z mm, theta, phi, psi deg)"};
        return ok_if(run("MoveTo", value));
      });
  // Leg readings are relative to wherever the encoders were at power-up until homed.
  schema.add_attribute(info("leg_lengths", "double[6]", "mm", "absolute leg lengths from the encoders"), [&d] {
    AttributeReading out = d.reading();
    out.value = d.reported_legs(d.estimate.legs.encoder + d.config.geometry.length_at_zero);
    out.quality = d.quality_of_legs();
    return out;
  });
  schema.add_attribute(info("leg_deltas", "double[6]", "mm", "leg length minus the length at zero, from the encoders"),
                       [&d] {
                         AttributeReading out = d.reading();
                         out.value = d.reported_legs(d.estimate.legs.encoder);
                         out.quality = d.quality_of_legs();
                         return out;
                       });
  schema.add_attribute(info("leg_errors", "double[6]", "um", "encoder minus reference leg position"), [&d] {
    AttributeReading out = d.reading();
    out.value = legs_json(d.supervisor.leg_errors(d.estimate, d.set_pose, d.pivot), 1e3);
    out.quality = d.quality_of_legs();
    return out;
  });
  schema.add_attribute(
      info("pivot", "double[3]", "mm", "rotation centre in the platform frame"),
      [&d] {
        AttributeReading out = d.reading();
        out.value = Json{d.pivot.x(), d.pivot.y(), d.pivot.z()};
        out.w_value = out.value;
        return out;
      },
      [run, ok_if](const Json& value) { return ok_if(run("SetPivot", value)); })
      .persist("pivot_mm", [&d](const Json& saved) -> Status {
        auto p = pivot_from(saved);
        if (!p) return p.error();
        d.pivot = p.value();
        d.pending_pivot = d.pivot;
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
    return [&d, abort](const Json&) -> Result<Json> {
      const DriveResult r = abort ? d.drive->abort() : d.drive->stop();
      const bool was_moving = d.state == DevState::MOVING;
      d.supervisor.request_stop(abort);
      if (!r.ok()) {
        const std::string failed = std::string(abort ? "Abort" : "Stop") + " failed: " + r.message;
        // A link that is down already is the cause; a controller that refuses a stop is not.
        d.raise_fault(failed, r.status == DriveStatus::not_connected || r.status == DriveStatus::timeout);
        return Error{reason::kDriveError,
                     failed + (d.status_text != failed ? " (device FAULT since: " + d.status_text + ")" : "")};
      }
      if (was_moving)
        d.set_state(DevState::MOVING,
                    abort ? "aborting: all legs stopping now" : "stopping: all legs decelerating together");
      return Json(abort ? "aborted" : "stopping");
    };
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
                       auto started = d.supervisor.start_homing(d.estimate, d.pivot, d.speed, d.acceleration);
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
                       d.pivot = p.value();
                       d.pending_pivot = d.pivot;
                       // The pose coordinates depend on the pivot: the set point follows the estimate.
                       d.set_pose_known = false;
                       d.reconcile_pending = "a pivot change";
                       if (const Status saved = d.persist(); !saved)
                         return Error{saved.error().reason, "pivot set but not saved: " + saved.error().desc};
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
  schema.add_command({.name = "State", .in_type = "void", .out_type = "string", .description = "the device state"},
                     [&d](const Json&) -> Result<Json> { return Json(to_string(d.state)); });
  schema.add_command({.name = "Status", .in_type = "void", .out_type = "string",
                      .description = "the device status text"},
                     [&d](const Json&) -> Result<Json> { return Json(d.status_text); });

  d.drive->declare_rows(schema, DriveRowContext{.device_name = d.options.name,
                                                .reading = [&d] { return d.reading(); },
                                                .reported = [&d](const Pose& pose) { return d.reported_pose(pose); }});
}

std::vector<AttributeInfo> HexapodDevice::attribute_infos() const { return impl_->schema.attribute_infos(); }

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
  Impl& d = *impl_;
  const AttributeSpec* spec = d.schema.attribute(attribute);
  if (!spec) return Error{reason::kUnknownAttribute, "no attribute '" + attribute + "' on " + d.options.name};
  if (!spec->write) return Error{reason::kReadOnly, "attribute '" + attribute + "' is read-only"};
  return spec->write(value);
}

Result<Json> HexapodDevice::command(const std::string& command, const Json& argument) {
  Impl& d = *impl_;
  const CommandSpec* spec = d.schema.command(command);
  std::unique_lock lock(d.mutex);
  ++d.command_epoch;
  if (!spec)
    return Error{reason::kUnknownCommand,
                 "no command '" + command + "' on " + d.options.name + " (commands: " + d.schema.command_names() + ")"};
  return spec->run(argument);
}

}  // namespace hexapod::dev
