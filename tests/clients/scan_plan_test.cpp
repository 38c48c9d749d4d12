// Scan definitions and data files, without a daemon: the points each SPEC scan
// visits, the files it reads, and the SPEC and CSV files it writes.
#include <gtest/gtest.h>

#include <filesystem>

#include "../integration/process.hpp"
#include "client_support.hpp"
#include "hexapod/clients/scan_plan.hpp"
#include "hexapod/clients/scan_writer.hpp"

namespace hexapod::test {
namespace {

using clients::ScanKind;
using clients::ScanSpec;

ScanSpec parse(const std::vector<std::string>& words) {
  auto spec = clients::parse_scan_words(words);
  EXPECT_TRUE(spec.ok()) << spec.error().desc;
  return spec.ok() ? spec.value() : ScanSpec{};
}

std::string parse_error(const std::vector<std::string>& words) {
  auto spec = clients::parse_scan_words(words);
  EXPECT_FALSE(spec.ok());
  return spec.ok() ? "" : spec.error().desc;
}

TEST(ScanPlan, AscanVisitsIntervalsPlusOneEvenlySpacedPoints) {
  const ScanSpec spec = parse({"ascan", "z", "-0.1", "0.1", "4", "0.5"});
  EXPECT_EQ(spec.kind, ScanKind::ascan);
  EXPECT_EQ(spec.axes(), std::vector<std::string>{"z"});
  EXPECT_DOUBLE_EQ(spec.dwell_s, 0.5);
  EXPECT_EQ(spec.command_line(), "ascan  z -0.1 0.1  4 0.5");
  const auto points = clients::scan_points(spec, {7.0});  // an absolute scan ignores the origin
  const std::vector<double> expected = {-0.1, -0.05, 0.0, 0.05, 0.1};
  ASSERT_EQ(points.size(), expected.size());
  for (std::size_t i = 0; i < expected.size(); ++i) {
    ASSERT_EQ(points[i].size(), 1u);
    EXPECT_DOUBLE_EQ(points[i][0], expected[i]) << i;  // 0.05 exactly, not 0.05000000000000002
  }
}

TEST(ScanPlan, DscanIsRelativeToTheOrigin) {
  const ScanSpec spec = parse({"dscan", "theta", "-0.01", "0.01", "2", "0"});
  EXPECT_TRUE(spec.relative());
  const auto points = clients::scan_points(spec, {0.5});
  ASSERT_EQ(points.size(), 3u);
  EXPECT_DOUBLE_EQ(points[0][0], 0.49);
  EXPECT_DOUBLE_EQ(points[1][0], 0.5);
  EXPECT_DOUBLE_EQ(points[2][0], 0.51);
}

TEST(ScanPlan, A2scanAndD2scanMoveTwoAxesTogether) {
  const ScanSpec a = parse({"a2scan", "x", "0", "1", "y", "2", "0", "2", "0.1"});
  EXPECT_EQ(a.axes(), (std::vector<std::string>{"x", "y"}));
  const auto points = clients::scan_points(a, {0, 0});
  ASSERT_EQ(points.size(), 3u);
  EXPECT_EQ(points[0], (std::vector<double>{0, 2}));
  EXPECT_EQ(points[1], (std::vector<double>{0.5, 1}));
  EXPECT_EQ(points[2], (std::vector<double>{1, 0}));
  const ScanSpec d = parse({"d2scan", "x", "-1", "1", "psi", "-0.1", "0.1", "1", "0"});
  const auto relative = clients::scan_points(d, {3, 1});
  ASSERT_EQ(relative.size(), 2u);
  EXPECT_EQ(relative[0], (std::vector<double>{2, 0.9}));
  EXPECT_EQ(relative[1], (std::vector<double>{4, 1.1}));
}

TEST(ScanPlan, MeshRunsTheFirstAxisInsideAndSnakeReversesEveryOtherRow) {
  const ScanSpec spec = parse({"mesh", "x", "0", "2", "2", "y", "0", "1", "1", "0.1"});
  const std::vector<std::vector<double>> raster = {{0, 0}, {1, 0}, {2, 0}, {0, 1}, {1, 1}, {2, 1}};
  EXPECT_EQ(clients::scan_points(spec, {}), raster);
  const ScanSpec snake = parse({"mesh", "x", "0", "2", "2", "y", "0", "1", "1", "0.1", "snake"});
  EXPECT_TRUE(snake.snake);
  EXPECT_EQ(snake.command_line(), "mesh  x 0 2 2  y 0 1 1  0.1 snake");
  const std::vector<std::vector<double>> boustrophedon = {{0, 0}, {1, 0}, {2, 0}, {2, 1}, {1, 1}, {0, 1}};
  EXPECT_EQ(clients::scan_points(snake, {}), boustrophedon);
}

TEST(ScanPlan, MistakesNameTheFieldAndTheUsage) {
  EXPECT_NE(parse_error({"ascan", "q", "0", "1", "2", "0.1"}).find("'q' is not an axis"), std::string::npos);
  EXPECT_NE(parse_error({"ascan", "z", "0", "1", "2"}).find("DWELL is missing"), std::string::npos);
  EXPECT_NE(parse_error({"ascan", "z", "0", "one", "2", "0.1"}).find("END 'one'"), std::string::npos);
  EXPECT_NE(parse_error({"ascan", "z", "0", "1", "-2", "0.1"}).find("INTERVALS"), std::string::npos);
  EXPECT_NE(parse_error({"ascan", "z", "0", "1", "2", "-0.1"}).find("dwell"), std::string::npos);
  EXPECT_NE(parse_error({"ascan", "z", "0", "nan", "2", "0.1"}).find("finite"), std::string::npos);
  EXPECT_NE(parse_error({"a2scan", "x", "0", "1", "x", "0", "1", "2", "0.1"}).find("twice"), std::string::npos);
  EXPECT_NE(parse_error({"ascan", "z", "0", "1", "2", "0.1", "extra"}).find("unexpected 'extra'"), std::string::npos);
  EXPECT_NE(parse_error({"cscan", "z"}).find("unknown scan 'cscan'"), std::string::npos);
  EXPECT_NE(parse_error({}).find("no scan"), std::string::npos);
  EXPECT_NE(parse_error({"ascan", "z", "0", "1", "2000000", "0"}).find("more than"), std::string::npos);
}

TEST(ScanPlan, ListFilesNameTheirAxesFirst) {
  const std::string dir = scratch_dir("scan_plan_list");
  write_text(dir + "/points.txt", "# a comment\n\nx z   # the axes\n0 0\n0.1, -0.2\n\t0.2\t-0.4\n");
  auto spec = clients::parse_scan_words({"lscan", "points.txt", "0.25"}, dir);
  ASSERT_TRUE(spec.ok()) << spec.error().desc;
  EXPECT_EQ(spec.value().kind, ScanKind::lscan);
  EXPECT_EQ(spec.value().axes(), (std::vector<std::string>{"x", "z"}));
  EXPECT_DOUBLE_EQ(spec.value().dwell_s, 0.25);
  const std::vector<std::vector<double>> expected = {{0, 0}, {0.1, -0.2}, {0.2, -0.4}};
  EXPECT_EQ(clients::scan_points(spec.value(), {}), expected);

  write_text(dir + "/bad.txt", "x z\n1 2 3\n");
  auto bad = clients::load_list_scan(dir + "/bad.txt", 0);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().desc.find("bad.txt:2: 3 values for 2 axes"), std::string::npos) << bad.error().desc;
  write_text(dir + "/noaxis.txt", "1 2\n");
  EXPECT_FALSE(clients::load_list_scan(dir + "/noaxis.txt", 0).ok());
  EXPECT_FALSE(clients::load_list_scan(dir + "/missing.txt", 0).ok());
}

TEST(ScanPlan, JsonScanFilesHoldScansAndOptions) {
  const std::string dir = scratch_dir("scan_plan_json");
  write_text(dir + "/points.txt", "y\n0.1\n0.2\n");
  write_text(dir + "/campaign.json", R"({
    "settle_s": 0.05, "attrs": ["z", "leg_lengths"], "output": ["run.spec", "run.csv"], "move_timeout_s": 30,
    "scans": [
      {"type": "ascan", "axis": "z", "start": 0, "end": 0.2, "intervals": 2, "dwell": 0.1},
      {"type": "d2scan", "axes": [{"axis": "x", "start": -0.1, "end": 0.1}, {"axis": "y", "start": 0, "end": 0.1}],
       "intervals": 2, "dwell": 0},
      {"type": "mesh", "axes": [{"axis": "x", "start": 0, "end": 0.1, "intervals": 1},
                                {"axis": "y", "start": 0, "end": 0.1, "intervals": 1}], "snake": true, "dwell": 0},
      {"type": "lscan", "axes": ["x", "z"], "points": [[0, 0], [0.1, 0.1]], "dwell": 0},
      {"type": "lscan", "file": "points.txt", "dwell": 0},
      {"command": "dscan phi -0.01 0.01 2 0"}
    ]})");
  auto file = clients::load_scan_file(dir + "/campaign.json");
  ASSERT_TRUE(file.ok()) << file.error().desc;
  const auto& scans = file.value().scans;
  ASSERT_EQ(scans.size(), 6u);
  EXPECT_EQ(scans[0].kind, ScanKind::ascan);
  EXPECT_EQ(scans[1].kind, ScanKind::d2scan);
  EXPECT_EQ(scans[2].kind, ScanKind::mesh);
  EXPECT_TRUE(scans[2].snake);
  EXPECT_EQ(scans[3].list_points.size(), 2u);
  EXPECT_EQ(scans[4].axes(), std::vector<std::string>{"y"});
  EXPECT_EQ(scans[5].kind, ScanKind::dscan);
  const auto& options = file.value().options;
  EXPECT_DOUBLE_EQ(options.settle_s.value_or(-1), 0.05);
  EXPECT_DOUBLE_EQ(options.move_timeout_s.value_or(-1), 30);
  EXPECT_EQ(options.attrs, (std::vector<std::string>{"z", "leg_lengths"}));
  ASSERT_EQ(options.outputs.size(), 2u);
  EXPECT_EQ(options.outputs[0], (std::filesystem::path(dir) / "run.spec").string());  // beside the scan file

