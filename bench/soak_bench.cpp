// Fault soak (a bench program, not a test; it runs for minutes): hexapodd driving the
// Galil emulator through hundreds of random moves while, at random, a move is stopped
// or aborted, a leg fault is injected into the emulated hexapod, the controller drops
// the daemon's connection, or the daemon is killed (SIGKILL) and started again on the
// same state directory and the same emulator.
//
// After every move: it ended at its target within the static thresholds, or the
// daemon reported why (state FAULT/ALARM with its Status, a refusal, a stop); at rest
// the daemon's pose is the emulator's true pose. After every restart the platform is
// still homed, shows the true pose, and every property written before is still there.
// Faults are recovered from as an operator would: the injected fault is cleared, Init,
// Home only when the daemon says it is not homed (or after a stopped encoder, which
// no controller can see: an operator re-homes after one, docs/operations.md).
//
//   soak_bench [--moves 300] [--seed 1] [--time-scale 20] [--range 0.3] [--verbose]
//
// The report ends with the counts; the exit code is 1 when any failure is unexplained.
// docs/reliability.md ("Fault soak") has the figures and what each count means.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "../tests/integration/process.hpp"

using namespace hexapod::test;
using json = nlohmann::json;
using Clock = std::chrono::steady_clock;
using Pose6 = std::array<double, 6>;  // x, y, z (mm), theta, phi, psi (deg)

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr const char* kAxes[6] = {"x", "y", "z", "theta", "phi", "psi"};

double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }
void sleep_s(double s) {
  if (s > 0) std::this_thread::sleep_for(std::chrono::duration<double>(s));
}

std::string pose_text(const Pose6& p) {
  char buf[160];
  std::snprintf(buf, sizeof buf, "(%.6f, %.6f, %.6f mm, %.7f, %.7f, %.7f deg)", p[0], p[1], p[2], p[3], p[4], p[5]);
  return buf;
}

std::optional<Pose6> pose_of(const json& value) {
  if (!value.is_array() || value.size() != 6) return std::nullopt;
  Pose6 p{};
  for (std::size_t a = 0; a < 6; ++a) {
    if (!value[a].is_number()) return std::nullopt;
    p[a] = value[a].get<double>();
  }
  return p;
}

// The static thresholds and axis ranges of config/m3.json, in protocol units (mm, deg).
struct Limits {
  Pose6 static_threshold{};  // mm, deg
  Pose6 min{}, max{};        // mm, deg
};

std::optional<Limits> load_limits(const std::string& path, std::string& error) {
  std::ifstream in(path);
  json c = json::parse(in, nullptr, false);
  if (c.is_discarded()) {
    error = path + ": not valid JSON";
    return std::nullopt;
  }
  try {
    Limits l;
    const auto& t = c.at("thresholds").at("static").at("pose_um_urad");
    for (std::size_t a = 0; a < 6; ++a) {
      const double v = t.at(a).get<double>();
      l.static_threshold[a] = a < 3 ? v * 1e-3 : v * 1e-6 * 180.0 / kPi;
      const json& axis = c.at("axes").at(kAxes[a]);
      l.min[a] = axis.at(a < 3 ? "min_mm" : "min_deg").get<double>();
      l.max[a] = axis.at(a < 3 ? "max_mm" : "max_deg").get<double>();
    }
    return l;
  } catch (const std::exception& e) {
    error = path + ": " + e.what();
    return std::nullopt;
  }
}

// Largest |a - b| over axes as a multiple of the static threshold (<= 1: within).
double threshold_ratio(const Pose6& a, const Pose6& b, const Limits& limits) {
  double worst = 0;
  for (std::size_t i = 0; i < 6; ++i) worst = std::max(worst, std::abs(a[i] - b[i]) / limits.static_threshold[i]);
  return worst;
}

std::string difference_text(const Pose6& a, const Pose6& b, const Limits& limits) {
  std::string out;
  for (std::size_t i = 0; i < 6; ++i) {
    const double d = a[i] - b[i];
    if (std::abs(d) <= limits.static_threshold[i]) continue;
    char buf[96];
    if (i < 3) std::snprintf(buf, sizeof buf, "%s%s off by %.3f um", out.empty() ? "" : ", ", kAxes[i], d * 1e3);
    else std::snprintf(buf, sizeof buf, "%s%s off by %.3f urad", out.empty() ? "" : ", ", kAxes[i], d * kPi / 180 * 1e6);
    out += buf;
  }
  return out.empty() ? "within thresholds" : out;
}

