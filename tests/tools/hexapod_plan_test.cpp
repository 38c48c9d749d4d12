// hexapod-plan as a script would use it: run the built program, parse its JSON,
// compare with the spec's time-optimal lower bounds; check refusals and exit statuses.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <sys/wait.h>
#include <unistd.h>

namespace {

using ::testing::HasSubstr;
using nlohmann::json;

struct ProcessResult {
  int exit_code = -1;
  std::string out;
  std::string err;
};

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  std::stringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

ProcessResult run(const std::string& arguments) {
  char err_path[] = "/tmp/hexapod_plan_test_XXXXXX";
  const int fd = mkstemp(err_path);
  if (fd < 0) return {};
  close(fd);
  const std::string command = std::string("'") + HEXAPOD_PLAN_PATH + "' " + arguments + " 2>'" + err_path + "'";
  ProcessResult result;
  FILE* pipe = popen(command.c_str(), "r");
  if (!pipe) return result;
  char buffer[4096];
  std::size_t n;
  while ((n = fread(buffer, 1, sizeof buffer, pipe)) > 0) result.out.append(buffer, n);
  const int status = pclose(pipe);
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  result.err = read_file(err_path);
  std::remove(err_path);
  return result;
}

json parse_one_line(const ProcessResult& r) {
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << r.out;
  return json::parse(r.out);
}

TEST(HexapodPlan, ThesisMovesNearTheirLowerBounds) {
  struct Case {
    const char* to;
    double bound_s;  // m3-hexapod.md
  } cases[] = {{"0.1 0.1 0.1 0 0 0", 0.52}, {"1 1 1 0 0 0", 1.97}, {"0 0 4 0 0 0", 4.70}, {"0 0 0 0 0 1.5", 3.08}};
  for (const auto& c : cases) {
    const ProcessResult r = run(std::string("0 0 0 0 0 0 -- ") + c.to);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const json j = parse_one_line(r);
    EXPECT_EQ(j["status"], "ok");
    EXPECT_NEAR(j["lower_bound_s"].get<double>(), c.bound_s, 0.005) << c.to;
    EXPECT_GE(j["duration_s"].get<double>(), j["lower_bound_s"].get<double>());
    EXPECT_LE(j["duration_s"].get<double>(), 1.05 * j["lower_bound_s"].get<double>()) << c.to;
    EXPECT_GE(j["segments"].get<int>(), 1);
    EXPECT_LE(j["segments"].get<int>(), 256);
    EXPECT_LE(j["max_pose_error_nm"].get<double>(), 1.0);
    EXPECT_LE(j["max_angle_error_nrad"].get<double>(), 1.0);
    EXPECT_GE(j["limiting_leg"].get<int>(), 1);
    EXPECT_LE(j["limiting_leg"].get<int>(), 6);
  }
}

TEST(HexapodPlan, TableHoldsTheGalilEntries) {
  const ProcessResult r = run("--table 0 0 0 0 0 0 -- 4 0 0 0 0 0");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json j = parse_one_line(r);
  ASSERT_EQ(j["cam_moves"].size(), 1u);
  const json& cam = j["cam_moves"][0];
  const int segments = cam["segments"];
  ASSERT_EQ(cam["ET_steps"].size(), std::size_t(segments + 1));
  EXPECT_EQ(cam["master"]["PA"].get<long long>(), cam["EP"].get<long long>() * segments);
  EXPECT_EQ(cam["master"]["AC"].get<long long>() % 1024, 0);
  // Leg 1 of x = 4 mm: +1.102670619 mm (spec), 220534 steps, the last ET entry.
  EXPECT_EQ(cam["ET_steps"][segments][0].get<long long>(), 220534);
  EXPECT_EQ(j["legs"][0]["end_counts"].get<long long>(), 11027);
  EXPECT_EQ(j["legs"][0]["end_steps"].get<long long>(), 220534);
}

TEST(HexapodPlan, PvtModeAndSCurve) {
  const ProcessResult r = run("--mode pvt --profile s_curve -1 0 0 0 0 0 -- 1 0 -2 0 0 0.5");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json j = parse_one_line(r);
  EXPECT_EQ(j["mode"], "pvt");
  EXPECT_EQ(j["profile"], "s_curve");
  EXPECT_GT(j["pvt"]["segments"].get<int>(), 0);
  EXPECT_EQ(j["pvt"]["chunks"].get<int>(), 1);
  EXPECT_TRUE(j["cam_moves"].empty());
}

TEST(HexapodPlan, BacklashTakeUp) {
  const ProcessResult r = run("--last-direction -1 -1 -1 -1 -1 -1 0 0 0 0 0 0 -- 0 0 1 0 0 0");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json j = parse_one_line(r);
  EXPECT_GT(j["take_up"]["duration_s"].get<double>(), 0.1);
  EXPECT_EQ(j["take_up"]["steps"][4].get<long long>(), 1436);  // 7.18 um at 200000 steps/mm
}

TEST(HexapodPlan, RefusedMovesExitTwoWithTheReason) {
  const ProcessResult r = run("0 0 0 0 0 0 -- 11 0 0 0 0 0");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("x = 11 mm is above the maximum 10 mm"));
  const json j = parse_one_line(r);
  EXPECT_EQ(j["status"], "unreachable");
  ASSERT_EQ(j["reasons"].size(), 1u);
  EXPECT_EQ(j["reasons"][0]["axis"], "x");
  EXPECT_EQ(j["reasons"][0]["where"], "end");

  const ProcessResult fast = run("--speed 2 0 0 0 0 0 0 -- 1 0 0 0 0 0");
  EXPECT_EQ(fast.exit_code, 2);
  EXPECT_THAT(fast.err, HasSubstr("above the configured 0.9"));
}

TEST(HexapodPlan, UsageAndConfigurationErrors) {
  EXPECT_EQ(run("0 0 0 0 0 0 1 0 0 0 0 0").exit_code, 2);  // no --
  EXPECT_EQ(run("0 0 0 0 0 -- 1 0 0 0 0 0").exit_code, 2);  // five values before
  EXPECT_EQ(run("0 0 0 0 0 0 -- 1 0 0 0 0").exit_code, 2);  // five after
  EXPECT_EQ(run("0 0 0 0 0 0 -- 1 0 0 0 0 nan").exit_code, 2);
  EXPECT_EQ(run("--profile bogus 0 0 0 0 0 0 -- 1 0 0 0 0 0").exit_code, 2);
  const ProcessResult missing = run("--config /nonexistent/m3.json 0 0 0 0 0 0 -- 1 0 0 0 0 0");
  EXPECT_EQ(missing.exit_code, 2);
  EXPECT_THAT(missing.err, HasSubstr("bad configuration"));
}

}  // namespace
