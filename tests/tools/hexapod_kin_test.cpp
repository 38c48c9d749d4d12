// hexapod-kin as a script would use it: run the built program, parse its JSON and
// compare with the M3 spec's reference values; check the exit statuses.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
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

// Runs hexapod-kin with `arguments` (already shell-quoted where needed).
ProcessResult run(const std::string& arguments) {
  char err_path[] = "/tmp/hexapod_kin_test_XXXXXX";
  const int fd = mkstemp(err_path);
  if (fd < 0) return {};
  close(fd);
  const std::string command = std::string("'") + HEXAPOD_KIN_PATH + "' " + arguments + " 2>'" + err_path + "'";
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

struct Reference {
  std::array<double, 6> pose_mm_deg;
  std::array<double, 6> deltas_mm;
};
// ../shared/spec/m3-hexapod.md, computed independently of this project.
const Reference kReferences[] = {
    {{4, 0, 0, 0, 0, 0}, {1.102670619, 0.202995205, -0.888588603, 0.909794595, -0.184798524, -1.083508498}},
    {{0, 0, 4, 0, 0, 0}, {3.826794971, 3.825551150, 3.827556886, 3.827556886, 3.825551150, 3.826794971}},
    {{0, 0, 0, 0, 1.5, 0}, {-5.628404472, -3.048659409, 8.657116807, 8.657116807, -3.048659409, -5.628404472}},
    {{0, 0, 0, 0, 0, 1.5}, {2.365084888, -2.296448999, 2.365819421, -2.294477249, 2.363761738, -2.295270904}},
};
const char* kAxes[6] = {"x", "y", "z", "theta", "phi", "psi"};

template <typename Values>
std::string words(const Values& values) {
  std::string out;
  char text[40];
  for (double v : values) {
    std::snprintf(text, sizeof text, "%.17g ", v);
    out += text;
  }
  return out;
}

TEST(HexapodKin, InverseReproducesTheSpecReferenceValues) {
  for (const auto& ref : kReferences) {
    const ProcessResult r = run("ik " + words(ref.pose_mm_deg));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_EQ(r.err, "");
    const json out = parse_one_line(r);
    ASSERT_EQ(out["leg_lengths_mm"].size(), 6u);
    ASSERT_EQ(out["leg_deltas_mm"].size(), 6u);
    for (int i = 0; i < 6; ++i) {
      EXPECT_NEAR(out["leg_deltas_mm"][i].get<double>(), ref.deltas_mm[i], 0.6e-9) << "leg " << i + 1;
      EXPECT_NEAR(out["leg_lengths_mm"][i].get<double>(), 754.0 + ref.deltas_mm[i], 0.6e-9) << "leg " << i + 1;
    }
    EXPECT_EQ(out["reachable"], true);
    EXPECT_EQ(out["reasons"], json::array());
  }
}

TEST(HexapodKin, ForwardRecoversTheSpecReferencePoses) {
  for (const auto& ref : kReferences) {
    const ProcessResult r = run("fk " + words(ref.deltas_mm));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const json out = parse_one_line(r);
    EXPECT_EQ(out["status"], "converged");
    EXPECT_GE(out["iterations"].get<int>(), 1);
    EXPECT_LE(out["residual_mm"].get<double>(), 1e-9);
    // The reference lengths carry 9 decimals, so the pose is exact to about 1e-8.
    for (int a = 0; a < 6; ++a)
      EXPECT_NEAR(out["pose"][kAxes[a]].get<double>(), ref.pose_mm_deg[a], 1e-7) << kAxes[a];
  }
}

TEST(HexapodKin, PrintedDigitsAreEnoughForAnExactRoundTrip) {
  const std::array<double, 6> pose = {-7.25, 3.5, 31.125, 1.75, -1.25, 0.625};
  const json ik = parse_one_line(run("ik " + words(pose)));
  std::array<double, 6> deltas{};
  for (int i = 0; i < 6; ++i) deltas[i] = ik["leg_deltas_mm"][i].get<double>();
  const ProcessResult r = run("fk " + words(deltas));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json fk = parse_one_line(r);
  for (int a = 0; a < 6; ++a) EXPECT_NEAR(fk["pose"][kAxes[a]].get<double>(), pose[a], 1e-9) << kAxes[a];
}

TEST(HexapodKin, PivotAndSeedOptions) {
  const std::array<double, 6> pose = {1, -2, 3, 0.5, -0.25, 1};
  const json about_origin = parse_one_line(run("ik " + words(pose)));
  const ProcessResult pivoted = run("--pivot 0 0 100 ik " + words(pose));
  ASSERT_EQ(pivoted.exit_code, 0) << pivoted.err;
  const json ik = parse_one_line(pivoted);
  EXPECT_EQ(ik["pivot_mm"], json::parse("[0.0, 0.0, 100.0]"));
  EXPECT_NE(ik["leg_deltas_mm"], about_origin["leg_deltas_mm"]);
  std::array<double, 6> deltas{};
  for (int i = 0; i < 6; ++i) deltas[i] = ik["leg_deltas_mm"][i].get<double>();
  // The option may also follow the subcommand; the seed starts Newton at the answer.
  const ProcessResult r = run("fk --pivot 0 0 100 --seed " + words(pose) + words(deltas));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json fk = parse_one_line(r);
  EXPECT_EQ(fk["iterations"], 0);
  for (int a = 0; a < 6; ++a) EXPECT_NEAR(fk["pose"][kAxes[a]].get<double>(), pose[a], 1e-9) << kAxes[a];
}

TEST(HexapodKin, UnreachablePoseListsItsReasons) {
  const ProcessResult r = run("ik 10 5 40 2 2 2");
  ASSERT_EQ(r.exit_code, 0) << r.err;  // an answer, even if the answer is "no"
  const json out = parse_one_line(r);
  EXPECT_EQ(out["reachable"], false);
  bool leg4 = false;
  for (const json& reason : out["reasons"]) {
    if (reason.value("leg", 0) != 4) continue;
    leg4 = true;
    EXPECT_EQ(reason["violation"], "leg_stroke");
    EXPECT_NEAR(reason["value"].get<double>(), 52.0, 1.0);
    EXPECT_EQ(reason["limit"].get<double>(), 47.3);
    EXPECT_EQ(reason["unit"], "mm");
    EXPECT_THAT(reason["text"].get<std::string>(), HasSubstr("leg 4"));
  }
  EXPECT_TRUE(leg4) << out.dump();

  const json axis = parse_one_line(run("ik 0 0 0 0 -3 0"));
  ASSERT_EQ(axis["reasons"].size(), 1u);
  EXPECT_EQ(axis["reasons"][0]["violation"], "axis_range");
  EXPECT_EQ(axis["reasons"][0]["axis"], "phi");
  EXPECT_EQ(axis["reasons"][0]["value"].get<double>(), -3.0);
  EXPECT_EQ(axis["reasons"][0]["limit"].get<double>(), -2.0);
  EXPECT_EQ(axis["reasons"][0]["unit"], "deg");
}

TEST(HexapodKin, ForwardChecksTheWorkspaceOfItsAnswer) {
  // 60 mm on one leg is a pose of the geometry, but beyond the leg's stroke.
  const ProcessResult r = run("fk 0 0 0 60 0 0");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json out = parse_one_line(r);
  EXPECT_EQ(out["status"], "converged");
  EXPECT_EQ(out["reachable"], false);
  bool leg4 = false;
  for (const json& reason : out["reasons"])
    if (reason["violation"] == "leg_stroke" && reason["leg"] == 4) leg4 = true;
  EXPECT_TRUE(leg4) << out.dump();
  EXPECT_EQ(parse_one_line(run("fk 1 1 1 1 1 1"))["reachable"], true);
}

TEST(HexapodKin, ForwardFailureExitsOneWithoutAPose) {
  const ProcessResult r = run("fk 1000 0 0 0 0 0");
  EXPECT_EQ(r.exit_code, 1);
  const json out = parse_one_line(r);
  EXPECT_NE(out["status"], "converged");
  EXPECT_TRUE(out["pose"].is_null());
  EXPECT_GT(out["residual_mm"].get<double>(), 1e-9);
}

TEST(HexapodKin, BadArgumentsAreUsageErrors) {
  for (const char* arguments : {"", "ik", "ik 1 2 3", "ik 1 2 3 4 5 6 7", "ik 1 2 x 4 5 6", "ik nan 0 0 0 0 0",
                                "fk 1 2 3 4 5", "fk inf 0 0 0 0 0", "move 1 2 3 4 5 6", "--frobnicate ik 0 0 0 0 0 0",
                                "--pivot 1 2 ik 0 0 0 0 0 0", "fk --seed 1 2 3 0 0 0 0 0 0"}) {
    const ProcessResult r = run(arguments);
    EXPECT_EQ(r.exit_code, 2) << arguments;
    EXPECT_EQ(r.out, "") << arguments;
    EXPECT_THAT(r.err, HasSubstr("usage: hexapod-kin")) << arguments;
  }
}

TEST(HexapodKin, BadConfigurationNamesTheField) {
  json config = json::parse(read_file(HEXAPOD_SOURCE_DIR "/config/m3.json"));
  config["legs"]["max_speed_mm_s"] = -1;
  char path[] = "/tmp/hexapod_kin_config_XXXXXX";
  const int fd = mkstemp(path);
  ASSERT_GE(fd, 0);
  close(fd);
  std::ofstream(path) << config.dump();
  const ProcessResult r = run(std::string("--config '") + path + "' ik 0 0 0 0 0 0");
  std::remove(path);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(r.out, "");
  EXPECT_THAT(r.err, HasSubstr("legs.max_speed_mm_s: must be > 0"));

  const ProcessResult missing = run("--config /nonexistent/m3.json fk 0 0 0 0 0 0");
  EXPECT_EQ(missing.exit_code, 2);
  EXPECT_THAT(missing.err, HasSubstr("cannot open /nonexistent/m3.json"));
}

TEST(HexapodKin, ExplicitConfigAndHelp) {
  const ProcessResult r = run("--config '" HEXAPOD_SOURCE_DIR "/config/m3.json' ik 0 0 0 0 0 0");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(parse_one_line(r)["reachable"], true);

  const ProcessResult help = run("--help");
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_THAT(help.out, HasSubstr("Usage:"));

  const ProcessResult pretty = run("--pretty ik 0 0 0 0 0 0");
  EXPECT_EQ(pretty.exit_code, 0);
  EXPECT_GT(std::count(pretty.out.begin(), pretty.out.end(), '\n'), 10);
  EXPECT_EQ(json::parse(pretty.out)["reachable"], true);
}

}  // namespace