// ---- the two processes and their ports --------------------------------------------

struct Rig {
  std::string dir;
  double time_scale = 20;
  std::uint64_t seed = 1;
  std::unique_ptr<ChildProcess> sim;
  int dmc_port = 0;
  LineClient control;
  std::unique_ptr<ChildProcess> daemon;
  int daemon_port = 0;
  int daemon_starts = 0;
  LineClient client;

  bool start_sim(std::string& error) {
    sim = std::make_unique<ChildProcess>(
        HEXAPOD_BINARY_DIR "/sim/galil-sim",
        std::vector<std::string>{"--config", HEXAPOD_SOURCE_DIR "/config/m3.json", "--port", "0", "--control-port", "0",
                                 "--time-scale", std::to_string(time_scale), "--seed", std::to_string(seed)},
        dir + "/galil-sim.log");
    auto port = listening_port(*sim, std::chrono::milliseconds(10000));
    auto control_line = sim->read_line(std::chrono::milliseconds(5000));
    if (!port || !control_line || control_line->rfind("control ", 0) != 0) {
      error = "galil-sim did not print its ports (see " + dir + "/galil-sim.log)";
      return false;
    }
    dmc_port = *port;
    const int control_port = std::stoi(control_line->substr(control_line->rfind(':') + 1));
    if (!control.connect(control_port)) {
      error = "cannot connect to galil-sim's control port " + std::to_string(control_port);
      return false;
    }
    return true;
  }

  bool start_daemon(std::string& error) {
    ++daemon_starts;
    const std::string log = dir + "/hexapodd-" + std::to_string(daemon_starts) + ".log";
    daemon = std::make_unique<ChildProcess>(
        HEXAPOD_BINARY_DIR "/server/hexapodd",
        std::vector<std::string>{"--config", HEXAPOD_SOURCE_DIR "/config/hexapodd.json", "--port", "0", "--state-dir",
                                 dir + "/state", "--drive", "galil:127.0.0.1:" + std::to_string(dmc_port),
                                 "--log-level", "info"},
        log);
    auto port = listening_port(*daemon, std::chrono::milliseconds(20000));
    if (!port) {
      error = "hexapodd did not start (see " + log + ")";
      return false;
    }
    daemon_port = *port;
    client.close();
    if (!client.connect(daemon_port)) {
      error = "cannot connect to hexapodd on port " + std::to_string(daemon_port);
      return false;
    }
    return true;
  }

  // SIGKILL, as a crash or `kill -9` would; the emulator keeps running.
  void kill_daemon() {
    client.close();
    daemon->signal(SIGKILL);
    daemon->wait(std::chrono::milliseconds(5000));
  }

  json ask(const json& request, double timeout_s = 10) {
    auto line = client.request(request.dump(), std::chrono::milliseconds(static_cast<int>(timeout_s * 1000)));
    if (!line) return json{{"ok", false}, {"error", {{"reason", "NO_REPLY"}, {"desc", "no reply from hexapodd"}}}};
    json j = json::parse(*line, nullptr, false);
    if (j.is_discarded()) return json{{"ok", false}, {"error", {{"reason", "NOT_JSON"}, {"desc", *line}}}};
    return j;
  }
  json command(const std::string& name, const json& arg = nullptr, double timeout_s = 10) {
    json r{{"op", "command"}, {"name", name}};
    if (!arg.is_null()) r["arg"] = arg;
    return ask(r, timeout_s);
  }
  json read(const std::string& attr) {
    json r = ask({{"op", "read"}, {"attrs", {attr}}});
    return r.value("ok", false) ? r["values"][attr]["value"] : json();
  }
  json write(const std::string& attr, const json& value) { return ask({{"op", "write"}, {"attr", attr}, {"value", value}}); }
  std::string state() {
    const json s = read("State");
    return s.is_string() ? s.get<std::string>() : "?";
  }
  std::string status() {
    const json s = read("Status");
    return s.is_string() ? s.get<std::string>() : "?";
  }

