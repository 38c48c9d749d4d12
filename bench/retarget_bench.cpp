// Issue 26's figures end to end (a bench program, not a test): hexapodd as a process, on
// its built-in simulator and on galil-sim (both at wall-clock speed), driven by clients
// over the JSON protocol as per-axis motor clients drive it. docs/performance.md
// ("Per-axis writes: retarget latency, the merge window, grouped writes") has the figures
// and what each one means.
//
//  1. Retarget latency: the same z move twice, once undisturbed (the reference) and once
//     with a write of z (then, of x) at mid-move; from that write to the first recorder
//     row whose z or written axis differs from the reference's at the same time into
//     the move (the runs aligned where z passes 0.1 mm) by more than its resolution.
//     Also to the first row whose reference (the plan's, the commanded path) so differs.
//  2. The merge window's cost to a lone write: from a write of z at rest to the first
//     leg encoder count the drive moves, and to the first recorded change of z by more
//     than its resolution; with --peer, the same on a build from before the merge window
//     (its hexapodd and galil-sim, running beside this one), rep by rep in turn.
//  3. A grouped write, x then y 2 ms later from a second client, against one MoveTo of
//     both: from the first write to State ON (polled every millisecond).
//
//   retarget_bench [--drives sim,galil] [--repetitions 10] [--group-repetitions 5]
//                  [--peer BUILD_DIR]
#include <CLI/CLI.hpp>

#include <cstdio>
#include <map>

#include "bench_support.hpp"
#include "retarget_rig.hpp"

using namespace hexapod::bench;

