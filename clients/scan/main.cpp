// hexapod-scan: SPEC-style step scans and fly scans of a hexapodd device, written
// point by point (fly scans: line by line, one row per trigger) to SPEC and/or CSV
// data files. docs/clients.md and docs/fly-scans.md describe every option.
#include <signal.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <fmt/format.h>
#include <iostream>
#include <functional>
#include <map>
#include <optional>
#include <array>
#include <algorithm>
#include <thread>

#include "hexapod/clients/connection.hpp"
#include "hexapod/clients/credentials.hpp"
#include "hexapod/clients/scan_plan.hpp"
#include "hexapod/clients/scan_writer.hpp"

namespace {

using namespace hexapod::clients;
using Clock = std::chrono::steady_clock;

// Exit statuses (docs/clients.md).
constexpr int kExitDone = 0;
constexpr int kExitFailed = 1;       // a move failed, the daemon went away, a file could not be written
constexpr int kExitUsage = 2;        // bad arguments, scan file or attribute names; cannot connect
constexpr int kExitRefused = 3;      // a point is unreachable, the device refuses to move or to be locked
constexpr int kExitInterrupted = 130;

const std::vector<std::string> kSixAxes = {"x", "y", "z", "theta", "phi", "psi"};

// SIGINT/SIGTERM: counted, so that the scan loop can stop motion and end cleanly.
std::atomic<int> g_interrupts{0};
extern "C" void on_interrupt(int) { g_interrupts.fetch_add(1); }

void install_signal_handlers() {
  struct sigaction action {};
  action.sa_handler = on_interrupt;
  sigemptyset(&action.sa_mask);
  action.sa_flags = 0;  // no SA_RESTART: a blocking wait returns at once
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
}

// A position for people: the daemon's display precision (1 nm, 0.1 nrad...), files keep every digit.
std::string shown(const std::string& axis, double value) {
  const double rounded = std::abs(value) < 5e-10 ? 0.0 : value;
  return axis_unit(axis) == std::string("mm") ? fmt::format("{:.6f}", rounded) : fmt::format("{:.7f}", rounded);
}

double seconds_since(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

double wall_epoch() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

std::string clock_text(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "--:--";
  const long long s = std::llround(seconds);
  if (s >= 3600) return fmt::format("{}:{:02}:{:02}", s / 3600, (s / 60) % 60, s % 60);
  return fmt::format("{:02}:{:02}", s / 60, s % 60);
}

struct Options {
  std::string host = "127.0.0.1";
  int port = 5025;
  std::string device;
  std::vector<std::string> outputs;
  double settle_s = 0;
  std::vector<std::string> attrs = {"x", "y", "z", "theta", "phi", "psi", "leg_lengths"};
  bool attrs_given = false;
  bool dry_run = false;
  bool no_check = false;
  double move_timeout_s = 600;
  double sample_period_s = 0.01;
  double request_timeout_s = 10;
  std::string progress = "auto";  // auto, bar, lines, none
  std::string scan_file;
  std::vector<std::string> scan_words;
  Credentials credentials;  // --token or HEXAPOD_TOKEN
  bool lock = false;        // hold the device's lock from before the first move to the end
  std::string session_note; // "#C" line of each scan: who scanned, whether the device was locked
  std::string raw_file;     // fly scans: the recorder's rows of every flown line, as CSV
};

// The measured columns of one scan.
struct Columns {
  std::vector<std::string> labels;
  std::vector<std::size_t> widths;  // per attribute: how many numbers it gives
  std::vector<double> steps;        // per label: the decimal step it is written to (data_step of its unit)
};

// The unit of each of an attribute's `width` numbers: "mm,deg" (position) names one
// per group of three, a single unit holds for all.
std::vector<std::string> units_of(const std::string& unit, std::size_t width) {
  std::vector<std::string> parts;
  for (std::size_t at = 0; at <= unit.size();) {
    const std::size_t comma = std::min(unit.find(',', at), unit.size());
    parts.push_back(unit.substr(at, comma - at));
    at = comma + 1;
  }
  std::vector<std::string> units(width, parts.size() == 1 ? parts[0] : std::string());
  if (parts.size() > 1 && width % parts.size() == 0)
    for (std::size_t i = 0; i < width; ++i) units[i] = parts[i / (width / parts.size())];
  return units;
}

// ---- progress ----------------------------------------------------------------

class Progress {
 public:
  Progress(std::string mode, std::size_t total, std::string unit = "points") : total_(total), unit_(std::move(unit)) {
    const bool tty = ::isatty(STDOUT_FILENO) == 1;
    bar_ = mode == "bar" || (mode == "auto" && tty);
    lines_ = mode == "lines" || (mode == "auto" && !tty);
    start_ = Clock::now();
  }

  // A measured point: one line, then the bar redrawn under it.
  void point(std::size_t done, const std::string& text) {
    done_ = done;
    if (bar_) {
      std::fputs("\r\033[K", stdout);
      std::fputs(fmt::format("{:>5}  {}\n", done, text).c_str(), stdout);
      draw_bar();
    } else if (lines_) {
      const double elapsed = seconds_since(start_);
      const double remaining = elapsed / static_cast<double>(std::max<std::size_t>(done, 1)) * static_cast<double>(total_ - done);
      std::fputs(fmt::format("{} {}/{}  {}  elapsed {:.1f} s  remaining {:.1f} s\n", unit_ == "points" ? "point" : "trigger", done,
                             total_, text, elapsed, remaining)
                     .c_str(),
                 stdout);
    }
    std::fflush(stdout);
  }

  // While a fly scan's line runs: the triggers fired so far, on the bar only (the rows follow the line).
  void advance(std::size_t done) {
    if (done > done_ && done <= total_) done_ = done;
    tick();
  }

  // While waiting: keeps the bar's clock going.
  void tick() {
    if (!bar_ || seconds_since(last_draw_) < 0.2) return;
    draw_bar();
    std::fflush(stdout);
  }

  // Ends the bar's line so that what follows starts on a fresh one.
  void finish() {
    if (bar_ && drawn_) {
      std::fputs("\r\033[K", stdout);
      std::fflush(stdout);
    }
    drawn_ = false;
  }

  void message(const std::string& text) {
    finish();
    std::fputs((text + "\n").c_str(), stdout);
    std::fflush(stdout);
    if (bar_) draw_bar();
  }

 private:
  std::string remaining_text() const {
    if (done_ == 0) return "--:--";
    return clock_text(seconds_since(start_) / static_cast<double>(done_) * static_cast<double>(total_ - done_));
  }

  void draw_bar() {
    constexpr int kWidth = 30;
    const int filled = total_ ? static_cast<int>(kWidth * done_ / total_) : kWidth;
    const std::string bar = std::string(static_cast<std::size_t>(filled), '#') + std::string(static_cast<std::size_t>(kWidth - filled), '.');
    std::fputs(fmt::format("\r\033[K[{}] {}/{} {}  elapsed {}  remaining {}", bar, done_, total_, unit_,
                           clock_text(seconds_since(start_)), remaining_text())
                   .c_str(),
               stdout);
    last_draw_ = Clock::now();
    drawn_ = true;
  }

  std::size_t total_;
  std::string unit_;  // "points", "triggers"
  std::size_t done_ = 0;
  bool bar_ = false;
  bool lines_ = false;
  bool drawn_ = false;
  Clock::time_point start_;
  Clock::time_point last_draw_{};
};

// ---- the scan ------------------------------------------------------------------

enum class MoveOutcome { done, refused, failed, interrupted };

struct MoveResult {
  MoveOutcome outcome = MoveOutcome::done;
  std::string why;
};

class Scanner {
 public:
  Scanner(Connection& connection, const Options& options, std::vector<std::unique_ptr<ScanWriter>>& writers,
          RecorderWriter* raw)
      : c_(connection), options_(options), writers_(writers), raw_(raw) {}

  int run(const ScanSpec& spec);

 private:
  static Json target_of(const std::vector<std::string>& axes, const std::vector<double>& point) {
    Json target = Json::object();
    for (std::size_t a = 0; a < axes.size(); ++a) target[axes[a]] = point[a];
    return target;
  }

  static std::string point_text(const std::vector<std::string>& axes, const std::vector<double>& point) {
    std::string out;
    for (std::size_t a = 0; a < axes.size(); ++a) out += fmt::format("{}{}={}", a ? " " : "", axes[a], shown(axes[a], point[a]));
    return out;
  }

  void error(const std::string& text) {
    if (progress_) progress_->finish();
    std::cerr << "hexapod-scan: " << text << "\n";
  }

  void comment_all(const std::string& text) {
    for (auto& w : writers_) w->comment(text);
  }

  // Sleeps `seconds` unless interrupted; false when interrupted.
  bool pause(double seconds) {
    const auto start = Clock::now();
    while (seconds_since(start) < seconds) {
      if (g_interrupts.load() > interrupts_seen_) return false;
      if (progress_) progress_->tick();
      std::this_thread::sleep_for(std::chrono::duration<double>(std::min(0.01, seconds - seconds_since(start))));
    }
    return g_interrupts.load() <= interrupts_seen_;
  }

  // Columns from one reading of the attributes (also checks their names).
  hexapod::dev::Result<Columns> measured_columns() {
    Columns columns;
    auto values = c_.read(options_.attrs, options_.request_timeout_s);
    if (!values) return values.error();
    // Units from the daemon's descriptions; without them, every digit.
    std::map<std::string, std::string> units;
    if (auto info = c_.request(Json{{"op", "info"}}, options_.request_timeout_s); info)
      for (const auto& a : info.value().value("attributes", Json::array()))
        if (a.contains("name") && a["name"].is_string() && a.contains("unit") && a["unit"].is_string())
          units[a["name"].get<std::string>()] = a["unit"].get<std::string>();
    for (const auto& attr : options_.attrs) {
      const Json& value = values.value()[attr]["value"];
      if (value.is_array()) {
        for (std::size_t i = 0; i < value.size(); ++i) columns.labels.push_back(fmt::format("{}_{}", attr, i + 1));
        columns.widths.push_back(value.size());
        for (const auto& unit : units_of(units[attr], value.size())) columns.steps.push_back(data_step(unit));
      } else if (value.is_number() || value.is_null() || value.is_boolean()) {
        columns.labels.push_back(attr);
        columns.widths.push_back(1);
        columns.steps.push_back(data_step(units[attr]));
      } else {
        return Error{hexapod::dev::reason::kInvalidValue,
                     fmt::format("attribute '{}' is not a number or an array of numbers; it cannot be a data column", attr)};
      }
    }
    return columns;
  }

  // Mean of the attributes over the dwell (at least one reading).
  hexapod::dev::Result<std::vector<double>> measure(const Columns& columns, double dwell_s, double& counted_s,
                                                    bool& interrupted) {
    std::size_t width = 0;
    for (auto w : columns.widths) width += w;
    std::vector<double> sums(width, 0.0);
    std::vector<int> counts(width, 0);
    const auto start = Clock::now();
    interrupted = false;
    do {
      auto values = c_.read(options_.attrs, options_.request_timeout_s);
      if (!values) return values.error();
      std::size_t column = 0;
      for (std::size_t i = 0; i < options_.attrs.size(); ++i) {
        const Json& value = values.value()[options_.attrs[i]]["value"];
        for (std::size_t k = 0; k < columns.widths[i]; ++k, ++column) {
          const Json& item = value.is_array() ? (k < value.size() ? value[k] : Json()) : value;
          if (item.is_number()) {
            sums[column] += item.get<double>();
            ++counts[column];
          } else if (item.is_boolean()) {
            sums[column] += item.get<bool>() ? 1.0 : 0.0;
            ++counts[column];
          }
        }
      }
      if (seconds_since(start) >= dwell_s) break;
      if (!pause(std::min(options_.sample_period_s, dwell_s - seconds_since(start)))) {
        interrupted = true;
        break;
      }
    } while (seconds_since(start) < dwell_s);
    counted_s = seconds_since(start);
    std::vector<double> means(width);
    for (std::size_t i = 0; i < width; ++i) means[i] = counts[i] ? sums[i] / counts[i] : std::nan("");
    return means;
  }

  // How waiting for the end of a motion ended.
  struct MotionEnd {
    enum class Kind { ended, stopped_by_user, lost, timed_out } kind = Kind::ended;
    std::string state;  // the state it ended in (ended, stopped_by_user)
    std::string why;    // lost: the connection's error
  };

  // Waits until the device leaves MOVING (and `also_until`, when given, says the
  // motion is over); Ctrl-C sends Stop (a second, Abort); after the move timeout,
  // Stop. `while_waiting` runs between polls (progress).
  MotionEnd wait_motion(const std::function<bool()>& also_until = {}, const std::function<void()>& while_waiting = {}) {
    const auto start = Clock::now();
    bool stop_sent = false;
    bool abort_sent = false;
    for (;;) {
      const int interrupts = g_interrupts.load();
      if (interrupts > interrupts_seen_ && !stop_sent) {
        stop_sent = true;
        c_.command("Stop", nullptr, options_.request_timeout_s);
      } else if (interrupts > interrupts_seen_ + 1 && !abort_sent) {
        abort_sent = true;
        c_.command("Abort", nullptr, options_.request_timeout_s);
      }
      auto state = c_.state(options_.request_timeout_s);
      if (!state) return {MotionEnd::Kind::lost, "", state.error().reason + ": " + state.error().desc};
      if (state.value() != "MOVING" && (!also_until || also_until()))
        return {stop_sent ? MotionEnd::Kind::stopped_by_user : MotionEnd::Kind::ended, state.value(), ""};
      if (seconds_since(start) > options_.move_timeout_s && !stop_sent) {
        c_.command("Stop", nullptr, options_.request_timeout_s);
        return {MotionEnd::Kind::timed_out, state.value(), ""};
      }
      if (while_waiting) while_waiting();
      if (progress_) progress_->tick();
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }

  // Waits until the device leaves MOVING; Ctrl-C sends Stop (a second, Abort).
  MoveResult wait_move() {
    const MotionEnd end = wait_motion();
    if (end.kind == MotionEnd::Kind::lost) return {MoveOutcome::failed, end.why};
    if (end.kind == MotionEnd::Kind::timed_out)
      return {MoveOutcome::failed, fmt::format("the move did not complete within {} s; Stop sent", options_.move_timeout_s)};
    if (end.kind == MotionEnd::Kind::stopped_by_user) return {MoveOutcome::interrupted, "stopped by the user"};
    auto move = c_.read_value("move", options_.request_timeout_s);
    const std::string result = move && move.value().is_object() ? move.value().value("result", std::string()) : "";
    if ((end.state == "ON") && result.rfind("move complete", 0) == 0) return {MoveOutcome::done, result};
    // Not this scan's Stop: another client's (any operator may stop a locked device).
    if (result.rfind("stopped", 0) == 0 || result.rfind("aborted", 0) == 0)
      return {MoveOutcome::failed,
              fmt::format("the move was stopped before it reached the point, by a Stop or Abort this scan did "
                          "not send (another client's, or the daemon's): {}; the device is {}",
                          result, end.state)};
    return {MoveOutcome::failed, fmt::format("the device is {}: {}", end.state, status_text(result))};
  }

  // The device's Status text (`fallback` when it cannot be read).
  std::string status_text(const std::string& fallback = "") {
    auto status = c_.request(Json{{"op", "status"}}, options_.request_timeout_s);
    return status ? status.value().value("status", fallback) : fallback;
  }

  MoveResult move_to(const Json& target) {
    auto started = c_.command("MoveTo", target, options_.request_timeout_s);
    if (!started) {
      const bool refusal = started.error().reason != client_reason::kConnection && started.error().reason != client_reason::kTimeout;
      return {refusal ? MoveOutcome::refused : MoveOutcome::failed, started.error().reason + ": " + started.error().desc};
    }
    // The platform is at the point already (the daemon moved nothing): the point is reached.
    const Json& reply = started.value();
    if (reply.is_object() && reply.value("moved", true) == false)
      return {MoveOutcome::done, reply.value("message", std::string("nothing to move"))};
    return wait_move();
  }

  // Relative scans end where they began, however they end.
  bool return_to_start(const std::vector<std::string>& axes, const std::vector<double>& origin) {
    interrupts_seen_ = g_interrupts.load();
    if (progress_) progress_->message(fmt::format("returning to the start: {}", point_text(axes, origin)));
    const MoveResult back = move_to(target_of(axes, origin));
    if (back.outcome == MoveOutcome::done) {
      comment_all(fmt::format("returned to the start: {}", point_text(axes, origin)));
      return true;
    }
    const std::string why = back.outcome == MoveOutcome::interrupted ? "interrupted" : back.why;
    error(fmt::format("did not return to the start ({}): {}", point_text(axes, origin), why));
    comment_all(fmt::format("did not return to the start: {}", why));
    return false;
  }

  int dry_run(const ScanSpec& spec, const std::vector<std::string>& axes, const std::vector<std::vector<double>>& points,
              const std::vector<Json>& checks);

  // What every data file of the scan starts with; the caller adds its columns and comments.
  ScanHeader header_for(const ScanSpec& spec, const std::vector<double>& motor_positions) const {
    ScanHeader header;
    header.command = spec.command_line();
    header.dwell_s = spec.dwell_s;
    header.start_epoch = wall_epoch();
    header.motor_names = kSixAxes;
    header.motor_positions = motor_positions;
    for (const auto& axis : kSixAxes) header.motor_steps.push_back(data_step(axis_unit(axis)));
    header.scanned_axes = spec.axes();
    header.flown = spec.flown();
    return header;
  }

  // Numbers the scan after the last one of every file and begins it in each (the
  // session's note last); false, said, when a file cannot take it.
  bool begin_files(ScanHeader& header) {
    if (!options_.session_note.empty()) header.comments.push_back(options_.session_note);
    header.number = 1;
    for (auto& w : writers_) header.number = std::max(header.number, w->next_scan_number());
    if (raw_) header.number = std::max(header.number, raw_->next_scan_number());
    for (auto& w : writers_) {
      if (auto begun = w->begin(header); !begun) {
        error(begun.error().desc);
        return false;
      }
    }
    return true;
  }

  // ---- fly scans (docs/fly-scans.md) ----

  int run_fly(const ScanSpec& spec, const std::vector<double>& motor_positions);
  int dry_run_fly(const ScanSpec& spec, const std::vector<FlyLine>& lines, const std::vector<std::array<Json, 2>>& checks);

  // The device's CheckMove of both ends of every line; a refusal is said, with the exit status.
  std::optional<int> check_fly_lines(const std::vector<FlyLine>& lines, std::vector<std::array<Json, 2>>& checks);

  // The recorder's rows of a flown line (its fly_scan.recorded span) into --raw.
  hexapod::dev::Status write_raw(int scan, int line, const Json& recorded);

  Connection& c_;
  Options options_;
  std::vector<std::unique_ptr<ScanWriter>>& writers_;
  RecorderWriter* raw_ = nullptr;  // --raw, for fly scans
  std::unique_ptr<Progress> progress_;
  int interrupts_seen_ = 0;
};

// Leg travel time of a trapezoidal profile: `distance` mm at `speed` mm/s and `accel` mm/s^2.
double travel_time(double distance, double speed, double accel) {
  if (!(distance > 0) || !(speed > 0) || !(accel > 0)) return 0;
  const double ramp = speed * speed / accel;  // distance of accelerating then decelerating to full speed
  return distance <= ramp ? 2 * std::sqrt(distance / accel) : distance / speed + speed / accel;
}

std::vector<double> legs_of(const Json& check) {
  std::vector<double> legs;
  if (check.contains("leg_deltas_mm") && check["leg_deltas_mm"].is_array())
    for (const auto& v : check["leg_deltas_mm"]) legs.push_back(v.is_number() ? v.get<double>() : 0.0);
  return legs;
}

// A CheckMove reply's reasons, joined for one message.
std::string reasons_text(const Json& check) {
  std::string reasons;
  for (const auto& why : check.value("reasons", Json::array()))
    reasons += (reasons.empty() ? "" : "; ") + (why.is_string() ? why.get<std::string>() : why.dump());
  return reasons;
}

// {"x": 0, "y": 0.05} as "x=0.000000 y=0.050000".
std::string target_text(const Json& target) {
  std::string out;
  for (const auto& [axis, value] : target.items())
    out += fmt::format("{}{}={}", out.empty() ? "" : " ", axis, value.is_number() ? shown(axis, value.get<double>()) : value.dump());
  return out;
}

double largest_change(const std::vector<double>& a, const std::vector<double>& b) {
  double worst = 0;
  for (std::size_t i = 0; i < a.size() && i < b.size(); ++i) worst = std::max(worst, std::abs(a[i] - b[i]));
  return worst;
}

int Scanner::dry_run(const ScanSpec& spec, const std::vector<std::string>& axes,
                     const std::vector<std::vector<double>>& points, const std::vector<Json>& checks) {
  auto speed = c_.read_value("velocity", options_.request_timeout_s);
  auto accel = c_.read_value("acceleration", options_.request_timeout_s);
  const double v = speed && speed.value().is_number() ? speed.value().get<double>() : 0;
  const double a = accel && accel.value().is_number() ? accel.value().get<double>() : 0;
  std::string header = fmt::format("{:>6}", "point");
  for (const auto& axis : axes) header += fmt::format("  {:>12}", axis + " (" + axis_unit(axis) + ")");
  header += fmt::format("  {:>9}  {:>8}", "reachable", "move_s");
  std::cout << "plan: " << spec.command_line() << "\n" << header << "\n";
  double moves = 0;
  std::size_t unreachable = 0;
  std::vector<double> previous;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Json& check = checks[i];
    const bool reachable = check.value("reachable", false);
    const std::vector<double> legs = legs_of(check);
    double move_s = 0;
    if (i == 0 && check.contains("duration_s") && check["duration_s"].is_number()) {
      move_s = check["duration_s"].get<double>();
    } else if (!previous.empty()) {
      move_s = travel_time(largest_change(previous, legs), v, a);
    }
    if (reachable) previous = legs;
    moves += reachable ? move_s : 0;
    std::string line = fmt::format("{:>6}", i + 1);
    for (std::size_t a = 0; a < axes.size(); ++a) line += fmt::format("  {:>12}", shown(axes[a], points[i][a]));
    line += fmt::format("  {:>9}  {:>8.3f}", reachable ? "yes" : "NO", move_s);
    std::cout << line << "\n";
    if (!reachable) {
      ++unreachable;
      if (check.contains("reasons"))
        for (const auto& why : check["reasons"]) std::cout << "        " << (why.is_string() ? why.get<std::string>() : why.dump()) << "\n";
    }
  }
  if (spec.relative() && !previous.empty() && !checks.empty()) {
    // The return to the start: from the last point back to where the scan began.
    const double back = travel_time(largest_change(previous, legs_of(checks.front())), v, a);
    moves += back;
    std::cout << fmt::format("return to the start: {:.3f} s (estimated)\n", back);
  }
  const double dwell = spec.dwell_s * static_cast<double>(points.size());
  const double settle = options_.settle_s * static_cast<double>(points.size());
  std::cout << fmt::format("{} points, {}; estimated duration {:.1f} s (moves {:.1f} s, settle {:.1f} s, dwell {:.1f} s)\n",
                           points.size(), unreachable ? fmt::format("{} unreachable", unreachable) : std::string("all reachable"),
                           moves + dwell + settle, moves, settle, dwell);
  std::cout.flush();
  return unreachable ? kExitRefused : kExitDone;
}

int Scanner::run(const ScanSpec& spec) {
  interrupts_seen_ = g_interrupts.load();
  const std::vector<std::string> axes = spec.axes();

  // Where the axes are: the relative scans' origin is the set position.
  auto start = c_.read(kSixAxes, options_.request_timeout_s);
  if (!start) {
    error(fmt::format("cannot read the position: {}: {}", start.error().reason, start.error().desc));
    return kExitFailed;
  }
  std::vector<double> motor_positions;
  for (const auto& axis : kSixAxes) {
    const Json& r = start.value()[axis];
    motor_positions.push_back(r["value"].is_number() ? r["value"].get<double>() : std::nan(""));
  }
  std::vector<double> set_pose;
  for (const auto& axis : kSixAxes) {
    const Json& r = start.value()[axis];
    set_pose.push_back(r["w_value"].is_number() ? r["w_value"].get<double>() : std::nan(""));
  }
  if (spec.flown()) return run_fly(spec, motor_positions);
  std::vector<double> origin;
  for (const auto& axis : axes) {
    const Json& r = start.value()[axis];
    origin.push_back(r["w_value"].is_number() ? r["w_value"].get<double>()
                     : r["value"].is_number() ? r["value"].get<double>() : std::nan(""));
  }
  if (spec.relative())
    for (double o : origin)
      if (!std::isfinite(o)) {
        error("the start position is unknown (pose estimate INVALID): a relative scan needs it");
        return kExitRefused;
      }
  const std::vector<std::vector<double>> points = scan_points(spec, origin);

  // Every point is checked before anything moves (unless --no-check).
  std::vector<Json> checks;
  if (options_.dry_run || !options_.no_check) {
    for (std::size_t i = 0; i < points.size(); ++i) {
      if (g_interrupts.load() > interrupts_seen_) return kExitInterrupted;
      auto check = c_.command("CheckMove", target_of(axes, points[i]), options_.request_timeout_s);
      if (!check) {
        error(fmt::format("point {} ({}): CheckMove failed: {}: {}", i + 1, point_text(axes, points[i]),
                          check.error().reason, check.error().desc));
        return check.error().reason == client_reason::kConnection ? kExitFailed : kExitRefused;
      }
      checks.push_back(check.value());
    }
    if (options_.dry_run) return dry_run(spec, axes, points, checks);
    for (std::size_t i = 0; i < points.size(); ++i) {
      if (checks[i].value("reachable", false)) continue;
      error(fmt::format("point {} of {} ({}) is unreachable: {}. Nothing was moved", i + 1, points.size(),
                        point_text(axes, points[i]), reasons_text(checks[i])));
      return kExitRefused;
    }
    if (!checks.empty() && checks.front().contains("can_start_now") && !checks.front().value("can_start_now", true)) {
      error(fmt::format("the device cannot move now: {}", checks.front().value("refusal", std::string())));
      return kExitRefused;
    }
  }

  auto columns = measured_columns();
  if (!columns) {
    error(fmt::format("cannot read the attributes {}: {}: {}", fmt::join(options_.attrs, " "), columns.error().reason,
                      columns.error().desc));
    return kExitUsage;
  }
  ScanHeader header = header_for(spec, motor_positions);
  header.data_labels = columns.value().labels;
  header.data_steps = columns.value().steps;
  header.comments.push_back(fmt::format("settle {} s, attributes {}", data_number(options_.settle_s), fmt::join(options_.attrs, " ")));
  if (!begin_files(header)) return kExitUsage;

  progress_ = std::make_unique<Progress>(options_.progress, points.size());
  progress_->message(fmt::format("scan {}: {}  ({} points)", header.number, header.command, points.size()));
  const auto scan_start = Clock::now();
  int status = kExitDone;
  std::size_t measured = 0;
  std::size_t moves_sent = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (g_interrupts.load() > interrupts_seen_) {
      status = kExitInterrupted;
      break;
    }
    const MoveResult moved = move_to(target_of(axes, points[i]));
    if (moved.outcome != MoveOutcome::refused) ++moves_sent;
    if (moved.outcome == MoveOutcome::interrupted) {
      status = kExitInterrupted;
      break;
    }
    if (moved.outcome == MoveOutcome::refused) {
      error(fmt::format("point {} of {} ({}) refused: {}. The scan stops before moving there", i + 1, points.size(),
                        point_text(axes, points[i]), moved.why));
      comment_all(fmt::format("point {} ({}) refused: {}", i + 1, point_text(axes, points[i]), moved.why));
      status = kExitRefused;
      break;
    }
    if (moved.outcome == MoveOutcome::failed) {
      error(fmt::format("point {} of {} ({}): {}", i + 1, points.size(), point_text(axes, points[i]), moved.why));
      comment_all(fmt::format("point {} ({}) failed: {}", i + 1, point_text(axes, points[i]), moved.why));
      status = kExitFailed;
      break;
    }
    if (!pause(options_.settle_s)) {
      status = kExitInterrupted;
      break;
    }
    const double time = seconds_since(scan_start);
    double counted = 0;
    bool interrupted = false;
    auto means = measure(columns.value(), spec.dwell_s, counted, interrupted);
    if (!means) {
      error(fmt::format("point {}: reading failed: {}: {}", i + 1, means.error().reason, means.error().desc));
      status = kExitFailed;
      break;
    }
    if (interrupted) {
      status = kExitInterrupted;
      break;
    }
    ScanPoint row;
    row.requested = points[i];
    row.set_pose = set_pose;
    for (std::size_t a = 0; a < axes.size(); ++a)
      for (std::size_t k = 0; k < kSixAxes.size(); ++k)
        if (kSixAxes[k] == axes[a]) row.set_pose[k] = points[i][a];
    row.time_s = time;
    row.counted_s = counted;
    row.data = means.value();
    for (auto& w : writers_) {
      if (auto written = w->point(row); !written) {
        error(written.error().desc);
        status = kExitFailed;
      }
    }
    if (status != kExitDone) break;
    ++measured;
    // The point's line: requested and measured positions of the scanned axes.
    std::string text = point_text(axes, points[i]);
    for (std::size_t k = 0; k < header.data_labels.size(); ++k)
      for (const auto& axis : axes)
        if (header.data_labels[k] == axis) text += fmt::format("  {} read {}", axis, shown(axis, row.data[k]));
    progress_->point(measured, text);
  }
  progress_->finish();
  if (status == kExitInterrupted) {
    comment_all(fmt::format("scan interrupted by the user after {} of {} points", measured, points.size()));
    std::cerr << fmt::format("hexapod-scan: interrupted after {} of {} points; motion stopped\n", measured, points.size());
  }
  // A relative scan goes back to where it began, unless nothing was sent to move
  // (the first point refused, or an interrupt before it) or the daemon is gone.
  if (spec.relative() && moves_sent > 0 && c_.connected()) {
    if (!return_to_start(axes, origin) && status == kExitDone) status = kExitFailed;
  }
  if (status == kExitDone)
    progress_->message(fmt::format("scan {} done: {} points in {:.1f} s", header.number, measured, seconds_since(scan_start)));
  return status;
}

// ---- fly scans -------------------------------------------------------------------

// A line's end as a MoveTo/CheckMove target: {axis: start} or {axis: end}.
Json line_end(const FlyLine& line, bool end) {
  Json target = Json::object();
  for (const auto& r : line.axes) target[r.axis] = end ? r.end : r.start;
  return target;
}

std::optional<int> Scanner::check_fly_lines(const std::vector<FlyLine>& lines, std::vector<std::array<Json, 2>>& checks) {
  for (std::size_t j = 0; j < lines.size(); ++j) {
    std::array<Json, 2> ends;
    for (int e = 0; e < 2; ++e) {
      if (g_interrupts.load() > interrupts_seen_) return kExitInterrupted;
      const Json target = line_end(lines[j], e == 1);
      auto check = c_.command("CheckMove", target, options_.request_timeout_s);
      if (!check) {
        error(fmt::format("line {} ({}): CheckMove of {} failed: {}: {}", j + 1, lines[j].text(), target_text(target),
                          check.error().reason, check.error().desc));
        return check.error().reason == client_reason::kConnection ? kExitFailed : kExitRefused;
      }
      ends[static_cast<std::size_t>(e)] = check.value();
    }
    checks.push_back(std::move(ends));
  }
  if (options_.dry_run) return std::nullopt;
  for (std::size_t j = 0; j < lines.size(); ++j)
    for (int e = 0; e < 2; ++e) {
      const Json& check = checks[j][static_cast<std::size_t>(e)];
      if (check.value("reachable", false)) continue;
      error(fmt::format("line {} of {} ({}): its {} ({}) is unreachable: {}. Nothing was moved", j + 1, lines.size(),
                        lines[j].text(), e == 0 ? "start" : "end", target_text(line_end(lines[j], e == 1)),
                        reasons_text(check)));
      return kExitRefused;
    }
  if (!checks.empty() && !checks.front()[0].value("can_start_now", true)) {
    error(fmt::format("the device cannot move now: {}", checks.front()[0].value("refusal", std::string())));
    return kExitRefused;
  }
  return std::nullopt;
}

int Scanner::dry_run_fly(const ScanSpec& spec, const std::vector<FlyLine>& lines, const std::vector<std::array<Json, 2>>& checks) {
  std::cout << "plan: " << spec.command_line() << "\n"
            << fmt::format("{:>5}  {:<36}  {:>8}  {:>10}  {:>5}  {:>5}\n", "line", "axes", "triggers", "scanning_s", "start", "end");
  std::size_t unreachable = 0;
  double scanning = 0;
  for (std::size_t j = 0; j < lines.size(); ++j) {
    const double line_s = lines[j].intervals * lines[j].time_s;
    scanning += line_s;
    const bool start = checks[j][0].value("reachable", false), end = checks[j][1].value("reachable", false);
    std::cout << fmt::format("{:>5}  {:<36}  {:>8}  {:>10.3f}  {:>5}  {:>5}\n", j + 1, lines[j].text(), lines[j].intervals + 1,
                             line_s, start ? "yes" : "NO", end ? "yes" : "NO");
    for (const auto& check : checks[j]) {
      if (check.value("reachable", false)) continue;
      ++unreachable;
      for (const auto& why : check.value("reasons", Json::array()))
        std::cout << "        " << (why.is_string() ? why.get<std::string>() : why.dump()) << "\n";
    }
  }
  std::cout << fmt::format(
      "{} line{}, {}; {:.1f} s of scanning (the device plans each line's run-up and run-down when it is sent, "
      "and refuses one that would leave the workspace)\n",
      lines.size(), lines.size() == 1 ? "" : "s",
      unreachable ? fmt::format("{} unreachable end{}", unreachable, unreachable == 1 ? "" : "s") : std::string("every end reachable"),
      scanning);
  std::cout.flush();
  return unreachable ? kExitRefused : kExitDone;
}

hexapod::dev::Status Scanner::write_raw(int scan, int line, const Json& recorded) {
  if (!recorded.is_object() || !recorded.value("from", Json()).is_number() || !recorded.value("to", Json()).is_number())
    return hexapod::dev::ok_status();  // the line never began: nothing was recorded for it
  Json arg = {{"from", recorded["from"]}, {"to", recorded["to"]}};
  // One row per drive time: the recorder keeps an estimate per estimator period, and
  // estimates that read the same leg sample (a controller record period above the
  // estimator's, a busy host) repeat that sample's row; the line's first row shares its
  // time with the approach's last one. The last row of a time is the one kept: the
  // newest estimate, and at the line's start the row of the line's own plan (time 0).
  std::size_t time_column = 0;
  Json pending;  // the last row read, written once a row of another time follows
  constexpr int kMostCalls = 1000;  // 20000 rows a call: 20 million rows, far beyond the recorder's ring
  for (int call = 0; call < kMostCalls; ++call) {
    auto data = c_.command("RecordedData", arg, options_.request_timeout_s);
    if (!data) return Error{data.error().reason, "RecordedData: " + data.error().desc};
    if (call == 0) {
      std::vector<std::string> columns;
      for (const auto& c : data.value().value("columns", Json::array())) columns.push_back(c.is_string() ? c.get<std::string>() : c.dump());
      time_column = static_cast<std::size_t>(std::find(columns.begin(), columns.end(), "time") - columns.begin());
      if (auto begun = raw_->begin(columns); !begun) return begun;
    }
    auto time_of = [&](const Json& row) { return time_column < row.size() ? row[time_column] : Json(); };
    Json distinct = Json::array();
    for (const auto& row : data.value().value("rows", Json::array())) {
      if (!pending.is_null() && !(time_of(pending).is_number() && time_of(pending) == time_of(row))) distinct.push_back(pending);
      pending = row;
    }
    const Json next = data.value().value("next", Json());
    if (!next.is_number() && !pending.is_null()) distinct.push_back(pending);
    if (auto written = raw_->rows(scan, line, distinct); !written) return written;
    if (!next.is_number()) return hexapod::dev::ok_status();
    arg["from"] = next;
  }
  return Error{client_reason::kProtocol, fmt::format("RecordedData still said next after {} calls", kMostCalls)};
}

int Scanner::run_fly(const ScanSpec& spec, const std::vector<double>& motor_positions) {
  const std::vector<FlyLine> lines = fly_lines(spec);
  std::vector<std::array<Json, 2>> checks;
  if (options_.dry_run || !options_.no_check) {
    if (auto refused = check_fly_lines(lines, checks)) return *refused;
    if (options_.dry_run) return dry_run_fly(spec, lines, checks);
  }
  ScanHeader header = header_for(spec, motor_positions);
  header.data_labels = kSixAxes;
  for (const auto& axis : kSixAxes) header.data_steps.push_back(data_step(axis_unit(axis)));
  const std::size_t per_line = static_cast<std::size_t>(lines.front().intervals) + 1;
  header.comments.push_back(fmt::format(
      "fly scan: {} line{} of {} triggers, one every {} s; time: s from the line's first trigger (device clock); "
      "axes: the pose at each trigger",
      lines.size(), lines.size() == 1 ? "" : "s", per_line, data_number(spec.dwell_s)));
  if (!begin_files(header)) return kExitUsage;

  const std::size_t total = lines.size() * per_line;
  progress_ = std::make_unique<Progress>(options_.progress, total, "triggers");
  progress_->message(fmt::format("scan {}: {}  ({}{} triggers)", header.number, header.command,
                                 lines.size() > 1 ? fmt::format("{} lines, ", lines.size()) : std::string(), total));
  const std::vector<std::string> axes = spec.axes();
  const auto scan_start = Clock::now();
  int status = kExitDone;
  std::size_t rows_written = 0;
  for (std::size_t j = 0; j < lines.size() && status == kExitDone; ++j) {
    if (g_interrupts.load() > interrupts_seen_) {
      status = kExitInterrupted;
      break;
    }
    const FlyLine& line = lines[j];
    const std::string where = lines.size() > 1 ? fmt::format("line {} of {} ({})", j + 1, lines.size(), line.text()) : line.text();
    auto started = c_.command("FlyScan", line.command_arg(), options_.request_timeout_s);
    if (!started) {
      const bool refusal = started.error().reason != client_reason::kConnection && started.error().reason != client_reason::kTimeout;
      error(fmt::format("{} refused: {}: {}. {}", where, started.error().reason, started.error().desc,
                        rows_written == 0 && j == 0 ? "Nothing was moved" : "The scan stops before flying it"));
      comment_all(fmt::format("{} refused: {}: {}", where, started.error().reason, started.error().desc));
      status = refusal ? kExitRefused : kExitFailed;
      break;
    }
    if (lines.size() > 1)
      progress_->message(fmt::format("line {}/{}: {}: {:.3f} s of line after {:.3f} s to its run-up start", j + 1,
                                     lines.size(), line.text(), started.value().value("line_duration_s", 0.0),
                                     started.value().value("approach_duration_s", 0.0)));

    // Until the device is no longer MOVING and its fly_scan has ended; the bar follows the triggers in Status.
    Json result;
    auto over = [&] {
      auto fly = c_.read_value("fly_scan", options_.request_timeout_s);
      if (!fly) return true;  // the connection's error shows below
      result = fly.value();
      return result.value("state", std::string()) != "running";
    };
    auto last_look = Clock::now();
    auto follow = [&] {
      if (seconds_since(last_look) < 0.1) return;
      last_look = Clock::now();
      const std::string text = status_text();
      if (const auto at = text.find("trigger "); at != std::string::npos)
        progress_->advance(rows_written + static_cast<std::size_t>(std::atoi(text.c_str() + at + 8)));
    };
    const MotionEnd end = wait_motion(over, follow);
    if (end.kind == MotionEnd::Kind::lost) {
      error(fmt::format("{}: {}", where, end.why));
      status = kExitFailed;
      break;
    }
    if (end.kind == MotionEnd::Kind::timed_out) {
      // Stop was sent: the rows fired until it are kept.
      for (int tries = 0; tries < 1000 && !over(); ++tries) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    const Json& columns = result.value("columns", Json::array());
    std::vector<std::size_t> column_of;
    for (const auto& axis : kSixAxes) {
      const auto it = std::find(columns.begin(), columns.end(), Json(axis));
      column_of.push_back(static_cast<std::size_t>(it - columns.begin()));
    }
    for (const auto& row : result.value("rows", Json::array())) {
      ScanPoint point;
      point.line = static_cast<int>(j) + 1;
      point.time_s = row.size() > 0 && row[0].is_number() ? row[0].get<double>() : std::nan("");
      for (std::size_t a = 0; a < kSixAxes.size(); ++a)
        point.data.push_back(column_of[a] < row.size() && row[column_of[a]].is_number() ? row[column_of[a]].get<double>() : std::nan(""));
      for (auto& w : writers_)
        if (auto written = w->point(point); !written) {
          error(written.error().desc);
          status = kExitFailed;
        }
      ++rows_written;
      std::string text = fmt::format("time={:.6f}", point.time_s);
      for (const auto& axis : axes) {
        const std::size_t a = static_cast<std::size_t>(std::find(kSixAxes.begin(), kSixAxes.end(), axis) - kSixAxes.begin());
        text += fmt::format("  {}={}", axis, shown(axis, point.data[a]));
      }
      progress_->point(rows_written, text);
    }
    if (raw_)
      if (auto written = write_raw(header.number, static_cast<int>(j) + 1, result.value("recorded", Json())); !written) {
        error(fmt::format("{}: --raw {}: {}: {}", where, raw_->path().string(), written.error().reason, written.error().desc));
        status = kExitFailed;
      }
    if (status != kExitDone) break;
    const std::string outcome = result.value("state", std::string());
    const std::string message = result.value("message", std::string());
    if (end.kind == MotionEnd::Kind::stopped_by_user) {
      comment_all(fmt::format("{}: {}", where, message));  // the device's count of the triggers fired
      status = kExitInterrupted;
    } else if (end.kind == MotionEnd::Kind::timed_out) {
      error(fmt::format("{}: the line did not end within {} s (--move-timeout); Stop sent: {}", where, options_.move_timeout_s, message));
      comment_all(fmt::format("{}: timed out: {}", where, message));
      status = kExitFailed;
    } else if (outcome != "done") {
      const std::string why = outcome == "stopped"
                                  ? fmt::format("stopped by a Stop or Abort this scan did not send (another client's, or the "
                                                "daemon's): {}; the device is {}", message, end.state)
                                  : fmt::format("{}; the device is {}: {}", message.empty() ? "the fly scan failed" : message,
                                                end.state, status_text());
      error(fmt::format("{}: {}", where, why));
      comment_all(fmt::format("{}: {}", where, why));
      status = kExitFailed;
    } else if (result.value("rows", Json::array()).size() != static_cast<std::size_t>(line.intervals) + 1) {
      error(fmt::format("{}: {} of {} triggers fired: {}", where, result.value("rows", Json::array()).size(), line.intervals + 1, message));
      comment_all(fmt::format("{}: {}", where, message));
      status = kExitFailed;
    }
  }
  progress_->finish();
  if (status == kExitInterrupted) {
    comment_all(fmt::format("scan interrupted by the user after {} of {} triggers", rows_written, total));
    std::cerr << fmt::format("hexapod-scan: interrupted after {} of {} triggers; motion stopped\n", rows_written, total);
  }
  if (status == kExitDone)
    progress_->message(fmt::format("scan {} done: {} triggers in {:.1f} s", header.number, rows_written, seconds_since(scan_start)));
  return status;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "hexapod-scan: SPEC-style step scans of a hexapodd device.\n"
      "  ascan AXIS START END INTERVALS DWELL            absolute, one axis\n"
      "  dscan AXIS START END INTERVALS DWELL            relative; returns to the start\n"
      "  a2scan AXIS1 S1 E1 AXIS2 S2 E2 INTERVALS DWELL  two axes together\n"
      "  d2scan AXIS1 S1 E1 AXIS2 S2 E2 INTERVALS DWELL  relative a2scan\n"
      "  mesh AXIS1 S1 E1 N1 AXIS2 S2 E2 N2 DWELL [snake] AXIS1 inner, AXIS2 outer\n"
      "  lscan FILE DWELL                                the points of a list file\n"
      "  fly AXIS START END INTERVALS TIME               fly scan: INTERVALS+1 triggers, one every TIME s\n"
      "  fly2 AXIS1 S1 E1 AXIS2 S2 E2 INTERVALS TIME     two axes flown along one line\n"
      "  fmesh AXIS1 S1 E1 N1 AXIS2 S2 E2 N2 TIME [snake] AXIS1 flown at each of AXIS2's N2+1 steps\n"
      "Axes: x y z (mm), theta phi psi (deg). DWELL and TIME in seconds."};
  Options options;
  std::string attrs_text;
  app.add_option("--host", options.host, "hexapodd host")->capture_default_str();
  app.add_option("--port", options.port, "hexapodd port")->capture_default_str()->check(CLI::Range(1, 65535));
  app.add_option("--device", options.device, "device name (default: the daemon's only device)");
  app.add_option("-o,--output", options.outputs, "data file, .spec/.dat (SPEC) or .csv; repeat for several")
      ->allow_extra_args(false);
  app.add_option("--settle", options.settle_s, "s to wait after each move before reading")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  app.add_option("--attrs", attrs_text, "comma-separated attributes read at each point (default x,y,z,theta,phi,psi,leg_lengths)");
  app.add_flag("-n,--dry-run", options.dry_run, "check every point with CheckMove, print the plan and its duration; move nothing");
  app.add_flag("--no-check", options.no_check, "skip checking every point before the first move (a refused point still stops the scan)");
  app.add_option("--move-timeout", options.move_timeout_s, "s a move may take before the scan stops it")
      ->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--sample-period", options.sample_period_s, "s between readings during the dwell")
      ->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--timeout", options.request_timeout_s, "s to wait for each reply of the daemon")
      ->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--progress", options.progress, "auto (a bar on a terminal, lines otherwise), bar, lines, none")
      ->capture_default_str()->check(CLI::IsMember({"auto", "bar", "lines", "none"}));
  app.add_option("-f,--scan-file", options.scan_file, "JSON scan file (one scan, or {\"scans\":[...]} run in order)");
  std::string token;
  app.add_option("--token", token, "log in with this token right after connecting (default: the environment variable HEXAPOD_TOKEN)");
  app.add_flag("--lock", options.lock,
               "lock the device from before the first move to the end of the scans: other clients cannot move it (they can Stop)");
  app.add_option("--raw", options.raw_file, "fly scans: the recorder's rows of every flown line to this CSV file");
  app.add_option("scan", options.scan_words, "the scan: a kind and its arguments (see above)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : kExitUsage;
  }

  std::vector<ScanSpec> scans;
  if (!options.scan_file.empty()) {
    if (!options.scan_words.empty()) {
      std::cerr << "hexapod-scan: give a scan on the command line or --scan-file, not both\n";
      return kExitUsage;
    }
    auto file = load_scan_file(options.scan_file);
    if (!file) {
      std::cerr << "hexapod-scan: " << file.error().desc << "\n";
      return kExitUsage;
    }
    scans = file.value().scans;
    const ScanFileOptions& o = file.value().options;
    if (o.settle_s && app.count("--settle") == 0) options.settle_s = *o.settle_s;
    if (o.move_timeout_s && app.count("--move-timeout") == 0) options.move_timeout_s = *o.move_timeout_s;
    if (!o.attrs.empty() && attrs_text.empty()) options.attrs = o.attrs;
    if (options.outputs.empty()) options.outputs = o.outputs;
  } else {
    auto spec = parse_scan_words(options.scan_words, std::filesystem::current_path());
    if (!spec) {
      std::cerr << "hexapod-scan: " << spec.error().desc << "\n";
      return kExitUsage;
    }
    scans.push_back(spec.value());
  }
  if (!attrs_text.empty()) {
    options.attrs.clear();
    std::string item;
    for (char ch : attrs_text + ",") {
      if (ch == ',' || ch == ' ') {
        if (!item.empty()) options.attrs.push_back(item);
        item.clear();
      } else {
        item.push_back(ch);
      }
    }
    if (options.attrs.empty()) {
      std::cerr << "hexapod-scan: --attrs names no attribute\n";
      return kExitUsage;
    }
  }
  if (!options.raw_file.empty()) {
    if (data_format_of(options.raw_file) != DataFormat::csv) {
      std::cerr << "hexapod-scan: --raw " << options.raw_file << ": the recorder's rows are written as CSV: name it .csv\n";
      return kExitUsage;
    }
    if (std::none_of(scans.begin(), scans.end(), [](const ScanSpec& s) { return s.flown(); })) {
      std::cerr << "hexapod-scan: --raw holds the recorder's rows of fly scans (fly, fly2, fmesh); this run flies none\n";
      return kExitUsage;
    }
  }
  for (const auto& output : options.outputs)
    if (!data_format_of(output)) {
      std::cerr << "hexapod-scan: " << output << ": the format follows the extension: .spec or .dat (SPEC), .csv\n";
      return kExitUsage;
    }

  if (app.count("--token") && token.empty()) {
    std::cerr << "hexapod-scan: --token is empty\n";
    return kExitUsage;
  }
  options.credentials = credentials_from(app.count("--token") ? std::optional<std::string>(token) : std::nullopt);

  install_signal_handlers();
  Connection connection;
  if (auto connected = connection.connect(options.host, options.port, options.request_timeout_s); !connected) {
    std::cerr << "hexapod-scan: " << connected.error().desc << "\n";
    return kExitUsage;
  }
  Identity identity;
  if (options.credentials.given()) {
    auto logged_in = log_in(connection, options.credentials, options.request_timeout_s);
    if (!logged_in) {
      std::cerr << "hexapod-scan: " << logged_in.error().desc << ". Nothing was moved\n";
      return kExitUsage;
    }
    identity = logged_in.value();
  }
  connection.set_device(options.device);
  auto state = connection.request(Json{{"op", "state"}}, options.request_timeout_s);
  if (!state) {
    std::cerr << "hexapod-scan: " << state.error().reason << ": " << state.error().desc << "\n";
    return kExitUsage;
  }
  const std::string device = state.value().value("device", std::string());

  // The lock is taken before anything moves (and before any data file is touched):
  // refused, the scan has not begun. A dry run moves nothing and takes no lock.
  const bool locking = options.lock && !options.dry_run;
  if (locking) {
    auto locked = connection.lock(device, options.request_timeout_s);
    if (!locked) {
      const Error& refusal = locked.error();
      std::cerr << fmt::format("hexapod-scan: cannot lock {} for the scan: {}: {}. Nothing was moved\n", device,
                               refusal.reason, refusal.desc);
      const bool daemon_refused = refusal.reason != client_reason::kConnection && refusal.reason != client_reason::kTimeout;
      return daemon_refused ? kExitRefused : kExitFailed;
    }
  }
  if (!identity.user.empty() || locking)
    options.session_note = fmt::format("{}{}{}", identity.user.empty() ? "" : fmt::format("user {} ({})", identity.user, identity.role),
                                       !identity.user.empty() && locking ? ", " : "",
                                       locking ? fmt::format("{} locked for the scan", device) : "");

  std::vector<std::unique_ptr<ScanWriter>> writers;
  if (!options.dry_run) {
    const std::string comment = fmt::format("hexapod-scan: {} on {}:{}", device, options.host, options.port);
    for (const auto& output : options.outputs) {
      auto writer = open_scan_writer(output, comment);
      if (!writer) {
        std::cerr << "hexapod-scan: " << writer.error().desc << "\n";
        return kExitUsage;
      }
      writers.push_back(std::move(writer.value()));
    }
  }
  std::unique_ptr<RecorderWriter> raw;
  if (!options.dry_run && !options.raw_file.empty()) {
    auto opened = RecorderWriter::open(options.raw_file);
    if (!opened) {
      std::cerr << "hexapod-scan: " << opened.error().desc << "\n";
      return kExitUsage;
    }
    raw = std::move(opened.value());
  }
  Scanner scanner(connection, options, writers, raw.get());
  int status = kExitDone;
  for (const auto& spec : scans) {
    const int one = scanner.run(spec);
    if (one == kExitDone) continue;
    status = one;
    // A dry run checks every scan of a file; a real run stops at the first that fails.
    if (!(options.dry_run && one == kExitRefused)) break;
  }
  if (locking && connection.connected()) {
    // Ending the connection would release it too; unlocking says the scan is done.
    if (auto unlocked = connection.unlock(device, options.request_timeout_s); !unlocked)
      std::cerr << fmt::format("hexapod-scan: unlock {} failed: {}: {} (the lock ends with the connection, now)\n", device,
                               unlocked.error().reason, unlocked.error().desc);
  }
  return status;
}