  std::string control_line(const std::string& line) {
    auto reply = control.request(line, std::chrono::milliseconds(5000));
    return reply ? *reply : "error no reply from the control port";
  }
  // The true pose about `pivot` (mm, deg), and the true leg deltas.
  std::optional<std::pair<Pose6, std::array<double, 6>>> truth(const std::array<double, 3>& pivot) {
    char line[128];
    std::snprintf(line, sizeof line, "truth %.9f %.9f %.9f", pivot[0], pivot[1], pivot[2]);
    const std::string reply = control_line(line);
    std::istringstream in(reply);
    std::string word;
    in >> word;
    if (word != "ok") return std::nullopt;
    Pose6 pose{};
    std::array<double, 6> legs{};
    in >> word;  // "pose"
    for (double& v : pose) in >> v;
    in >> word;  // "legs"
    for (double& v : legs) in >> v;
    if (!in) return std::nullopt;
    return std::make_pair(pose, legs);
  }
  // DMC connections the emulator accepted since start.
  std::uint64_t accepted_connections() {
    std::istringstream in(control_line("status"));
    std::string word;
    while (in >> word)
      if (word == "accepted") {
        std::uint64_t n = 0;
        in >> n;
        return n;
      }
    return 0;
  }

  // Polls State until it is not MOVING (nor INIT); the final state, "?" on timeout.
  std::string wait_not_moving(double limit_s) {
    const auto start = Clock::now();
    std::string s = state();
    while ((s == "MOVING" || s == "INIT") && seconds_since(start) < limit_s) {
      sleep_s(0.02);
      s = state();
    }
    return s == "MOVING" || s == "INIT" ? "timeout (" + s + ")" : s;
  }

  // Waits until the emulator's legs stand still (a killed daemon's last move runs on in
  // the controller): two true readings 0.2 s apart that agree.
  bool wait_plant_at_rest(const std::array<double, 3>& pivot, double limit_s) {
    const auto start = Clock::now();
    auto before = truth(pivot);
    while (seconds_since(start) < limit_s) {
      sleep_s(0.2);
      auto now = truth(pivot);
      if (before && now && before->second == now->second) return true;
      before = now;
    }
    return false;
  }
};

// ---- what happens during a move ------------------------------------------------------

enum class Event { none, stop, abort, fault, drop, restart };
const char* event_name(Event e) {
  switch (e) {
    case Event::none: return "none";
    case Event::stop: return "Stop";
    case Event::abort: return "Abort";
    case Event::fault: return "leg fault";
    case Event::drop: return "dropped connection";
    case Event::restart: return "daemon restart";
  }
  return "?";
}

// The kind of reason the daemon gave, from its Status text.
std::string reason_kind(const std::string& state, const std::string& status) {
  auto has = [&](const char* s) { return status.find(s) != std::string::npos; };
  if (state == "ON" && status.rfind("stopped", 0) == 0) return "stopped (Stop)";
  if (state == "ON" && status.rfind("aborted", 0) == 0) return "aborted (Abort)";
  if (has("stop-and-replan tries")) return "FAULT: a leg does not follow its motor";
  if (has("not inside the static thresholds")) return "FAULT: not inside the static thresholds";
  if (has("broken wire")) return "FAULT: broken switch wire";
  if (has("limit switch hit")) return "ALARM: limit switch hit";
  if (has("limit switch: move away")) return "ALARM: on a limit switch";
  if (status.rfind("drive: ", 0) == 0) return "FAULT: controller link lost";
  if (has("forward kinematics failed")) return "FAULT: forward kinematics failed";
  if (state == "FAULT" || state == "ALARM") return state + ": " + status.substr(0, 60);
  return "";
}

struct Failure {
  int move = 0;
  std::string what;
};