namespace {

const Pose6 kResolution = axis_resolutions(HEXAPOD_SOURCE_DIR "/config/m3.json");

// The moves (mm): z from 0 to kZTarget, retargeted at mid-move to kZRetarget (or x to
// kOtherAxisRetarget); lone writes of z up by kLoneStep; a group of x and y to
// kGroupTarget, the second write kGroupGap_s after the first.
constexpr double kZTarget = 1.0;
constexpr double kZRetarget = 0.6;
constexpr double kOtherAxisRetarget = 0.2;  // x
constexpr double kLoneStep = 0.05;
constexpr double kGroupTarget = 0.2;
constexpr double kGroupGap_s = 0.002;

struct Stats {
  std::vector<double> values;
  void add(double v) {
    if (!std::isnan(v)) values.push_back(v);
  }
  double median() const {
    std::vector<double> s = values;
    std::sort(s.begin(), s.end());
    return percentile_of(s, 0.5);
  }
  double worst() const { return values.empty() ? 0 : *std::max_element(values.begin(), values.end()); }
  double best() const { return values.empty() ? 0 : *std::min_element(values.begin(), values.end()); }
  std::string ms() const {
    char buf[96];
    if (values.empty()) return "-";
    std::snprintf(buf, sizeof buf, "%.1f / %.1f / %.1f", best() * 1e3, median() * 1e3, worst() * 1e3);
    return buf;
  }
};

// Two runs of the z move are aligned on the moment z passes kAlignZ (mm), interpolated
// between rows: early in the move (about 0.42 s into its 1.64 s), well before any
// retarget, so both runs are undisturbed there. (The recorder's plan_time is not used:
// on galil-sim, with the daemon from before issue 26, time - plan_time was seen to move
// by 5.6 ms between a plan's first rows and its later ones, and 1 ms at 0.94 mm/s is a
// resolution of z.)
constexpr double kAlignZ = 0.1;

// One recorded move: its rows, its alignment and the write, on the drive's clock.
struct RecordedMove {
  std::vector<Row> rows;
  double aligned = std::nan("");     // s, drive clock: z passes kAlignZ (z moves only)
  double write = std::nan("");       // s, drive clock: when the client sent the write
  double reply_s = std::nan("");     // s from sending the write to its reply
  json reply;
};

// Writes `attr` = `value` at rest, recording; waits for the end of the move.
RecordedMove recorded_write(Rig& rig, const std::string& attr, double value) {
  RecordedMove m;
  rig.record_afresh();
  sleep_s(0.02);  // some rows at rest before the write
  const double offset = rig.wall_minus_drive();
  const double sent = wall_now();
  m.reply = rig.ask(Rig::write_request(attr, value));
  m.reply_s = wall_now() - sent;
  rig.wait_at_rest();
  m.write = sent - offset;
  m.rows = rig.rows_since(m.write - 0.05);
  m.aligned = z_crossing(m.rows, kAlignZ, m.write);
  return m;
}

// The first row of `run` from its alignment on whose pose (or reference) differs from
// `reference`'s at the same time into the move by more than a resolution on one of the
// `compared` axes (z, the moving one, and the written one); its time. The other four are
// not compared: on the simulator the estimate of the angular axes from 0.1 um encoder
// counts steps by about 0.2 urad, and two undisturbed runs differ by up to 0.54 urad in
// psi, over its 0.5 urad resolution: they would signal departures that are quantisation.
std::optional<double> departure(const RecordedMove& run, const RecordedMove& reference, bool commanded,
                                const std::array<bool, 6>& compared) {
  for (const Row& r : run.rows) {
    if (r.time < run.aligned) continue;
    const Pose6 expected = pose_into_move(reference.rows, reference.aligned, r.time - run.aligned, commanded);
    const Pose6& seen = commanded ? r.set : r.pose;
    for (std::size_t i = 0; i < 6; ++i)
      if (compared[i] && std::abs(seen[i] - expected[i]) > kResolution[i]) return r.time;
  }
  return std::nullopt;
}

// When the braking began and how hard, from z's departure: z's distance from the
// reference grows as a(t - t0)^2/2 at a constant deceleration, so its square root is a
// line in t; fitted by least squares over the rows where it is 1 to 30 um (30 um is
// reached 0.17 s in, well inside the 0.45 s the brake from 0.94 mm/s lasts). t0 (drive
// clock) and a (mm/s^2); nothing when fewer than 5 rows are that far.
struct BrakeFit {
  double began = 0;         // s, drive clock
  double deceleration = 0;  // mm/s^2, of z
};
std::optional<BrakeFit> fit_brake(const RecordedMove& run, const RecordedMove& reference) {
  double n = 0, st = 0, sy = 0, stt = 0, sty = 0;
  for (const Row& r : run.rows) {
    if (r.time < run.write) continue;
    const double off = std::abs(r.pose[2] - pose_into_move(reference.rows, reference.aligned, r.time - run.aligned, false)[2]);
    if (off > 0.030) break;
    if (off < 0.001) continue;
    const double t = r.time - run.write, y = std::sqrt(off);
    n += 1, st += t, sy += y, stt += t * t, sty += t * y;
  }
  const double det = n * stt - st * st;
  if (n < 5 || det <= 0) return std::nullopt;
  const double slope = (n * sty - st * sy) / det, intercept = (sy - slope * st) / n;
  if (slope <= 0) return std::nullopt;
  return BrakeFit{run.write - intercept / slope, 2 * slope * slope};
}

// Per axis, the largest difference (in resolutions) between two undisturbed runs, row
// by row at the same time into the move, from the alignment to the end of the plan (the
// rest after it is each run's own, within the static thresholds).
Pose6 run_to_run_resolutions(const RecordedMove& a, const RecordedMove& b, int& rows) {
  Pose6 worst{};
  rows = 0;
  for (const Row& r : a.rows) {
    if (r.time < a.aligned || !r.plan_time) continue;
    ++rows;
    const Pose6 other = pose_into_move(b.rows, b.aligned, r.time - a.aligned, false);
    for (std::size_t i = 0; i < 6; ++i) worst[i] = std::max(worst[i], std::abs(r.pose[i] - other[i]) / kResolution[i]);
  }
  return worst;
}

// The undisturbed z move, twice: the reference, and how far two runs differ.
struct Undisturbed {
  RecordedMove reference;
  Pose6 run_to_run{};       // resolutions per axis, the largest difference between the two runs
  double duration_s = 0;    // the reference's plan
  double align_delay_s = 0; // from the write to the alignment (z passing kAlignZ)
  int compared_rows = 0;    // rows of the reference compared with the other run
  int runs = 0;             // undisturbed runs made
  bool agreed = false;      // the last two agree (kAgreement)
};

// Two undisturbed runs agree when z and x (the axes a departure is looked for on) differ
// by at most half a resolution. Under a heavy load the simulator has been seen to run a
// move 1.7 um off its own repeat (with some estimates missing): then one more run, up to
// kUndisturbedRuns in all, and the reference is the later of the first pair that agrees.
constexpr int kUndisturbedRuns = 4;
constexpr double kAgreement = 0.5;  // resolutions

Undisturbed measure_undisturbed(Rig& rig) {
  Undisturbed u;
  // A move out and back first: the first move after start-up takes up every leg's
  // backlash from an unknown place in it (a longer start), every later one from the
  // same place, as the return left it.
  rig.move_to({{"z", kZTarget}});
  rig.move_to({{"z", 0.0}});
  RecordedMove before = recorded_write(rig, "z", kZTarget);
  rig.move_to({{"z", 0.0}});
  for (u.runs = 2; u.runs <= kUndisturbedRuns; ++u.runs) {
    u.reference = recorded_write(rig, "z", kZTarget);
    rig.move_to({{"z", 0.0}});
    u.run_to_run = run_to_run_resolutions(u.reference, before, u.compared_rows);
    u.agreed = u.run_to_run[0] <= kAgreement && u.run_to_run[2] <= kAgreement;
    if (u.agreed) break;
    before = u.reference;
  }
  u.runs = std::min(u.runs, kUndisturbedRuns);
  for (auto it = u.reference.rows.rbegin(); it != u.reference.rows.rend(); ++it)
    if (it->plan_time) {
      u.duration_s = *it->plan_time;
      break;
    }
  u.align_delay_s = u.reference.aligned - u.reference.write;
  return u;
}

struct RetargetFigures {
  Stats pose, commanded, reply;
  Stats brake_began, deceleration;  // s from the write, mm/s^2 (z), fitted
  double final_error = 0;     // resolutions, the largest at the new target
  int early = 0;              // runs that departed before the write (noise)
  int refused = 0, missing = 0;
  std::string reply_text, status_text;  // the last retarget's reply, and Status right after it
};

// The z move again, with `axis` = `value` written at mid-move, `repetitions` times.
RetargetFigures measure_retarget(Rig& rig, const Undisturbed& u, const std::string& axis, double value,
                                 int repetitions) {
  RetargetFigures f;
  const std::size_t written = static_cast<std::size_t>(
      std::find_if(std::begin(kAxisNames), std::end(kAxisNames), [&](const char* a) { return axis == a; }) -
      std::begin(kAxisNames));
  for (int k = 0; k < repetitions; ++k) {
    RecordedMove run;
    const std::optional<Pose6> start = rig.position();
    rig.record_afresh();
    sleep_s(0.02);
    const double sent_first = wall_now();
    rig.ask(Rig::write_request("z", kZTarget));
    // Mid-move (the alignment is about a quarter in), a little later each time so that
    // the write falls at every phase of the estimate period.
    sleep_s(sent_first + u.align_delay_s + u.duration_s * (0.2 + 0.005 * k) - wall_now());
    const double offset = rig.wall_minus_drive();
    const double sent = wall_now();
    run.reply = rig.ask(Rig::write_request(axis, value));
    const double replied = wall_now();
    const json status = rig.read_value("Status");
    if (status.is_string()) f.status_text = status.get<std::string>();
    rig.wait_at_rest();
    run.write = sent - offset;
    run.rows = rig.rows_since(sent_first - offset - 0.05);
    run.aligned = z_crossing(run.rows, kAlignZ, sent_first - offset);
    if (!run.reply.value("ok", false)) {
      ++f.refused;
      f.reply_text = run.reply.dump();
    } else {
      f.reply.add(replied - sent);
      f.reply_text = run.reply.dump();
      std::array<bool, 6> compared{};
      compared[2] = compared[written] = true;
      const auto pose_left = departure(run, u.reference, false, compared),
                 set_left = departure(run, u.reference, true, compared);
      if (!pose_left || !set_left) ++f.missing;
      // A run whose path left the reference's before the write was disturbed by something
      // else (the load): counted, and not timed.
      const bool disturbed = pose_left && *pose_left < run.write;
      if (disturbed) ++f.early;
      if (pose_left && !disturbed) f.pose.add(*pose_left - run.write);
      if (set_left && !disturbed) f.commanded.add(*set_left - run.write);
      if (const auto brake = fit_brake(run, u.reference); brake && !disturbed) {
        f.brake_began.add(brake->began - run.write);
        f.deceleration.add(brake->deceleration);
      }
      // The new target: the move's (z) with the written axis replaced.
      const auto end = rig.position();
      if (start && end) {
        Pose6 target = *start;
        target[2] = kZTarget;
        target[written] = value;
        f.final_error = std::max(f.final_error, difference_in_resolutions(*end, target, kResolution));
      }
    }
    // Back as the reference came back: the written axis first, then z down alone, so
    // that every leg's last motion before the next run is the same as the reference's
    // (each leg's place in its backlash, and so the next run's start, are then the same).
    if (axis != "z") rig.move_to({{axis, 0.0}});
    rig.move_to({{"z", 0.0}});
  }
  return f;
}

void print_retarget(const std::string& what, const RetargetFigures& f, int repetitions) {
  std::printf("%s, %d times; load average %s\n\n", what.c_str(), repetitions, first_line_of("/proc/loadavg").c_str());
  std::printf("| from the write to | min / median / worst (ms) |\n|---|---|\n");
  std::printf("| its reply | %s |\n", f.reply.ms().c_str());
  std::printf("| the commanded path (the plan's reference) leaving the old path by > 1 resolution of z or the "
              "written axis | %s |\n",
              f.commanded.ms().c_str());
  std::printf("| the recorded pose leaving the old path by > 1 resolution of z or the written axis | %s |\n",
              f.pose.ms().c_str());
  std::printf("| the braking's start, fitted to z's departure (1 to 30 um off) | %s |\n\n", f.brake_began.ms().c_str());
  std::printf("fitted deceleration of z: median %.2f mm/s^2 (%zu fits)\n\n", f.deceleration.median(),
              f.deceleration.values.size());
  std::printf("refused %d, no departure found %d, departed before the write (not timed) %d; at the new target within %.2f "
              "resolutions (largest axis); last reply %s, Status then: %s\n\n",
              f.refused, f.missing, f.early, f.final_error, f.reply_text.c_str(), f.status_text.c_str());
}

struct LoneFigures {
  Stats to_legs, to_pose, reply;
  int failed = 0;
};

// A lone write of z at rest, to `z`: to the first leg motion, and to the first recorded
// change of z by more than its resolution. Each goes on in the direction of the move before, so that no leg's
// backlash is taken up first (it would delay the pose change alike on every build).
void measure_lone_write(Rig& rig, double z, LoneFigures& f) {
  const RecordedMove m = recorded_write(rig, "z", z);
  const double legs_moved = first_leg_motion(m.rows, m.write);
  if (!m.reply.value("ok", false) || std::isnan(legs_moved)) {
    ++f.failed;
    return;
  }
  f.reply.add(m.reply_s);
  f.to_legs.add(legs_moved - m.write);
  // z alone, the written axis: at rest the estimate of the angular axes wanders by up to
  // 0.4 urad on the simulator, near their 0.5 urad resolution, and z does not move.
  std::optional<double> rest;
  for (const Row& r : m.rows) {
    if (r.time < m.write || !rest) {
      rest = r.pose[2];
      if (r.time < m.write) continue;
    }
    if (std::abs(r.pose[2] - *rest) > kResolution[2]) {
      f.to_pose.add(r.time - m.write);
      return;
    }
  }
}

struct GroupFigures {
  Stats grouped, move_to, gap;
  int grouped_retargets = 0;       // moves the `move` attribute says were retargeted (0: y joined)
  int grouped_corrections = 0, move_to_corrections = 0;  // static corrections after the moves, all runs
  double grouped_off_line = 0;     // resolutions, the largest distance from the line start -> target
  double move_to_off_line = 0;     // the same for MoveTo
  double grouped_final_error = 0;  // resolutions, x and y against the group's target
  int failed = 0;
  std::string second_reply;
};

// From `start`, the target with x and y at kGroupTarget.
Pose6 group_target(Pose6 start) {
  start[0] = start[1] = kGroupTarget;
  return start;
}

void measure_group(Rig& rig, int repetitions, GroupFigures& f) {
  const json home = {{"x", 0.0}, {"y", 0.0}};
  for (int k = 0; k < repetitions; ++k) {
    // x from one client, y 2 ms later from another: the two motors of a group.
    const std::optional<Pose6> start = rig.position();
    rig.record_afresh();
    sleep_s(0.02);
    double offset = rig.wall_minus_drive();
    const double t0 = wall_now();
    rig.writer.send_line(Rig::write_request("x", kGroupTarget).dump());
    sleep_s(t0 + kGroupGap_s - wall_now());
    const double t1 = wall_now();
    rig.second.send_line(Rig::write_request("y", kGroupTarget).dump());
    const auto x_reply = rig.writer.read_line(std::chrono::milliseconds(5000));
    const auto y_reply = rig.second.read_line(std::chrono::milliseconds(5000));
    const double end = rig.wait_at_rest();
    f.gap.add(t1 - t0);
    const json yr = y_reply ? json::parse(*y_reply, nullptr, false) : json();
    if (!start || !x_reply || !y_reply || !yr.is_object() || !yr.value("ok", false)) {
      ++f.failed;
      f.second_reply = y_reply.value_or("no reply");
    } else {
      f.grouped.add(end - t0);
      const json move = rig.read_value("move");
      if (move.value("retargets", 0) > 0) ++f.grouped_retargets;
      f.grouped_corrections += move.value("corrections", 0);
      f.grouped_off_line = std::max(f.grouped_off_line, largest_off_line(rig.rows_since(t0 - offset), t0 - offset, *start,
                                                                         group_target(*start), kResolution));
      if (const auto p = rig.position())
        f.grouped_final_error =
            std::max({f.grouped_final_error, std::abs((*p)[0] - kGroupTarget) / kResolution[0],
                      std::abs((*p)[1] - kGroupTarget) / kResolution[1]});
    }
    rig.move_to(home);
    // One MoveTo of both.
    const std::optional<Pose6> from = rig.position();
    rig.record_afresh();
    sleep_s(0.02);
    offset = rig.wall_minus_drive();
    const double m0 = wall_now();
    const json r = rig.command("MoveTo", {{"x", kGroupTarget}, {"y", kGroupTarget}});
    const double m_end = rig.wait_at_rest();
    if (r.value("ok", false) && from) {
      f.move_to.add(m_end - m0);
      f.move_to_corrections += rig.read_value("move").value("corrections", 0);
      f.move_to_off_line = std::max(f.move_to_off_line, largest_off_line(rig.rows_since(m0 - offset), m0 - offset, *from,
                                                                         group_target(*from), kResolution));
    }
    rig.move_to(home);
  }
}

std::string load_average() { return first_line_of("/proc/loadavg"); }

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"retarget_bench: issue 26's retarget latency, merge-window cost and grouped writes, end to end"};
  std::vector<std::string> drives = {"sim", "galil"};
  int repetitions = 10, group_repetitions = 5;
  std::string peer_dir;
  app.add_option("--drives", drives, "sim, galil or both")->delimiter(',');
  app.add_option("--repetitions", repetitions, "retargets and lone writes per drive");
  app.add_option("--group-repetitions", group_repetitions, "grouped writes (and MoveTos) per drive");
  app.add_option("--peer", peer_dir, "a build directory from before the merge window: lone writes on it too");
  CLI11_PARSE(app, argc, argv);

  const Build ours{"this build", HEXAPOD_BINARY_DIR "/server/hexapodd", HEXAPOD_BINARY_DIR "/sim/galil-sim"};
  const Build peer{"peer " + peer_dir, peer_dir + "/server/hexapodd", peer_dir + "/sim/galil-sim"};
  std::printf("## retarget_bench, %s, load average at start: %s\n\n", ours.hexapodd.c_str(), load_average().c_str());
  bool all_ok = true;
  for (const std::string& drive : drives) {
    const bool galil = drive == "galil";
    const std::string name = galil ? "galil-sim" : "built-in simulator";
    Rig rig;
    std::string error;
    if (!rig.start(ours, galil, hexapod::test::scratch_dir("retarget_bench_" + drive), error)) {
      std::fprintf(stderr, "%s\n", error.c_str());
      return 1;
    }
    sleep_s(1.0);  // the estimate rate settles

    const Undisturbed u = measure_undisturbed(rig);
    std::printf("### %s\n\n", name.c_str());
    const Pose6& d = u.run_to_run;
    std::printf("undisturbed: z 0 -> %.1f mm, plan %.3f s, z passing 0.1 mm %.1f ms after the write; two runs differ by at "
                "most %.2f %.2f %.2f / %.2f %.2f %.2f resolutions (x y z / theta phi psi) over %d rows (%d runs, the last "
                "two %s)\n\n",
                kZTarget, u.duration_s, u.align_delay_s * 1e3, d[0], d[1], d[2], d[3], d[4], d[5], u.compared_rows,
                u.runs, u.agreed ? "agree" : "DO NOT agree");
    char what[160];
    std::snprintf(what, sizeof what, "retarget of the moving axis: z = %.1f written at mid-move", kZRetarget);
    const RetargetFigures same = measure_retarget(rig, u, "z", kZRetarget, repetitions);
    print_retarget(what, same, repetitions);
    std::snprintf(what, sizeof what, "retarget of another axis: x = %.1f written at mid-move", kOtherAxisRetarget);
    const int other_repetitions = std::max(1, repetitions / 2);
    const RetargetFigures other = measure_retarget(rig, u, "x", kOtherAxisRetarget, other_repetitions);
    print_retarget(what, other, other_repetitions);
    all_ok = all_ok && u.agreed;
    for (const RetargetFigures* f : {&same, &other})
      all_ok = all_ok && f->refused == 0 && f->missing == 0 && f->early == 0;

    // Lone writes, rep by rep in turn with the peer build when there is one.
    std::map<std::string, LoneFigures> lone;
    std::unique_ptr<Rig> peer_rig;
    if (!peer_dir.empty()) {
      peer_rig = std::make_unique<Rig>();
      if (!peer_rig->start(peer, galil, hexapod::test::scratch_dir("retarget_bench_peer_" + drive), error)) {
        std::fprintf(stderr, "%s\n", error.c_str());
        return 1;
      }
      sleep_s(1.0);
    }
    // A staircase up in z from a first step that is not counted (it takes up the lash).
    rig.move_to({{"z", kLoneStep}});
    if (peer_rig) peer_rig->move_to({{"z", kLoneStep}});
    for (int k = 0; k < repetitions; ++k) {
      const double z = kLoneStep * (k + 2);
      measure_lone_write(rig, z, lone[ours.label]);
      if (peer_rig) measure_lone_write(*peer_rig, z, lone[peer.label]);
    }
    peer_rig.reset();
    rig.move_to({{"z", 0.0}});
    std::printf("lone write: z up by %.2f mm from rest, %d times; load average %s\n\n", kLoneStep, repetitions,
                load_average().c_str());
    std::printf("| build | write to reply (ms) | write to the first leg motion, 1 encoder count (ms) | write to the "
                "first change of z > 1 resolution (ms) | failed |\n|---|---|---|---|---|\n");
    for (const auto& [label, f] : lone)
      std::printf("| %s | %s | %s | %s | %d |\n", label.c_str(), f.reply.ms().c_str(), f.to_legs.ms().c_str(),
                  f.to_pose.ms().c_str(), f.failed);
    std::printf("\n(min / median / worst)\n\n");

    GroupFigures gf;
    measure_group(rig, group_repetitions, gf);
    std::printf("grouped write: x = %.1f, then y = %.1f mm from a second client %.1f ms later (measured: %s ms), "
                "against MoveTo of both, %d times each; load average %s\n\n",
                kGroupTarget, kGroupTarget, kGroupGap_s * 1e3, gf.gap.ms().c_str(), group_repetitions,
                load_average().c_str());
    std::printf("| what | first write to State ON: min / median / worst (ms) |\n|---|---|\n");
    std::printf("| x, y 2 ms apart | %s |\n| MoveTo x, y | %s |\n\n", gf.grouped.ms().c_str(), gf.move_to.ms().c_str());
    std::printf("grouped: %d refused (last: %s), %d retargeted (0: y joined x's move), every recorded pose within "
                "%.2f resolutions of the straight line (MoveTo: %.2f), at the target within %.2f resolutions; static "
                "corrections after the moves: %d grouped, %d MoveTo\n\n",
                gf.failed, gf.second_reply.c_str(), gf.grouped_retargets, gf.grouped_off_line, gf.move_to_off_line,
                gf.grouped_final_error, gf.grouped_corrections, gf.move_to_corrections);
    all_ok = all_ok && gf.failed == 0 && gf.grouped_retargets == 0;
  }
  std::printf("load average at the end: %s\n", load_average().c_str());
  return all_ok ? 0 : 1;
}