  write_text(dir + "/bad.json", R"({"scans": [{"type": "ascan", "axis": "z", "start": 0, "intervals": 2, "dwell": 0}]})");
  auto bad = clients::load_scan_file(dir + "/bad.json");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().desc.find("scans[0]: \"end\" is required"), std::string::npos) << bad.error().desc;
  write_text(dir + "/notjson.json", "{");
  EXPECT_FALSE(clients::load_scan_file(dir + "/notjson.json").ok());
}

clients::ScanHeader header_for(int number, std::vector<std::string> data_labels, std::vector<std::string> axes = {"z"}) {
  clients::ScanHeader h;
  h.number = number;
  h.command = "ascan  z 0 1  1 0.1";
  h.dwell_s = 0.1;
  h.start_epoch = 1765000000;
  h.motor_names = {"x", "y", "z", "theta", "phi", "psi"};
  h.motor_positions = {0, 0, 0.5, 0, 0, 0};
  h.scanned_axes = std::move(axes);
  h.data_labels = std::move(data_labels);
  h.comments = {"a comment"};
  return h;
}

clients::ScanPoint point_at(double z, double time_s, std::vector<double> data) {
  clients::ScanPoint p;
  p.requested = {z};
  p.set_pose = {0, 0, z, 0, 0, 0};
  p.time_s = time_s;
  p.counted_s = 0.1;
  p.data = std::move(data);
  return p;
}

