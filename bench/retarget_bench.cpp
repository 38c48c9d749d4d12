// Issue 26's figures end to end (a bench program, not a test): hexapodd as a process, on
// its built-in simulator and on galil-sim (both at wall-clock speed), driven by clients
// over the JSON protocol as per-axis motor clients drive it. docs/performance.md
// ("Per-axis writes: retarget latency, the merge window, grouped writes") has the figures
// and what each one means.
//
//  1. Retarget latency: the same z move twice, once undisturbed (the reference) and once
//     with a write of z at mid-move; from that write to the first recorder row whose pose
//     differs from the reference's at the same time into the move (both runs aligned on
//     their plan's start) by more than one axis resolution on some axis. Also to the
//     first row whose reference pose (the plan's, the commanded path) so differs.
//  2. The merge window's cost to a lone write: from a write of z at rest to the drive's
//     commanded legs starting to change (the plan's start in the recorder) and to the
//     first recorded pose change of more than a resolution; with --peer, the same on a
//     build from before the merge window (its hexapodd and galil-sim), rep by rep in turn.
//  3. A grouped write, x then y 2 ms later from a second client, against one MoveTo of
//     both: from the first write to State ON.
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

// The moves (mm): z from 0 to kZTarget, retargeted at mid-move to kZRetarget; a lone
// write of z by kLoneStep; a group of x and y to kGroupTarget.
constexpr double kZTarget = 1.0;
constexpr double kZRetarget = 0.6;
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

// One recorded move: its rows, its plan's start and the write, on the drive's clock.
struct RecordedMove {
  std::vector<Row> rows;
  double plan_start = std::nan("");  // s, drive clock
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
  m.plan_start = plan_start_of(m.rows);
  return m;
}

// The first row of `run` from its plan's start on whose pose (or reference) differs from
// `reference`'s at the same time into the move by more than a resolution; its time.
std::optional<double> departure(const RecordedMove& run, const RecordedMove& reference, bool commanded) {
  for (const Row& r : run.rows) {
    if (r.time < run.plan_start) continue;
    const Pose6 expected = pose_into_move(reference.rows, reference.plan_start, r.time - run.plan_start, commanded);
    if (differs(commanded ? r.set : r.pose, expected, kResolution)) return r.time;
  }
  return std::nullopt;
}

// The largest difference (in resolutions) between two undisturbed runs, row by row.
double run_to_run_resolutions(const RecordedMove& a, const RecordedMove& b) {
  double worst = 0;
  for (const Row& r : a.rows) {
    if (r.time < a.plan_start) continue;
    worst = std::max(worst, difference_in_resolutions(r.pose, pose_into_move(b.rows, b.plan_start, r.time - a.plan_start, false),
                                                      kResolution));
  }
  return worst;
}

struct RetargetFigures {
  Stats pose, commanded, reply;
  double run_to_run = 0;      // resolutions, between the two undisturbed runs
  double final_error = 0;     // resolutions, the largest at the new target
  double undisturbed_s = 0;   // the reference's plan duration
  int early = 0;              // runs that departed before the write (noise)
  int refused = 0, missing = 0;
  std::string reply_text;
};

RetargetFigures measure_retarget(Rig& rig, int repetitions) {
  RetargetFigures f;
  // A move out and back first: the first move after start-up takes up every leg's
  // backlash from an unknown place in it (a longer start), every later one from the
  // same place, as the return left it.
  rig.move_to({{"z", kZTarget}});
  rig.move_to({{"z", 0.0}});
  const RecordedMove first = recorded_write(rig, "z", kZTarget);
  rig.move_to({{"z", 0.0}});
  const RecordedMove reference = recorded_write(rig, "z", kZTarget);
  rig.move_to({{"z", 0.0}});
  f.run_to_run = run_to_run_resolutions(reference, first);
  for (auto it = reference.rows.rbegin(); it != reference.rows.rend(); ++it)
    if (it->plan_time) {
      f.undisturbed_s = *it->plan_time;
      break;
    }
  const double start_delay = reference.plan_start - reference.write;  // s, write to plan start
  for (int k = 0; k < repetitions; ++k) {
    RecordedMove run;
    rig.record_afresh();
    sleep_s(0.02);
    const double sent_first = wall_now();
    rig.ask(Rig::write_request("z", kZTarget));
    // Mid-move, a little earlier or later each time so that the write falls at every
    // phase of the estimate period.
    sleep_s(sent_first + start_delay + f.undisturbed_s * (0.45 + 0.01 * k) - wall_now());
    const double offset = rig.wall_minus_drive();
    const double sent = wall_now();
    run.reply = rig.ask(Rig::write_request("z", kZRetarget));
    const double replied = wall_now();
    rig.wait_at_rest();
    run.write = sent - offset;
    run.rows = rig.rows_since(sent_first - offset - 0.05);
    run.plan_start = plan_start_of(run.rows);
    if (!run.reply.value("ok", false)) {
      ++f.refused;
      f.reply_text = run.reply.dump();
    } else {
      f.reply.add(replied - sent);
      if (run.reply.contains("result")) f.reply_text = run.reply["result"].dump();
      const auto pose_left = departure(run, reference, false), set_left = departure(run, reference, true);
      if (!pose_left || !set_left) ++f.missing;
      if (pose_left && *pose_left < run.write) ++f.early;
      if (pose_left) f.pose.add(*pose_left - run.write);
      if (set_left) f.commanded.add(*set_left - run.write);
      if (const auto end = rig.position()) {
        Pose6 target = {0, 0, kZRetarget, 0, 0, 0};
        for (std::size_t a : {0, 1, 3, 4, 5}) target[a] = (*end)[a];  // the other axes as they stand
        f.final_error = std::max(f.final_error, difference_in_resolutions(*end, target, kResolution));
      }
    }
    rig.move_to({{"z", 0.0}});
  }
  return f;
}