struct Counts {
  int moves_attempted = 0;
  int completed = 0;
  int check_refused = 0;  // random targets CheckMove found unreachable (drawn again)
  std::map<std::string, int> reasons;
  std::map<std::string, int> events;
  std::map<std::string, int> faults;
  std::map<std::string, std::map<std::string, int>> outcomes;  // event (fault kind) -> how the move ended
  int restarts = 0;
  int restart_checks_passed = 0;
  int inits = 0;
  int homings = 0;
  int rehome_not_homed = 0;
  int rehome_encoder = 0;
  int truth_checks = 0;
  int property_writes = 0;
  int stop_before_init = 0;
  int init_refused_running = 0;  // Init refused (TC 7) while legs still moved, retried
  std::vector<Failure> unexplained;
  std::vector<Failure> workarounds;
  std::vector<Failure> encoder_offsets;  // daemon pose vs truth after a stopped encoder, before re-homing  // daemon bugs an operator can get round (listed, not hidden)
  std::vector<Failure> unprovoked;  // a reason given with nothing injected: worth a look
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"soak_bench: random moves with Stop, Abort, leg faults, dropped links and daemon restarts (SIGKILL), "
               "hexapodd on galil-sim"};
  int moves = 300;
  std::uint64_t seed = 1;
  double time_scale = 20;
  double range = 0.3;
  double p_stop = 0.07, p_abort = 0.07, p_fault = 0.2, p_drop = 0.08, p_restart = 0.08;
  bool verbose = false;
  bool allow_workarounds = true;
  app.add_option("--moves", moves, "random moves to run")->capture_default_str();
  app.add_option("--seed", seed, "seed of every random choice (and of the emulator's slipping steps)")->capture_default_str();
  app.add_option("--time-scale", time_scale, "galil-sim's simulated seconds per wall-clock second")
      ->check(CLI::Range(1.0, 100.0))
      ->capture_default_str();
  app.add_option("--range", range, "targets within this fraction of each axis range")
      ->check(CLI::Range(0.01, 1.0))
      ->capture_default_str();
  app.add_option("--p-stop", p_stop, "probability of a Stop during a move")->capture_default_str();
  app.add_option("--p-abort", p_abort, "probability of an Abort during a move")->capture_default_str();
  app.add_option("--p-fault", p_fault, "probability of an injected leg fault")->capture_default_str();
  app.add_option("--p-drop", p_drop, "probability of a dropped controller connection")->capture_default_str();
  app.add_option("--p-restart", p_restart, "probability of a daemon restart by SIGKILL")->capture_default_str();
  app.add_flag("--verbose", verbose, "one line per move");
  app.add_flag("!--no-workarounds", allow_workarounds,
               "count a failure that an operator can get round (e.g. Stop before an Init the controller refuses) "
               "as unexplained instead of working round it");
  CLI11_PARSE(app, argc, argv);

  std::string error;
  const auto limits = load_limits(HEXAPOD_SOURCE_DIR "/config/m3.json", error);
  if (!limits) {
    std::fprintf(stderr, "soak_bench: %s\n", error.c_str());
    return 2;
  }
  const auto started = Clock::now();
  Rig rig;
  rig.dir = scratch_dir("soak_bench");
  rig.time_scale = time_scale;
  rig.seed = seed;
  if (!rig.start_sim(error) || !rig.start_daemon(error)) {
    std::fprintf(stderr, "soak_bench: %s\n", error.c_str());
    return 2;
  }
  std::printf("soak: %d moves, seed %llu, galil-sim x%.0f, targets within %.0f %% of the axis ranges; logs in %s\n",
              moves, static_cast<unsigned long long>(seed), time_scale, range * 100, rig.dir.c_str());
  std::fflush(stdout);

  std::mt19937_64 random(seed);
  auto uniform = [&](double a, double b) { return std::uniform_real_distribution<double>(a, b)(random); };
  auto pick = [&](int n) { return std::uniform_int_distribution<int>(0, n - 1)(random); };
  Counts counts;
  const double homing_limit_s = 400.0 / time_scale + 60;  // homing takes ~2 minutes of controller time

  // What an operator wrote and expects to find after a restart.
  std::array<double, 3> pivot = {0, 0, 0};
  double velocity = 0.9, acceleration = 2.0;
  bool encoder_lost_since_home = false;

  auto fail = [&](int move, const std::string& what) {
    counts.unexplained.push_back({move, what});
    std::printf("UNEXPLAINED (move %d): %s\n", move, what.c_str());
    std::fflush(stdout);
  };

  auto home = [&](int move, const char* why) -> bool {
    ++counts.homings;
    json r = rig.command("Home");
    if (!r.value("ok", false)) {
      fail(move, std::string("Home refused (") + why + "): " + r.dump());
      return false;
    }
    const std::string s = rig.wait_not_moving(homing_limit_s);
    const json homed = rig.read("homed");
    if (s != "ON" || homed != true) {
      fail(move, std::string("homing (") + why + ") ended in " + s + " (homed " + homed.dump() + "): " + rig.status());
      return false;
    }
    encoder_lost_since_home = false;
    return true;
  };

  // The daemon's pose at rest against the emulator's truth.
  auto check_truth = [&](int move, const char* when) -> bool {
    ++counts.truth_checks;
    const auto daemon_pose = pose_of(rig.read("position"));
    const auto truth = rig.truth(pivot);
    if (!daemon_pose || !truth) {
      fail(move, std::string(when) + ": no pose to compare (daemon " + (daemon_pose ? "ok" : "null") + ", truth " +
                     (truth ? "ok" : "unavailable") + ")");
      return false;
    }
    if (threshold_ratio(*daemon_pose, truth->first, *limits) > 1.0) {
      if (encoder_lost_since_home) {
        // Expected after a stopped encoder (the caller re-homes); how far off the daemon is goes in the report.
        counts.encoder_offsets.push_back({move, std::string(when) + ": daemon " + pose_text(*daemon_pose) + ", truth " +
                                                    pose_text(truth->first) + ": " +
                                                    difference_text(*daemon_pose, truth->first, *limits)});
        return false;
      }
      fail(move, std::string(when) + ": daemon pose " + pose_text(*daemon_pose) + " is not the true pose " +
                     pose_text(truth->first) + ": " + difference_text(*daemon_pose, truth->first, *limits));
      return false;
    }
    return true;
  };

  // Operator recovery: clear what was injected, Init while FAULT/ALARM, On when OFF,
  // Home when not homed (or when the encoders lost track). Ends ON and at the truth.
  auto recover = [&](int move, bool faults_injected) {
    if (faults_injected) {
      // A fault that came after the move ended shows at the daemon's next readings:
      // give it time to, then remove it.
      sleep_s(0.1);
      rig.control_line("clear");
    }
    for (int attempt = 0; attempt < 3; ++attempt) {
      std::string s = rig.wait_not_moving(60);
      if (s == "FAULT" || s == "ALARM") {
        json r;
        int refused_running = 0;
        for (int i = 0; i < 40; ++i) {
          ++counts.inits;
          r = rig.command("Init", nullptr, 15);
          if (r.value("ok", false)) break;
          const std::string desc = r.contains("error") ? r["error"].value("desc", std::string()) : std::string();
          if (desc.find("not valid while running") != std::string::npos && ++refused_running <= 4) {
            // The legs may still be decelerating (from the ST the daemon sends when it
            // reconnects): an operator tries again a moment later.
            ++counts.init_refused_running;
            sleep_s(0.3);
            continue;
          }
          if (desc.find("not valid while running") != std::string::npos) {
            // Still running after more than a second: motion this daemon did not start
            // (a killed daemon's cam) and does not stop. An operator stops it first.
            ++counts.stop_before_init;
            const std::string what = "Init refused by the controller, motion still running: " + desc;
            if (!allow_workarounds) {
              fail(move, what);
              return;
            }
            counts.workarounds.push_back({move, what + " -> Stop, then Init"});
            rig.command("Stop");
            sleep_s(0.1);
            continue;
          }
          sleep_s(0.25);
        }
        if (!r.value("ok", false)) {
          fail(move, "Init keeps failing after the cause was removed: " + r.dump());
          return;
        }
        sleep_s(0.05);
        s = rig.wait_not_moving(60);
      }
      if (s == "OFF") {
        rig.command("On");
        s = rig.state();
      }
      if (s == "STANDBY" || rig.read("homed") != true) {
        ++counts.rehome_not_homed;
        if (!home(move, "the daemon says it is not homed")) continue;
        s = rig.state();
      }
      if (s != "ON") continue;
      if (!check_truth(move, "at rest after recovery")) {
        if (!encoder_lost_since_home) return;
        ++counts.rehome_encoder;
        if (!home(move, "an encoder stopped counting: the positions are off")) continue;
        check_truth(move, "after re-homing");
      }
      return;
    }
    fail(move, "could not get the device back to ON: " + rig.state() + ": " + rig.status());
  };

  // Properties an operator sets; written at rest, checked after every restart.
  auto write_properties = [&](int move) {
    const std::array<double, 3> new_pivot = {std::round(uniform(-20, 20)), std::round(uniform(-20, 20)),
                                             std::round(uniform(0, 60))};
    const double new_velocity = std::round(uniform(0.5, 0.9) * 1000) / 1000;
    const double new_acceleration = std::round(uniform(1.0, 2.0) * 1000) / 1000;
    const json p = rig.command("SetPivot", {new_pivot[0], new_pivot[1], new_pivot[2]});
    const json v = rig.write("velocity", new_velocity);
    const json a = rig.write("acceleration", new_acceleration);
    if (!p.value("ok", false) || !v.value("ok", false) || !a.value("ok", false)) {
      fail(move, "writing properties at rest was refused: " + p.dump() + " " + v.dump() + " " + a.dump());
      return;
    }
    pivot = new_pivot;
    velocity = new_velocity;
    acceleration = new_acceleration;
    ++counts.property_writes;
  };

  auto check_after_restart = [&](int move) {
    bool ok = true;
    const std::string s = rig.wait_not_moving(60);
    if (!rig.wait_plant_at_rest(pivot, 600.0 / time_scale + 30)) {
      fail(move, "after the restart the emulated legs never came to rest");
      ok = false;
    }
    sleep_s(0.1);  // one more estimate after the last step
    if (rig.read("homed") != true) {
      fail(move, "after the restart the platform is not homed (state " + s + ": " + rig.status() + ")");
      ok = false;
    }
    const json p = rig.read("pivot"), v = rig.read("velocity"), a = rig.read("acceleration");
    const bool pivot_kept = p.is_array() && p.size() == 3 && p[0] == pivot[0] && p[1] == pivot[1] && p[2] == pivot[2];
    if (!pivot_kept || v != velocity || a != acceleration) {
      fail(move, "after the restart the properties changed: pivot " + p.dump() + " velocity " + v.dump() +
                     " acceleration " + a.dump() + ", written: [" + std::to_string(pivot[0]) + ", " +
                     std::to_string(pivot[1]) + ", " + std::to_string(pivot[2]) + "] " + std::to_string(velocity) +
                     " " + std::to_string(acceleration));
      ok = false;
    }
    if (!check_truth(move, "after the restart") && !encoder_lost_since_home) ok = false;
    if (ok) ++counts.restart_checks_passed;
  };

  std::string s = rig.state();
  if (s != "STANDBY" || !home(0, "first start")) {
    std::printf("soak: the first homing failed (state %s: %s)\n", s.c_str(), rig.status().c_str());
    return 1;
  }
  write_properties(0);
  std::printf("soak: homed in %.1f s; running moves\n", seconds_since(started));
  std::fflush(stdout);

  for (int move = 1; move <= moves; ++move) {
    // ---- what will happen during this move
    const double r = uniform(0, 1);
    Event event = Event::none;
    double acc = 0;
    for (auto [e, p] : {std::pair{Event::stop, p_stop}, std::pair{Event::abort, p_abort}, std::pair{Event::fault, p_fault},
                        std::pair{Event::drop, p_drop}, std::pair{Event::restart, p_restart}}) {
      acc += p;
      if (event == Event::none && r < acc) event = e;
    }
    if (event == Event::restart) write_properties(move);  // a restart must keep what was just written

    // ---- a reachable random target (CheckMove), then MoveTo
    Pose6 target{};
    double duration = 0;
    bool found = false;
    for (int tries = 0; tries < 50 && !found; ++tries) {
      for (std::size_t a = 0; a < 6; ++a) {
        const double half = 0.5 * (limits->max[a] - limits->min[a]) * range;
        target[a] = std::round(uniform(-half, half) * 1e4) / 1e4;
      }
      const json c = rig.command("CheckMove", json(target));
      if (!c.value("ok", false)) {
        fail(move, "CheckMove failed: " + c.dump());
        break;
      }
      const json& v = c["result"];
      if (!v.value("reachable", false)) {
        ++counts.check_refused;
        continue;
      }
      if (!v.value("can_start_now", false)) {
        fail(move, "the device is not ready before the move: " + v.value("refusal", std::string("?")));
        break;
      }
      duration = v.value("duration_s", 0.0);
      found = true;
    }
    if (!found) {
      recover(move, false);
      continue;
    }
    ++counts.moves_attempted;
    ++counts.events[event_name(event)];
    const json moved = rig.command("MoveTo", json(target));
    if (!moved.value("ok", false)) {
      const std::string kind = "refused: " + moved["error"].value("reason", std::string("?"));
      ++counts.reasons[kind];
      counts.unprovoked.push_back({move, "MoveTo refused: " + moved.dump()});
      recover(move, false);
      continue;
    }

    // ---- the event, somewhere in the move (or just after it)
    const double at = uniform(0.05, 1.1) * duration / time_scale;
    bool faults_injected = false;
    std::string event_detail;
    std::string fault_kind;
    bool restarted = false;
    if (event != Event::none) {
      sleep_s(at);
      switch (event) {
        case Event::stop:
        case Event::abort: {
          const json r2 = rig.command(event == Event::stop ? "Stop" : "Abort");
          if (!r2.value("ok", false)) fail(move, std::string(event_name(event)) + " refused: " + r2.dump());
          break;
        }
        case Event::fault: {
          static const char* kinds[] = {"stall", "missed_steps", "slip", "encoder_stop", "reverse_wire", "forward_wire"};
          const std::string kind = kinds[pick(6)];
          fault_kind = kind;
          const int leg = 1 + pick(6);
          std::string line = "fault " + std::to_string(leg) + " " + kind;
          if (kind == "missed_steps") line += " " + std::to_string(1000 * (2 + pick(40)));
          if (kind == "slip") line += " " + std::to_string(uniform(0.001, 0.05));
          const std::string reply = rig.control_line(line);
          if (reply != "ok") fail(move, "the emulator refused '" + line + "': " + reply);
          ++counts.faults[kind];
          faults_injected = true;
          if (kind == "encoder_stop") encoder_lost_since_home = true;
          event_detail = line;
          break;
        }
        case Event::drop: {
          event_detail = rig.control_line("drop");
          // The daemon sees the closed link at its next reading (1 ms, later on a busy
          // machine): wait for the FAULT, so that it is not mistaken for the next move's.
          const auto dropped_at = Clock::now();
          while (rig.state() != "FAULT" && seconds_since(dropped_at) < 5) sleep_s(0.005);
          if (rig.state() != "FAULT") fail(move, "the daemon did not report the dropped link within 5 s: " + rig.status());
          break;
        }
        case Event::restart: {
          rig.kill_daemon();
          ++counts.restarts;
          if (!rig.start_daemon(error)) {
            fail(move, "restart: " + error);
            std::printf("soak: giving up: the daemon does not start again\n");
            move = moves;
            break;
          }
          restarted = true;
          check_after_restart(move);
          break;
        }
        case Event::none: break;
      }
    }
    if (event == Event::restart && !restarted) break;

    // ---- how the move ended
    const std::string end_state = rig.wait_not_moving(3 * duration / time_scale + 60);
    const std::string status = rig.status();
    const auto position = pose_of(rig.read("position"));
    const bool at_target = position && threshold_ratio(*position, target, *limits) <= 1.0;
    std::string outcome;
    if (restarted) {
      // The daemon that ran the move is gone; the new one must show where the platform is.
      outcome = "ended by the daemon restart";
      ++counts.reasons["daemon restarted (SIGKILL)"];
    } else if (end_state == "ON" && at_target) {
      ++counts.completed;
      outcome = "at target";
    } else {
      const std::string kind = reason_kind(end_state, status);
      if (!kind.empty()) {
        ++counts.reasons[kind];
        outcome = kind;
        const bool provoked = event != Event::none;
        if (!provoked) counts.unprovoked.push_back({move, end_state + ": " + status});
      } else {
        fail(move, "move to " + pose_text(target) + " (event: " + event_name(event) +
                       (event_detail.empty() ? "" : " " + event_detail) + ") ended " + end_state + " '" + status +
                       "' at " + (position ? pose_text(*position) : "null") +
                       (position ? ": " + difference_text(*position, target, *limits) : ""));
        outcome = "UNEXPLAINED";
      }
    }
    ++counts.outcomes[event == Event::fault ? "fault " + fault_kind : std::string(event_name(event))][outcome];
    if (verbose) {
      std::printf("move %3d %-19s %-40s -> %s\n", move, event_name(event), event_detail.c_str(), outcome.c_str());
      std::fflush(stdout);
    } else if (move % 25 == 0) {
      std::printf("soak: %d moves, %d at target, %zu unexplained, %.0f s\n", move, counts.completed,
                  counts.unexplained.size(), seconds_since(started));
      std::fflush(stdout);
    }

    // ---- back to ON, at the true pose
    const bool needs_recovery = end_state != "ON" || faults_injected || event == Event::drop;
    if (needs_recovery) {
      recover(move, faults_injected);
    } else {
      check_truth(move, "at rest after the move");
    }
  }

  // ---- report
  const std::uint64_t accepted = rig.accepted_connections();
  const std::uint64_t reconnects = accepted > static_cast<std::uint64_t>(rig.daemon_starts)
                                       ? accepted - static_cast<std::uint64_t>(rig.daemon_starts)
                                       : 0;
  int logged_reconnects = 0;
  for (int i = 1; i <= rig.daemon_starts; ++i) {
    std::ifstream log(rig.dir + "/hexapodd-" + std::to_string(i) + ".log");
    for (std::string line; std::getline(log, line);)
      if (line.find("link re-established") != std::string::npos) ++logged_reconnects;
  }
  int reported = 0;
  for (const auto& [k, n] : counts.reasons) reported += n;
  int faults_total = 0;
  for (const auto& [k, n] : counts.faults) faults_total += n;

  std::printf("\n## Fault soak: %d moves, seed %llu, galil-sim x%.0f\n\n", moves, static_cast<unsigned long long>(seed),
              time_scale);
  std::printf("moves attempted: %d\n", counts.moves_attempted);
  std::printf("  completed within the static thresholds: %d\n", counts.completed);
  std::printf("  ended with a reported reason: %d\n", reported);
  for (const auto& [k, n] : counts.reasons) std::printf("    %-45s %d\n", k.c_str(), n);
  std::printf("  unexplained failures: %zu\n", counts.unexplained.size());
  std::printf("events: ");
  for (const auto& [k, n] : counts.events) std::printf("%s %d; ", k.c_str(), n);
  std::printf("\nfaults injected: %d (", faults_total);
  for (const auto& [k, n] : counts.faults) std::printf("%s %d; ", k.c_str(), n);
  std::printf(")\n");
  std::printf("how the moves ended, by event:\n");
  for (const auto& [event, ends] : counts.outcomes) {
    std::printf("  %-20s", event.c_str());
    for (const auto& [how, n] : ends) std::printf(" %s %d;", how.c_str(), n);
    std::printf("\n");
  }
  std::printf("daemon restarts (SIGKILL): %d, checks passed after them (homed, true pose, properties): %d\n",
              counts.restarts, counts.restart_checks_passed);
  std::printf("controller reconnections by the daemon: %llu (emulator's count), %d (daemon logs)\n",
              static_cast<unsigned long long>(reconnects), logged_reconnects);
  std::printf("operator actions: Init %d (of which refused by the controller while legs still moved, retried: %d), "
              "Home %d (not homed %d, after a stopped encoder %d), property writes %d\n",
              counts.inits, counts.init_refused_running, counts.homings, counts.rehome_not_homed, counts.rehome_encoder,
              counts.property_writes);
  std::printf("true-pose checks at rest: %d; random targets CheckMove refused (drawn again): %d\n", counts.truth_checks,
              counts.check_refused);
  if (!counts.unprovoked.empty()) {
    std::printf("reasons given with nothing injected during the move: %zu\n", counts.unprovoked.size());
    for (const auto& f : counts.unprovoked) std::printf("  move %d: %s\n", f.move, f.what.c_str());
  }
  if (!counts.encoder_offsets.empty()) {
    std::printf("daemon ON and homed but off the true pose after a stopped encoder (re-homed): %zu\n",
                counts.encoder_offsets.size());
    for (const auto& f : counts.encoder_offsets) std::printf("  move %d: %s\n", f.move, f.what.c_str());
  }
  if (!counts.workarounds.empty()) {
    std::printf("daemon bugs worked round as an operator would: %zu (Stop before Init: %d)\n", counts.workarounds.size(),
                counts.stop_before_init);
    for (const auto& f : counts.workarounds) std::printf("  move %d: %s\n", f.move, f.what.c_str());
  }
  for (const auto& f : counts.unexplained) std::printf("UNEXPLAINED move %d: %s\n", f.move, f.what.c_str());
  std::printf("total time: %.1f s\n", seconds_since(started));
  rig.kill_daemon();
  rig.sim->signal(SIGTERM);
  rig.sim->wait(std::chrono::milliseconds(3000));
  return counts.unexplained.empty() ? 0 : 1;
}