TEST(ScanWriter, SpecFilesHaveTheirHeadersAndContinueScanNumbersWhenAppended) {
  const std::string dir = scratch_dir("scan_writer_spec");
  const std::string path = dir + "/data.spec";
  {
    auto writer = clients::open_scan_writer(path, "test file");
    ASSERT_TRUE(writer.ok()) << writer.error().desc;
    EXPECT_EQ(writer.value()->next_scan_number(), 1);
    ASSERT_TRUE(writer.value()->begin(header_for(1, {"z", "leg_lengths_1"})).ok());
    ASSERT_TRUE(writer.value()->point(point_at(0.0, 0.5, {1e-7, 754})).ok());
    // Flushed at once: the line is in the file while the writer is still open.
    EXPECT_NE(read_text(path).find("\n0 0.5 0.1 1e-07 754\n"), std::string::npos) << read_text(path);
    ASSERT_TRUE(writer.value()->point(point_at(1.0, 1.25, {0.9999999, 755})).ok());
    ASSERT_TRUE(writer.value()->comment("done").ok());
  }
  {
    auto writer = clients::open_scan_writer(path, "ignored: the file has its header");
    ASSERT_TRUE(writer.ok());
    EXPECT_EQ(writer.value()->next_scan_number(), 2);
    ASSERT_TRUE(writer.value()->begin(header_for(2, {"z", "leg_lengths_1"})).ok());
    ASSERT_TRUE(writer.value()->point(point_at(2.0, 0.1, {2.0, 756})).ok());
  }
  const SpecFile spec = read_spec(path);
  ASSERT_GE(spec.header.size(), 5u);
  EXPECT_EQ(spec.header[0], "#F " + std::filesystem::absolute(path).string());
  EXPECT_EQ(spec.header[1].rfind("#E ", 0), 0u);
  EXPECT_EQ(spec.header[2].rfind("#D ", 0), 0u);
  EXPECT_EQ(spec.header[3], "#C test file");
  EXPECT_EQ(spec.header[4], "#O0 x  y  z  theta  phi  psi");
  ASSERT_EQ(spec.scans.size(), 2u);
  EXPECT_EQ(spec.scans[0].number, 1);
  EXPECT_EQ(spec.scans[0].command, "ascan  z 0 1  1 0.1");
  EXPECT_EQ(spec.scans[0].labels, (std::vector<std::string>{"z_set", "Time", "Seconds", "z", "leg_lengths_1"}));
  EXPECT_EQ(spec.scans[0].start_positions, (std::vector<double>{0, 0, 0.5, 0, 0, 0}));
  ASSERT_EQ(spec.scans[0].rows.size(), 2u);
  EXPECT_DOUBLE_EQ(spec.scans[0].column(1, "z"), 0.9999999);  // every digit kept
  EXPECT_DOUBLE_EQ(spec.scans[0].column(1, "z_set"), 1.0);
  EXPECT_EQ(spec.scans[0].comments, (std::vector<std::string>{"a comment", "done"}));
  EXPECT_EQ(spec.scans[1].number, 2);
  const std::string text = read_text(path);
  EXPECT_NE(text.find("#T 0.1  (Seconds)\n"), std::string::npos);
  EXPECT_NE(text.find("#N 5\n#L z_set  Time  Seconds  z  leg_lengths_1\n"), std::string::npos);
  EXPECT_EQ(text.find("ignored"), std::string::npos);
}

