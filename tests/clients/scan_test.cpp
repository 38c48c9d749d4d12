// hexapod-scan against a real hexapodd on loopback: each scan type writes a data
// file whose requested positions are the scan's points and whose readbacks agree
// with them and with the device; a relative scan returns to its start, also when
// interrupted; a refused point stops the scan before moving; a dry run moves nothing.
#include <gtest/gtest.h>

#include <csignal>
#include <filesystem>
#include <sstream>

#include "../integration/daemon_fixture.hpp"
#include "../kinematics/test_support.hpp"
#include "client_support.hpp"
#include "hexapod/kinematics/inverse.hpp"

namespace hexapod::test {
namespace {

constexpr double kStaticLinear = 1e-3;                  // mm: static threshold t1 (spec/m3-hexapod.md)
constexpr double kStaticAngular = 1e-6 * 57.29577951308232;  // deg: 1 urad
const auto kLimit = std::chrono::milliseconds(60000);
const std::vector<std::string> kAxes = {"x", "y", "z", "theta", "phi", "psi"};

double tolerance(const std::string& axis) { return axis == "x" || axis == "y" || axis == "z" ? kStaticLinear : kStaticAngular; }

ProgramRun scan(const Daemon& d, std::vector<std::string> args) {
  args.insert(args.begin(), {"--port", std::to_string(d.port)});
  return run_program(client_path("hexapod-scan"), args, "", kLimit);
}

void move_to(LineClient& c, const json& target) {
  json r = ask(c, {{"id", 1}, {"op", "command"}, {"name", "MoveTo"}, {"arg", target}});
  ASSERT_TRUE(r["ok"].get<bool>()) << r.dump();
  ASSERT_EQ(wait_not_moving(c), "ON");
}

// Every row: the requested position of each scanned axis is the expected point,
// the readback of every axis agrees with it (unscanned axes with `rest`), and the
// recorded leg lengths are those of the requested pose by inverse kinematics.
void expect_rows(const SpecScan& s, const std::vector<std::string>& axes, const std::vector<std::vector<double>>& points,
                 const std::map<std::string, double>& rest = {}) {
  ASSERT_EQ(s.rows.size(), points.size()) << s.command;
  for (std::size_t row = 0; row < points.size(); ++row) {
    std::map<std::string, double> pose = rest;
    for (const auto& axis : kAxes)
      if (!pose.contains(axis)) pose[axis] = 0.0;
    for (std::size_t a = 0; a < axes.size(); ++a) {
      EXPECT_NEAR(s.column(row, axes[a] + "_set"), points[row][a], 1e-12) << s.command << " row " << row;
      pose[axes[a]] = points[row][a];
    }
    for (const auto& axis : kAxes)
      EXPECT_NEAR(s.column(row, axis), pose[axis], tolerance(axis)) << s.command << " row " << row << " axis " << axis;
    const auto legs = kin::leg_lengths(m3().geometry, kin::pose_from_mm_deg({pose["x"], pose["y"], pose["z"], pose["theta"],
                                                                             pose["phi"], pose["psi"]}));
    for (int leg = 0; leg < 6; ++leg)
      EXPECT_NEAR(s.column(row, "leg_lengths_" + std::to_string(leg + 1)), legs[leg], 2e-3)
          << s.command << " row " << row << " leg " << leg + 1;
    EXPECT_GE(s.column(row, "Seconds"), 0.0);
  }
}

std::vector<std::vector<double>> column_points(std::initializer_list<double> values) {
  std::vector<std::vector<double>> points;
  for (double v : values) points.push_back({v});
  return points;
}

bool has_comment(const SpecScan& s, const std::string& text) {
  for (const auto& c : s.comments)
    if (c.find(text) != std::string::npos) return true;
  return false;
}

TEST(Scan, AscanWritesSpecAndCsvFilesThatAgreeWithTheReadback) {
  Daemon d("scan_ascan");
  const std::string spec = d.dir + "/run.spec", csv = d.dir + "/run.csv";
  const ProgramRun run = scan(d, {"-o", spec, "-o", csv, "ascan", "z", "-0.1", "0.1", "4", "0.05"});
  ASSERT_EQ(run.status, 0) << run.out << run.err;
  // Not a terminal: one plain progress line per point.
  for (int i = 1; i <= 5; ++i) EXPECT_NE(run.out.find("point " + std::to_string(i) + "/5  z="), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("scan 1 done: 5 points"), std::string::npos) << run.out;

  const SpecFile file = read_spec(spec);
  ASSERT_EQ(file.scans.size(), 1u);
  const SpecScan& s = file.scans[0];
  EXPECT_EQ(s.number, 1);
  EXPECT_EQ(s.command, "ascan  z -0.1 0.1  4 0.05");
  const std::vector<std::string> labels = {"z_set", "Time", "Seconds", "x", "y", "z", "theta", "phi", "psi",
                                           "leg_lengths_1", "leg_lengths_2", "leg_lengths_3", "leg_lengths_4",
                                           "leg_lengths_5", "leg_lengths_6"};
  EXPECT_EQ(s.labels, labels);
  ASSERT_EQ(s.start_positions.size(), 6u);
  EXPECT_NEAR(s.start_positions[2], 0.0, kStaticLinear);
  expect_rows(s, {"z"}, column_points({-0.1, -0.05, 0.0, 0.05, 0.1}));
  for (std::size_t row = 0; row < s.rows.size(); ++row) {
    EXPECT_GE(s.column(row, "Seconds"), 0.05);  // readings over the whole dwell
    if (row) {
      EXPECT_GT(s.column(row, "Time"), s.column(row - 1, "Time"));
    }
  }
  // The CSV file holds the same points.
  const CsvFile table = read_csv(csv);
  ASSERT_EQ(table.rows.size(), 5u);
  EXPECT_EQ(table.labels[0], "scan");
  EXPECT_EQ(table.labels[1], "point");
  for (std::size_t row = 0; row < 5; ++row) {
    EXPECT_EQ(table.column(row, "point"), static_cast<double>(row + 1));
    EXPECT_DOUBLE_EQ(table.column(row, "z_set"), s.column(row, "z_set"));
    EXPECT_NEAR(table.column(row, "x_set"), 0.0, kStaticLinear);  // unscanned axes: their set positions
    EXPECT_DOUBLE_EQ(table.column(row, "z"), s.column(row, "z"));
  }
  // An absolute scan stays at its last point.
  LineClient c = d.client();
  EXPECT_NEAR(read_value(c, "z"), 0.1, kStaticLinear);

  // A second scan into the same files: SPEC numbers it 2, CSV appends.
  const ProgramRun again = scan(d, {"-o", spec, "-o", csv, "--attrs", "x,y,z,theta,phi,psi,leg_lengths", "ascan", "z", "0", "0.1", "1", "0"});
  ASSERT_EQ(again.status, 0) << again.err;
  const SpecFile both = read_spec(spec);
  ASSERT_EQ(both.scans.size(), 2u);
  EXPECT_EQ(both.scans[1].number, 2);
  expect_rows(both.scans[1], {"z"}, column_points({0.0, 0.1}));
  const CsvFile longer = read_csv(csv);
  ASSERT_EQ(longer.rows.size(), 7u);
  EXPECT_EQ(longer.column(6, "scan"), 2.0);
}

// The decimals of a number as written ("753.9998": 4); -1 when it has an exponent.
int decimals_of(const std::string& number) {
  if (number.find_first_of("eE") != std::string::npos) return -1;
  const auto dot = number.find('.');
  return dot == std::string::npos ? 0 : static_cast<int>(number.size() - dot - 1);
}

TEST(Scan, DataFilesHoldNumbersAtTheirQuantitysResolution) {
  Daemon d("scan_rounding");
  const std::string spec = d.dir + "/run.spec";
  const ProgramRun run = scan(d, {"-o", spec, "ascan", "z", "0", "0.03", "3", "0.05"});
  ASSERT_EQ(run.status, 0) << run.out << run.err;
  const SpecFile file = read_spec(spec);
  ASSERT_EQ(file.scans.size(), 1u);
  const auto& labels = file.scans[0].labels;
  // At most: 1e-9 for the requested position, 1 us for times, 0.1 um (1e-4 mm) and 1e-6 deg for readings.
  auto most_decimals = [](const std::string& label) {
    if (label == "z_set") return 9;
    if (label == "Time" || label == "Seconds") return 6;
    if (label == "theta" || label == "phi" || label == "psi") return 6;
    return 4;  // mm: x y z leg_lengths_N
  };
  std::size_t rows = 0;
  for (const auto& line : lines_of(read_text(spec))) {
    if (line.empty() || line[0] == '#') {
      if (line.rfind("#P0 ", 0) == 0) {
        std::istringstream numbers(line.substr(4));
        std::string number;
        for (int axis = 0; numbers >> number; ++axis) {
          const int most = axis < 3 ? 4 : 6;
          EXPECT_TRUE(decimals_of(number) >= 0 && decimals_of(number) <= most) << "#P0 axis " << axis << ": " << number;
        }
      }
      continue;
    }
    ++rows;
    std::istringstream numbers(line);
    std::string number;
    for (std::size_t column = 0; numbers >> number; ++column) {
      ASSERT_LT(column, labels.size()) << line;
      const int decimals = decimals_of(number);
      EXPECT_TRUE(decimals >= 0 && decimals <= most_decimals(labels[column])) << labels[column] << ": " << number;
    }
  }
  EXPECT_EQ(rows, 4u);
  expect_rows(file.scans[0], {"z"}, column_points({0, 0.01, 0.02, 0.03}));
}

TEST(Scan, DscanIsRelativeAndReturnsToItsStart) {
  Daemon d("scan_dscan");
  LineClient c = d.client();
  move_to(c, {{"z", 0.3}, {"x", 0.1}});
  const std::string spec = d.dir + "/d.dat";
  const ProgramRun run = scan(d, {"--output", spec, "--settle", "0.01", "dscan", "z", "-0.1", "0.1", "2", "0"});
  ASSERT_EQ(run.status, 0) << run.err;
  EXPECT_NE(run.out.find("returning to the start: z=0.300000"), std::string::npos) << run.out;
  const SpecFile file = read_spec(spec);
  ASSERT_EQ(file.scans.size(), 1u);
  expect_rows(file.scans[0], {"z"}, column_points({0.2, 0.3, 0.4}), {{"x", 0.1}});
  EXPECT_TRUE(has_comment(file.scans[0], "returned to the start: z=0.300000"));
  EXPECT_TRUE(has_comment(file.scans[0], "settle 0.01 s"));
  EXPECT_NEAR(read_value(c, "z"), 0.3, kStaticLinear);
  EXPECT_NEAR(read_value(c, "x"), 0.1, kStaticLinear);
}

TEST(Scan, A2scanAndD2scanMoveTwoAxesTogether) {
  Daemon d("scan_two_axes");
  const std::string spec = d.dir + "/two.spec";
  ProgramRun run = scan(d, {"-o", spec, "a2scan", "x", "0", "0.2", "y", "0", "-0.1", "2", "0"});
  ASSERT_EQ(run.status, 0) << run.err;
  LineClient c = d.client();
  move_to(c, {{"x", 0}, {"y", 0}, {"theta", 0.02}, {"phi", 0}});
  run = scan(d, {"-o", spec, "d2scan", "theta", "-0.01", "0.01", "phi", "0.01", "-0.01", "2", "0"});
  ASSERT_EQ(run.status, 0) << run.err;
  const SpecFile file = read_spec(spec);
  ASSERT_EQ(file.scans.size(), 2u);
  expect_rows(file.scans[0], {"x", "y"}, {{0, 0}, {0.1, -0.05}, {0.2, -0.1}});
  expect_rows(file.scans[1], {"theta", "phi"}, {{0.01, 0.01}, {0.02, 0}, {0.03, -0.01}});
  EXPECT_NEAR(read_value(c, "theta"), 0.02, kStaticAngular);
  EXPECT_NEAR(read_value(c, "phi"), 0.0, kStaticAngular);
}

TEST(Scan, MeshNestsTheAxesAndSnakeReversesEveryOtherRow) {
  Daemon d("scan_mesh");
  const std::string spec = d.dir + "/mesh.spec";
  ProgramRun run = scan(d, {"-o", spec, "mesh", "x", "0", "0.2", "2", "y", "0", "0.1", "1", "0"});
  ASSERT_EQ(run.status, 0) << run.err;
  run = scan(d, {"-o", spec, "mesh", "x", "0", "0.2", "2", "y", "0", "0.1", "1", "0", "snake"});
  ASSERT_EQ(run.status, 0) << run.err;
  const SpecFile file = read_spec(spec);
  ASSERT_EQ(file.scans.size(), 2u);
  expect_rows(file.scans[0], {"x", "y"}, {{0, 0}, {0.1, 0}, {0.2, 0}, {0, 0.1}, {0.1, 0.1}, {0.2, 0.1}});
  EXPECT_EQ(file.scans[1].command, "mesh  x 0 0.2 2  y 0 0.1 1  0 snake");
  expect_rows(file.scans[1], {"x", "y"}, {{0, 0}, {0.1, 0}, {0.2, 0}, {0.2, 0.1}, {0.1, 0.1}, {0, 0.1}});
}

TEST(Scan, ListScanAndJsonScanFile) {
  Daemon d("scan_list_json");
  write_text(d.dir + "/points.txt", "# hand-picked points\nz x\n0.05 0\n0.1 0.02\n-0.05 -0.02\n");
  const std::string spec = d.dir + "/list.spec";
  ProgramRun run = scan(d, {"-o", spec, "lscan", d.dir + "/points.txt", "0"});
  ASSERT_EQ(run.status, 0) << run.err;
  SpecFile file = read_spec(spec);
  ASSERT_EQ(file.scans.size(), 1u);
  expect_rows(file.scans[0], {"z", "x"}, {{0.05, 0}, {0.1, 0.02}, {-0.05, -0.02}});

  // A campaign: several scans, outputs and settings from one file, run unattended.
  write_text(d.dir + "/campaign.json", R"({
    "output": ["campaign.spec", "campaign.csv"], "settle_s": 0, "attrs": ["x", "y", "z", "theta", "phi", "psi", "leg_lengths"],
    "scans": [
      {"type": "ascan", "axis": "y", "start": 0, "end": 0.1, "intervals": 2, "dwell": 0},
      {"command": "dscan z -0.05 0.05 1 0"},
      {"type": "lscan", "file": "points.txt", "dwell": 0}
    ]})");
  run = scan(d, {"--scan-file", d.dir + "/campaign.json"});
  ASSERT_EQ(run.status, 0) << run.err;
  file = read_spec(d.dir + "/campaign.spec");
  ASSERT_EQ(file.scans.size(), 3u);
  EXPECT_EQ(file.scans[0].number, 1);
  EXPECT_EQ(file.scans[2].number, 3);
  // The first list scan left the platform at its last point (z -0.05, x -0.02).
  expect_rows(file.scans[0], {"y"}, column_points({0, 0.05, 0.1}), {{"x", -0.02}, {"z", -0.05}});
  const double z0 = -0.05;
  EXPECT_NEAR(file.scans[1].start_positions.at(2), z0, kStaticLinear);
  expect_rows(file.scans[1], {"z"}, column_points({z0 - 0.05, z0 + 0.05}), {{"x", -0.02}, {"y", 0.1}});
  expect_rows(file.scans[2], {"z", "x"}, {{0.05, 0}, {0.1, 0.02}, {-0.05, -0.02}}, {{"y", 0.1}});
  EXPECT_EQ(read_csv(d.dir + "/campaign.csv").rows.size(), 8u);
}

TEST(Scan, DryRunChecksEveryPointAndMovesNothing) {
  Daemon d("scan_dry_run");
  const std::string spec = d.dir + "/never.spec";
  ProgramRun run = scan(d, {"--dry-run", "-o", spec, "ascan", "z", "0", "1", "4", "0.5"});
  ASSERT_EQ(run.status, 0) << run.out << run.err;
  EXPECT_NE(run.out.find("plan: ascan  z 0 1  4 0.5"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("5 points, all reachable; estimated duration"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("dwell 2.5 s"), std::string::npos) << run.out;
  EXPECT_EQ(run.out.find(" NO "), std::string::npos) << run.out;
  EXPECT_FALSE(std::filesystem::exists(spec));
  LineClient c = d.client();
  EXPECT_NEAR(read_value(c, "z"), 0.0, kStaticLinear);

  run = scan(d, {"-n", "ascan", "z", "38", "42", "2", "0"});
  EXPECT_EQ(run.status, 3) << run.out << run.err;
  EXPECT_NE(run.out.find("NO"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("z = 42 mm is above the maximum 40 mm"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("3 points, 1 unreachable"), std::string::npos) << run.out;
  EXPECT_NEAR(read_value(c, "z"), 0.0, kStaticLinear);
}

TEST(Scan, ARefusedPointStopsTheScanBeforeMoving) {
  Daemon d("scan_refused");
  const std::string spec = d.dir + "/refused.spec";
  // Checked first (the default): nothing moves at all.
  ProgramRun run = scan(d, {"-o", spec, "ascan", "z", "0", "50", "2", "0.1"});
  EXPECT_EQ(run.status, 3) << run.out << run.err;
  EXPECT_NE(run.err.find("point 3 of 3 (z=50.000000) is unreachable: z = 50 mm is above the maximum 40 mm"),
            std::string::npos) << run.err;
  EXPECT_NE(run.err.find("Nothing was moved"), std::string::npos) << run.err;
  EXPECT_TRUE(read_spec(spec).scans.empty());
  LineClient c = d.client();
  EXPECT_NEAR(read_value(c, "z"), 0.0, kStaticLinear);
  json r = ask(c, {{"id", 2}, {"op", "read"}, {"attrs", {"diagnostics"}}});
  EXPECT_EQ(r["values"]["diagnostics"]["value"]["supervisor"]["moves"], 0) << r.dump();

  // Unchecked: the points before it are measured; the daemon refuses the move to it.
  run = scan(d, {"-o", spec, "--no-check", "ascan", "x", "9", "10.5", "2", "0"});
  EXPECT_EQ(run.status, 3) << run.out << run.err;
  EXPECT_NE(run.err.find("point 3 of 3 (x=10.500000) refused: OUT_OF_RANGE: x = 10.5 mm is above the maximum 10 mm"),
            std::string::npos) << run.err;
  const SpecFile file = read_spec(spec);
  ASSERT_EQ(file.scans.size(), 1u);
  expect_rows(file.scans[0], {"x"}, column_points({9, 9.75}));
  EXPECT_TRUE(has_comment(file.scans[0], "point 3 (x=10.500000) refused: OUT_OF_RANGE"));
  EXPECT_NEAR(read_value(c, "x"), 9.75, kStaticLinear);
}

TEST(Scan, InterruptedDscanStopsAndReturnsToItsStart) {
  Daemon d("scan_interrupt");
  LineClient c = d.client();
  move_to(c, {{"z", 0.2}});
  const std::string spec = d.dir + "/interrupted.spec";
  ChildProcess scanner(client_path("hexapod-scan"),
                       {"--port", std::to_string(d.port), "-o", spec, "dscan", "z", "-0.5", "0.5", "40", "0.05"},
                       d.dir + "/scan.err");
  ASSERT_TRUE(scanner.wait_for("point 3/41", std::chrono::milliseconds(30000)).has_value());
  scanner.signal(SIGINT);
  const auto status = scanner.wait(std::chrono::milliseconds(30000));
  ASSERT_TRUE(status.has_value());
  EXPECT_EQ(*status, 130) << read_text(d.dir + "/scan.err");
  EXPECT_NE(read_text(d.dir + "/scan.err").find("interrupted after"), std::string::npos);
  EXPECT_EQ(state_of(c), "ON");
  EXPECT_NEAR(read_value(c, "z"), 0.2, kStaticLinear);
  const SpecFile file = read_spec(spec);
  ASSERT_EQ(file.scans.size(), 1u);
  const SpecScan& s = file.scans[0];
  ASSERT_GE(s.rows.size(), 3u);
  ASSERT_LT(s.rows.size(), 41u);
  std::vector<std::vector<double>> expected;
  for (std::size_t i = 0; i < s.rows.size(); ++i) expected.push_back({0.2 - 0.5 + 0.025 * static_cast<double>(i)});
  expect_rows(s, {"z"}, expected);
  EXPECT_TRUE(has_comment(s, "scan interrupted by the user after"));
  EXPECT_TRUE(has_comment(s, "returned to the start: z=0.200000"));
}

TEST(Scan, ShowsAProgressBarOnATerminal) {
  Daemon d("scan_bar");
  PtyProgram pty(client_path("hexapod-scan"), {"--port", std::to_string(d.port), "ascan", "z", "0", "0.1", "2", "0"}, d.dir);
  ASSERT_TRUE(pty.expect("scan 1 done: 3 points")) << pty.output();
  EXPECT_EQ(pty.wait(std::chrono::milliseconds(15000)), std::optional<int>(0));
  EXPECT_NE(pty.output().find("[##############################] 3/3 points"), std::string::npos) << pty.output();
  EXPECT_NE(pty.output().find("remaining"), std::string::npos);
  EXPECT_EQ(pty.output().find("point 1/3"), std::string::npos) << "no plain lines on a terminal";
}

TEST(Scan, BadArgumentsAreUsageErrors) {
  Daemon d("scan_usage");
  ProgramRun run = scan(d, {"ascan", "z", "0", "1"});
  EXPECT_EQ(run.status, 2);
  EXPECT_NE(run.err.find("INTERVALS is missing"), std::string::npos) << run.err;
  run = scan(d, {"-o", d.dir + "/data.txt", "ascan", "z", "0", "0.1", "1", "0"});
  EXPECT_EQ(run.status, 2);
  EXPECT_NE(run.err.find(".spec or .dat (SPEC), .csv"), std::string::npos) << run.err;
  run = scan(d, {"--attrs", "z,no_such", "ascan", "z", "0", "0.1", "1", "0"});
  EXPECT_EQ(run.status, 2);
  EXPECT_NE(run.err.find("UNKNOWN_ATTRIBUTE"), std::string::npos) << run.err;
  LineClient c = d.client();
  EXPECT_NEAR(read_value(c, "z"), 0.0, kStaticLinear);  // refused before moving
}

}  // namespace
}  // namespace hexapod::test