struct LoneFigures {
  Stats to_plan, to_pose, reply;
  int failed = 0;
};

// A lone write of z at rest, to `z`: to the plan's start, and to the first recorded
// pose change. Each goes on in the direction of the move before, so that no leg's
// backlash is taken up first (it would delay the pose change alike on every build).
void measure_lone_write(Rig& rig, double z, LoneFigures& f) {
  const RecordedMove m = recorded_write(rig, "z", z);
  if (!m.reply.value("ok", false) || std::isnan(m.plan_start)) {
    ++f.failed;
    return;
  }
  f.reply.add(m.reply_s);
  f.to_plan.add(m.plan_start - m.write);
  std::optional<Pose6> rest;
  for (const Row& r : m.rows) {
    if (r.time < m.write) {
      rest = r.pose;
      continue;
    }
    if (!rest) rest = r.pose;
    if (differs(r.pose, *rest, kResolution)) {
      f.to_pose.add(r.time - m.write);
      return;
    }
  }
}

struct GroupFigures {
  Stats grouped, move_to, gap;
  int grouped_plans_max = 0;       // plans the recorder shows per grouped write (1: one move)
  double grouped_final_error = 0;  // resolutions, x and y against the group's target
  int failed = 0;
  std::string second_reply;
};

void measure_group(Rig& rig, int repetitions, GroupFigures& f) {
  const json home = {{"x", 0.0}, {"y", 0.0}};
  for (int k = 0; k < repetitions; ++k) {
    // x from one client, y 2 ms later from another: the two motors of a group.
    rig.record_afresh();
    sleep_s(0.02);
    const double offset = rig.wall_minus_drive();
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
    if (!x_reply || !y_reply || !yr.is_object() || !yr.value("ok", false)) {
      ++f.failed;
      f.second_reply = y_reply.value_or("no reply");
    } else {
      f.grouped.add(end - t0);
      f.grouped_plans_max = std::max(f.grouped_plans_max, plans_in(rig.rows_since(t0 - offset - 0.05)));
      if (const auto p = rig.position())
        f.grouped_final_error =
            std::max({f.grouped_final_error, std::abs((*p)[0] - kGroupTarget) / kResolution[0],
                      std::abs((*p)[1] - kGroupTarget) / kResolution[1]});
    }
    rig.move_to(home);
    // One MoveTo of both.
    const double m0 = wall_now();
    const json r = rig.command("MoveTo", {{"x", kGroupTarget}, {"y", kGroupTarget}});
    const double m_end = rig.wait_at_rest();
    if (r.value("ok", false)) f.move_to.add(m_end - m0);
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

    const RetargetFigures rf = measure_retarget(rig, repetitions);
    std::printf("### %s\n\n", name.c_str());
    std::printf("retarget: z 0 -> %.1f mm (undisturbed plan %.3f s), z = %.1f written at mid-move, %d times; "
                "two undisturbed runs differ by at most %.2f resolutions; load average %s\n\n",
                kZTarget, rf.undisturbed_s, kZRetarget, repetitions, rf.run_to_run, load_average().c_str());
    std::printf("| from the write to | min / median / worst (ms) |\n|---|---|\n");
    std::printf("| its reply | %s |\n", rf.reply.ms().c_str());
    std::printf("| the commanded path (the plan's reference) leaving the old path by > 1 resolution | %s |\n",
                rf.commanded.ms().c_str());
    std::printf("| the recorded pose leaving the old path by > 1 resolution | %s |\n\n", rf.pose.ms().c_str());
    std::printf("refused %d, no departure found %d, departed before the write %d; at the new target within %.2f "
                "resolutions; reply %s\n\n",
                rf.refused, rf.missing, rf.early, rf.final_error, rf.reply_text.c_str());
    all_ok = all_ok && rf.refused == 0 && rf.missing == 0 && rf.early == 0;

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
    std::printf("| build | write to reply (ms) | write to the plan's start: commanded legs change (ms) | write to the "
                "first pose change > 1 resolution (ms) | failed |\n|---|---|---|---|---|\n");
    for (const auto& [label, f] : lone)
      std::printf("| %s | %s | %s | %s | %d |\n", label.c_str(), f.reply.ms().c_str(), f.to_plan.ms().c_str(),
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
    std::printf("grouped: %d refused (last: %s), at most %d plan(s) per grouped write, at the target within %.2f "
                "resolutions\n\n",
                gf.failed, gf.second_reply.c_str(), gf.grouped_plans_max, gf.grouped_final_error);
    all_ok = all_ok && gf.failed == 0 && gf.grouped_plans_max == 1;
  }
  std::printf("load average at the end: %s\n", load_average().c_str());
  return all_ok ? 0 : 1;
}
