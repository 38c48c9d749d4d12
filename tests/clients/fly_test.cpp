// The clients' fly scans against a real hexapodd on loopback (docs/fly-scans.md):
// hexapod-scan fly, fly2 and fmesh write one row per trigger at the nominal
// positions and times, --raw writes the recorder's rows with RecordedData's
// columns, Ctrl-C stops the line and keeps the rows fired, bad arguments and
// unreachable lines are refused before anything moves; hexapod-console's fly
// prints the rows. One daemon for the suite, at ten times the wall clock.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <csignal>
#include <filesystem>

#include "../integration/daemon_fixture.hpp"
#include "client_support.hpp"

namespace hexapod::test {
namespace {

constexpr double kOnLine = 1e-3;        // mm: 1 um, the bound of a trigger's pose from the line
constexpr double kTimeJitter = 1e-3;    // s: the bound of a trigger interval's error
constexpr double kTimeScale = 10;       // the simulated plant runs this much faster than the wall clock
const auto kLimit = std::chrono::milliseconds(60000);
const std::vector<std::string> kSpecFlyLabels = {"time", "line", "x", "y", "z", "theta", "phi", "psi"};

class Fly : public ::testing::Test {
 protected:
  // ctest runs each case in a process of its own, two at a time: each needs its own
  // directory, or one case's start would wipe the files another is writing.
  static void SetUpTestSuite() {
    daemon_ = new Daemon("clients_fly_" + std::to_string(::getpid()), {}, kTimeScale);
  }
  static void TearDownTestSuite() {
    delete daemon_;
    daemon_ = nullptr;
  }
  void SetUp() override {
    ASSERT_NE(daemon_->port, 0);
    LineClient c = daemon_->client();
    ASSERT_EQ(wait_not_moving(c), "ON");
  }

  static ProgramRun scan(std::vector<std::string> args) {
    args.insert(args.begin(), {"--port", std::to_string(daemon_->port)});
    return run_program(client_path("hexapod-scan"), args, "", kLimit);
  }
  static std::string file(const std::string& name) { return daemon_->dir + "/" + name; }
  static int moves_so_far() {
    LineClient c = daemon_->client();
    json r = ask(c, {{"id", 2}, {"op", "read"}, {"attrs", {"diagnostics"}}});
    return r["values"]["diagnostics"]["value"]["supervisor"]["moves"].get<int>();
  }