TEST(ScanWriter, CsvFilesHoldEveryScanOfACampaignUnderOneHeader) {
  const std::string dir = scratch_dir("scan_writer_csv");
  const std::string path = dir + "/data.csv";
  {
    auto writer = clients::open_scan_writer(path, "");
    ASSERT_TRUE(writer.ok());
    ASSERT_TRUE(writer.value()->begin(header_for(1, {"z"})).ok());
    ASSERT_TRUE(writer.value()->point(point_at(0.0, 0, {1e-9})).ok());
    ASSERT_TRUE(writer.value()->point(point_at(1.0, 1, {1.0})).ok());
  }
  {
    // Another scanned axis, the same columns: the six set positions are always there.
    auto writer = clients::open_scan_writer(path, "");
    ASSERT_TRUE(writer.ok());
    EXPECT_EQ(writer.value()->next_scan_number(), 2);
    ASSERT_TRUE(writer.value()->begin(header_for(2, {"z"}, {"x"})).ok());
    clients::ScanPoint p = point_at(2.0, 0, {2.0});
    p.set_pose[0] = 0.5;
    ASSERT_TRUE(writer.value()->point(p).ok());
  }
  EXPECT_EQ(read_text(path),
            "scan,point,x_set,y_set,z_set,theta_set,phi_set,psi_set,Time,Seconds,z\n"
            "1,1,0,0,0,0,0,0,0,0.1,1e-09\n"
            "1,2,0,0,1,0,0,0,1,0.1,1\n"
            "2,1,0.5,0,2,0,0,0,0,0.1,2\n");
  auto other = clients::open_scan_writer(path, "");
  ASSERT_TRUE(other.ok());
  auto refused = other.value()->begin(header_for(3, {"x", "leg_lengths_1"}));
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.error().desc.find("other columns"), std::string::npos);
  EXPECT_FALSE(clients::open_scan_writer(dir + "/data.txt", "").ok());
  EXPECT_EQ(clients::data_format_of("a.dat"), clients::DataFormat::spec);
  EXPECT_EQ(clients::data_format_of("a.spec"), clients::DataFormat::spec);
  EXPECT_EQ(clients::data_format_of("a.csv"), clients::DataFormat::csv);
}

TEST(ScanWriter, MeasuredNumbersAreRoundedToTheirQuantitysResolution) {
  EXPECT_EQ(clients::data_number(753.9997999999999, clients::data_step("mm")), "753.9998");
  EXPECT_EQ(clients::data_number(-1.1e-13, clients::data_step("mm")), "0");  // not "-0", not "-1.1e-13"
  EXPECT_EQ(clients::data_number(754.0, clients::data_step("mm")), "754");
  EXPECT_EQ(clients::data_number(-7.718033695851864e-06, clients::data_step("deg")), "-0.000008");
  EXPECT_EQ(clients::data_number(0.5000000000000001, clients::data_step("deg")), "0.5");
  EXPECT_EQ(clients::data_number(0.1 + 0.2, 0.0), "0.30000000000000004");  // no step: every digit
  EXPECT_EQ(clients::data_step("mm"), 1e-4);
  EXPECT_EQ(clients::data_step("deg"), 1e-6);
  EXPECT_EQ(clients::data_step("Hz"), 0.0);

  const std::string dir = scratch_dir("scan_writer_rounding");
  clients::ScanHeader h = header_for(1, {"z", "phi", "leg_lengths_1", "estimate_rate"});
  h.motor_positions = {-1.1e-13, 9.367736844789991e-05, 0.30000000000000004, 1.6e-15, -7.718033695851864e-06, 0};
  h.motor_steps = {1e-4, 1e-4, 1e-4, 1e-6, 1e-6, 1e-6};
  h.data_steps = {1e-4, 1e-6, 1e-4, 0};
  clients::ScanPoint p = point_at(0.05000000000000002, 0.029529723456, {0.30000000000000004, 1.6e-15, 753.9997999999999, 999.5});
  p.counted_s = 0.10010011;
  p.set_pose = {1.3552527156068805e-20, 9.367736844789991e-05, 0.05000000000000002, 0, 0, 0};
  {
    auto spec = clients::open_scan_writer(dir + "/data.spec", "");
    auto csv = clients::open_scan_writer(dir + "/data.csv", "");
    ASSERT_TRUE(spec.ok() && csv.ok());
    for (auto* writer : {spec.value().get(), csv.value().get()}) {
      ASSERT_TRUE(writer->begin(h).ok());
      ASSERT_TRUE(writer->point(p).ok());
    }
  }
  const std::string spec_text = read_text(dir + "/data.spec");
  EXPECT_NE(spec_text.find("\n#P0 0 0.0001 0.3 0 -0.000008 0\n"), std::string::npos) << spec_text;
  EXPECT_NE(spec_text.find("\n0.05 0.02953 0.1001 0.3 0 753.9998 999.5\n"), std::string::npos) << spec_text;
  EXPECT_NE(read_text(dir + "/data.csv").find("\n1,1,0,0.000093677,0.05,0,0,0,0.02953,0.1001,0.3,0,753.9998,999.5\n"),
            std::string::npos)
      << read_text(dir + "/data.csv");
}

}  // namespace
}  // namespace hexapod::test