  static Daemon* daemon_;
};
Daemon* Fly::daemon_ = nullptr;

// Rows on the nominal line: column `axis` at start + step * k, times `interval` apart.
void expect_on_line(const SpecScan& s, const std::string& axis, double start, double step, double interval) {
  for (std::size_t k = 0; k < s.rows.size(); ++k) {
    EXPECT_NEAR(s.column(k, axis), start + step * static_cast<double>(k), kOnLine) << axis << " trigger " << k + 1;
    if (k > 0) {
      EXPECT_NEAR(s.column(k, "time") - s.column(k - 1, "time"), interval, kTimeJitter) << "trigger " << k + 1;
    }
  }
}

TEST_F(Fly, FlyWritesOneRowPerTriggerOnTheLineAndTheRecorderRows) {
  const std::string spec = file("fly.spec"), csv = file("fly.csv"), raw = file("fly_raw.csv");
  const ProgramRun run = scan({"-o", spec, "-o", csv, "--raw", raw, "fly", "z", "0.1", "0.6", "40", "0.05"});
  ASSERT_EQ(run.status, 0) << run.out << run.err;
  EXPECT_NE(run.out.find("scan 1: fly  z 0.1 0.6  40 0.05  (41 triggers)"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("trigger 41/41  time=2.00"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("scan 1 done: 41 triggers"), std::string::npos) << run.out;

  const SpecFile file = read_spec(spec);
  ASSERT_EQ(file.scans.size(), 1u);
  const SpecScan& s = file.scans[0];
  EXPECT_EQ(s.command, "fly  z 0.1 0.6  40 0.05");
  EXPECT_EQ(s.labels, kSpecFlyLabels);
  ASSERT_EQ(s.rows.size(), 41u);
  EXPECT_NEAR(s.column(0, "time"), 0.0, kTimeJitter);  // s from the first trigger
  expect_on_line(s, "z", 0.1, 0.0125, 0.05);
  for (std::size_t k = 0; k < s.rows.size(); ++k) EXPECT_NEAR(s.column(k, "x"), 0.0, kOnLine) << "trigger " << k + 1;

  const CsvFile table = read_csv(csv);
  const std::vector<std::string> csv_labels = {"scan", "line", "point", "time", "x", "y", "z", "theta", "phi", "psi"};
  EXPECT_EQ(table.labels, csv_labels);
  ASSERT_EQ(table.rows.size(), 41u);
  for (std::size_t k = 0; k < 41; ++k) {
    EXPECT_EQ(table.column(k, "line"), 1.0);
    EXPECT_EQ(table.column(k, "point"), static_cast<double>(k + 1));
    EXPECT_DOUBLE_EQ(table.column(k, "z"), s.column(k, "z"));
    EXPECT_DOUBLE_EQ(table.column(k, "time"), s.column(k, "time"));
  }

  // --raw: "scan", "line", then RecordedData's own columns; rows inside the line's recorded span, in order.
  LineClient c = daemon_->client();
  json fly = ask(c, {{"id", 3}, {"op", "read"}, {"attrs", {"fly_scan"}}})["values"]["fly_scan"]["value"];
  const double from = fly["recorded"]["from"].get<double>(), to = fly["recorded"]["to"].get<double>();
  json recorded = ask(c, {{"id", 4}, {"op", "command"}, {"name", "RecordedData"}, {"arg", {{"from", from}, {"to", from}}}});
  ASSERT_TRUE(recorded.value("ok", false)) << recorded.dump();
  std::vector<std::string> raw_labels = {"scan", "line"};
  for (const auto& column : recorded["result"]["columns"]) raw_labels.push_back(column.get<std::string>());
  const CsvFile rows = read_csv(raw);
  EXPECT_EQ(rows.labels, raw_labels);
  // One row per estimate of the line (the estimator's rate on the wall clock): more than one per trigger.
  ASSERT_GT(rows.rows.size(), 41u);
  // The line's own first row (plan time 0), not the approach's last one of the same time.
  EXPECT_EQ(rows.column(0, "plan_time"), 0.0);
  for (std::size_t i = 0; i < rows.rows.size(); ++i) {
    EXPECT_GE(rows.column(i, "time"), from);
    EXPECT_LE(rows.column(i, "time"), to);
    if (i > 0) {  // one row per drive time: no row repeated
      ASSERT_GT(rows.column(i, "time"), rows.column(i - 1, "time")) << "row " << i;
    }
  }
  // The recorder's z passes through the triggers' z (0.1 .. 0.6 mm).
  EXPECT_LT(rows.column(0, "z"), 0.1);
  EXPECT_GT(rows.column(rows.rows.size() - 1, "z"), 0.6);
}

TEST_F(Fly, Fly2FliesTwoAxesAlongOneLine) {
  const std::string spec = file("fly2.spec");
  const ProgramRun run = scan({"-o", spec, "fly2", "x", "0", "0.2", "z", "0.1", "0.3", "20", "0.05"});
  ASSERT_EQ(run.status, 0) << run.out << run.err;
  const SpecFile file = read_spec(spec);
  ASSERT_EQ(file.scans.size(), 1u);
  const SpecScan& s = file.scans[0];
  ASSERT_EQ(s.rows.size(), 21u);
  expect_on_line(s, "x", 0.0, 0.01, 0.05);
  expect_on_line(s, "z", 0.1, 0.01, 0.05);
  // On the straight line from (0, 0.1) to (0.2, 0.3): z - 0.1 = x at every trigger.
  for (std::size_t k = 0; k < s.rows.size(); ++k)
    EXPECT_NEAR(s.column(k, "z") - 0.1, s.column(k, "x"), kOnLine) << "trigger " << k + 1;
}

TEST_F(Fly, FmeshFliesEveryRowAndSnakeReversesEveryOther) {
  const std::string csv = file("fmesh.csv"), spec = file("fmesh.spec"), raw = file("fmesh_raw.csv");
  const ProgramRun run = scan({"-o", csv, "-o", spec, "--raw", raw, "fmesh", "x", "0", "0.1", "4", "y", "0", "0.1", "2", "0.2", "snake"});
  ASSERT_EQ(run.status, 0) << run.out << run.err;
  EXPECT_NE(run.out.find("(3 lines, 15 triggers)"), std::string::npos) << run.out;
  const CsvFile table = read_csv(csv);
  ASSERT_EQ(table.rows.size(), 15u);
  for (std::size_t line = 0; line < 3; ++line) {
    const bool reversed = line == 1;
    for (std::size_t k = 0; k < 5; ++k) {
      const std::size_t row = line * 5 + k;
      EXPECT_EQ(table.column(row, "line"), static_cast<double>(line + 1));
      EXPECT_EQ(table.column(row, "point"), static_cast<double>(row + 1));
      const double x = reversed ? 0.1 - 0.025 * static_cast<double>(k) : 0.025 * static_cast<double>(k);
      EXPECT_NEAR(table.column(row, "x"), x, kOnLine) << "line " << line + 1 << " trigger " << k + 1;
      EXPECT_NEAR(table.column(row, "y"), 0.05 * static_cast<double>(line), kOnLine) << "line " << line + 1;
      EXPECT_NEAR(table.column(row, "time"), 0.2 * static_cast<double>(k), kTimeJitter) << "line " << line + 1;
    }
  }
  const SpecFile file = read_spec(spec);
  ASSERT_EQ(file.scans.size(), 1u);
  EXPECT_EQ(file.scans[0].command, "fmesh  x 0 0.1 4  y 0 0.1 2  0.2 snake");
  EXPECT_EQ(file.scans[0].labels, kSpecFlyLabels);
  ASSERT_EQ(file.scans[0].rows.size(), 15u);
  for (std::size_t row = 0; row < 15; ++row) {  // SPEC says which line each row is on, as CSV does
    EXPECT_EQ(file.scans[0].column(row, "line"), static_cast<double>(row / 5 + 1)) << "row " << row + 1;
    EXPECT_EQ(file.scans[0].column(row, "time"), table.column(row, "time")) << "row " << row + 1;
  }
  // The recorder's rows of each of the three lines.
  const CsvFile rows = read_csv(raw);
  ASSERT_FALSE(rows.rows.empty());
  EXPECT_EQ(rows.column(0, "line"), 1.0);
  EXPECT_EQ(rows.column(rows.rows.size() - 1, "line"), 3.0);
}

TEST_F(Fly, CtrlCStopsTheLineAndKeepsTheTriggersFired) {
  const std::string spec = file("interrupted.spec");
  // 10 s of scanning on the drive's clock: 1 s of wall clock.
  ChildProcess scanner(client_path("hexapod-scan"),
                       {"--port", std::to_string(daemon_->port), "-o", spec, "fly", "z", "0", "1", "200", "0.05"},
                       file("interrupted.err"));
  LineClient c = daemon_->client();
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  std::string status;
  while (status.find("trigger 1") == std::string::npos && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    status = ask(c, {{"id", 5}, {"op", "status"}}).value("status", std::string());
  }
  ASSERT_NE(status.find("trigger"), std::string::npos) << status;
  scanner.signal(SIGINT);
  const auto exit_status = scanner.wait(std::chrono::milliseconds(30000));
  ASSERT_TRUE(exit_status.has_value());
  EXPECT_EQ(*exit_status, 130) << read_text(file("interrupted.err"));
  EXPECT_NE(read_text(file("interrupted.err")).find("interrupted after"), std::string::npos);
  json fly = ask(c, {{"id", 6}, {"op", "read"}, {"attrs", {"fly_scan"}}})["values"]["fly_scan"]["value"];
  EXPECT_EQ(fly["state"], "stopped") << fly.dump();
  const SpecFile file = read_spec(spec);
  ASSERT_EQ(file.scans.size(), 1u);
  const SpecScan& s = file.scans[0];
  EXPECT_EQ(s.rows.size(), fly["rows"].size());
  ASSERT_GE(s.rows.size(), 1u);
  EXPECT_LT(s.rows.size(), 201u);
  auto commented = [&](const std::string& text) {
    for (const auto& comment : s.comments)
      if (comment.find(text) != std::string::npos) return true;
    return false;
  };
  for (std::size_t k = 0; k < s.rows.size(); ++k) {
    if (std::isnan(s.column(k, "z"))) {  // a trigger at the stop whose pose the recorder lacks: the device says so
      EXPECT_TRUE(commented("not in the recorder")) << "trigger " << k + 1;
      continue;
    }
    EXPECT_NEAR(s.column(k, "z"), 0.005 * static_cast<double>(k), kOnLine) << "trigger " << k + 1;
    if (k > 0) {
      EXPECT_NEAR(s.column(k, "time") - s.column(k - 1, "time"), 0.05, kTimeJitter) << "trigger " << k + 1;
    }
  }
  EXPECT_TRUE(commented("scan interrupted by the user after"));
  EXPECT_TRUE(commented("fly scan stopped"));
  EXPECT_EQ(state_of(c), "ON");
}

TEST_F(Fly, BadArgumentsAndUnreachableLinesAreRefusedBeforeAnythingMoves) {
  const int moves = moves_so_far();
  struct Case {
    std::vector<std::string> args;
    int status;
    std::string said;
  };
  const std::vector<Case> cases = {
      {{"fly", "z", "0.1", "0.6", "40"}, 2, "TIME is missing; usage: fly AXIS START END INTERVALS TIME"},
      {{"fly", "q", "0.1", "0.6", "40", "0.05"}, 2, "AXIS 'q' is not an axis"},
      {{"fly", "z", "0.1", "0.6", "40", "0"}, 2, "TIME 0 s must be > 0"},
      {{"fly", "z", "0.1", "0.6", "0", "0.05"}, 2, "at least 1 interval"},
      {{"fly", "z", "0.2", "0.2", "4", "0.05"}, 2, "START and END are the same"},
      {{"fly2", "z", "0", "0.1", "z", "0", "0.2", "4", "0.05"}, 2, "axis 'z' is given twice"},
      {{"--raw", file("raw.txt"), "fly", "z", "0", "0.1", "4", "0.05"}, 2, "name it .csv"},
      {{"--raw", file("raw.csv"), "ascan", "z", "0", "0.1", "4", "0.05"}, 2, "this run flies none"},
      {{"fly", "z", "0", "50", "4", "0.05"}, 3, "its end (z=50.000000) is unreachable: z = 50 mm is above the maximum 40 mm"},
      {{"fmesh", "x", "0", "0.1", "2", "y", "0", "50", "1", "0.05"}, 3, "line 2 of 2 (x 0 to 0.1, y 50)"},
  };
  for (const auto& c : cases) {
    const ProgramRun run = scan(c.args);
    EXPECT_EQ(run.status, c.status) << c.args[0] << ": " << run.err;
    EXPECT_NE(run.err.find(c.said), std::string::npos) << run.err;
  }
  // Both ends reachable, the run-down beyond the axis' range: the device refuses the line.
  const ProgramRun run = scan({"fly", "z", "39", "40", "10", "0.2"});
  EXPECT_EQ(run.status, 3) << run.out << run.err;
  EXPECT_NE(run.err.find("z 39 to 40 refused: OUT_OF_RANGE"), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("Nothing was moved"), std::string::npos) << run.err;
  EXPECT_EQ(moves_so_far(), moves);
}

TEST_F(Fly, DryRunChecksTheLinesEndsAndMovesNothing) {
  const int moves = moves_so_far();
  const ProgramRun run = scan({"--dry-run", "fmesh", "x", "0", "0.1", "4", "y", "0", "0.1", "1", "0.05"});
  ASSERT_EQ(run.status, 0) << run.out << run.err;
  EXPECT_NE(run.out.find("plan: fmesh  x 0 0.1 4  y 0 0.1 1  0.05"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("x 0 to 0.1, y 0.1"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("2 lines, every end reachable; 0.4 s of scanning"), std::string::npos) << run.out;
  EXPECT_EQ(moves_so_far(), moves);
}

TEST_F(Fly, ConsoleFlyPrintsTheRows) {
  const ProgramRun run = run_program(client_path("hexapod-console"),
                                     {"--port", std::to_string(daemon_->port), "--no-history", "-c", "fly z 0.1 0.6 40 0.05"},
                                     "", kLimit);
  ASSERT_EQ(run.status, 0) << run.out << run.err;
  const auto lines = lines_of(run.out);
  ASSERT_GE(lines.size(), 3u + 41u) << run.out;
  EXPECT_EQ(lines[0].rfind("OK fly scan of 41 triggers", 0), 0u) << run.out;
  EXPECT_EQ(lines[1].rfind("fly scan done: 41 of 41 triggers", 0), 0u) << run.out;
  EXPECT_NE(lines[2].find("trigger"), std::string::npos) << run.out;
  EXPECT_NE(lines[2].find("z (mm)"), std::string::npos) << run.out;
  for (std::size_t k = 0; k < 41; ++k) {
    std::istringstream fields(lines[3 + k]);
    double trigger = 0, time = 0, x = 0, y = 0, z = 0;
    fields >> trigger >> time >> x >> y >> z;
    EXPECT_EQ(trigger, static_cast<double>(k + 1));
    EXPECT_NEAR(time, 0.05 * static_cast<double>(k), kTimeJitter) << lines[3 + k];
    EXPECT_NEAR(z, 0.1 + 0.0125 * static_cast<double>(k), kOnLine) << lines[3 + k];
  }
  // Refused before anything is sent.
  const ProgramRun bad = run_program(client_path("hexapod-console"),
                                     {"--port", std::to_string(daemon_->port), "--no-history", "-c", "fly z 0.1 0.6 40"}, "", kLimit);
  EXPECT_EQ(bad.status, 1);
  EXPECT_NE(bad.err.find("usage: fly AXIS START END"), std::string::npos) << bad.err;
}

}  // namespace
}  // namespace hexapod::test
