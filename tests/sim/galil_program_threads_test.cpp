// GalilProgram on its own, with a host that records what the threads hand it: the
// download's compilation (labels, comments, NO), XQ/HX, the execution-time model (40 us
// per command, 1/1024 s per sample), WT, JS/EN with ^a..^h and _JS, a refused command's
// "?line text" and #CMDERR (Galil's DMC-40x0 command reference, as
// ../shared/spec/galil-dmc.md and docs/galil.md give it). The whole emulator runs the
// same programs in galil_program_test.cpp.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "hexapod/sim/galil_emulator.hpp"
#include "hexapod/sim/galil_expression.hpp"
#include "hexapod/sim/galil_program.hpp"
#include "sim_test_support.hpp"

namespace hexapod::sim {
namespace {

// Runs `name=expression` commands into its own variables and refuses the commands it is
// told to; everything else is recorded.
class RecordingHost : public GalilProgramHost {
 public:
  explicit RecordingHost(sim::GalilProgram& program) : program_(program) {}

  std::optional<double> evaluate_expression(std::string_view expression) override {
    const GalilExpressionNames names{
        [](std::string_view) { return std::optional<double>(); },
        [this](const std::string& name) -> std::optional<double> {
          if (name.size() == 2 && name[0] == '^') {
            const auto* args = program_.current_arguments();
            if (!args) return std::nullopt;
            return (*args)[static_cast<std::size_t>(name[1] - 'a')];
          }
          const auto it = variables.find(name);
          return it == variables.end() ? std::nullopt : std::optional<double>(it->second);
        },
        [](const std::string&, std::int64_t) { return std::optional<double>(); }};
    return evaluate_galil_expression(expression, names);
  }
  bool run_program_line_command(std::string_view command) override {
    commands.emplace_back(command);
    if (refused.count(std::string(command))) return false;
    const auto eq = command.find('=');
    if (eq != std::string_view::npos) {
      const auto v = evaluate_expression(command.substr(eq + 1));
      if (!v) return false;
      variables[std::string(command.substr(0, eq))] = *v;
    }
    return true;
  }
  void send_unsolicited(std::string_view text) override { unsolicited += text; }
  void set_error_code(int code) override { error_code = code; }

  std::vector<std::string> commands;
  std::set<std::string> refused;
  std::map<std::string, double> variables;
  std::string unsolicited;
  int error_code = 0;

 private:
  sim::GalilProgram& program_;
};

class GalilProgramThreads : public ::testing::Test {
 protected:
  GalilProgramThreads() : controller_(Plant(test::m3(), {}, {})), host_(program_) {}

  void download(const std::vector<std::string>& lines) {
    program_.clear();
    for (const std::string& line : lines) program_.append_line(line);
    program_.compile();
  }
  // One servo sample: the controller, then the threads (as the emulator runs them).
  void sample() {
    controller_.tick();
    if (program_.running()) program_.step(controller_, host_);
  }
  void run(int max_samples = 1024) {
    for (int i = 0; i < max_samples && program_.running(); ++i) sample();
    EXPECT_FALSE(program_.running()) << "still running after " << max_samples << " samples";
  }

  sim::GalilProgram program_;
  Controller controller_;
  RecordingHost host_;
};

TEST_F(GalilProgramThreads, CompilesLabelsAsEntriesAndDropsCommentsAndNo) {
  // Comments (' and REM) and NO take no command; a label names the next command.
  download({"#A", "REM a remark", "' a comment", "  x=1;NO nothing;#B;y=2  ", "", "EN"});
  EXPECT_EQ(program_.lines().size(), 5u) << "the empty line is dropped";
  EXPECT_EQ(program_.listing(), "0 #A\r\n1 REM a remark\r\n2 ' a comment\r\n3 x=1;NO nothing;#B;y=2\r\n4 EN");
  EXPECT_TRUE(program_.has_entry("#A"));
  EXPECT_TRUE(program_.has_entry(" #B "));
  EXPECT_TRUE(program_.has_entry("")) << "XQ alone: the first command";
  EXPECT_FALSE(program_.has_entry("#C"));
  EXPECT_FALSE(program_.has_entry("A")) << "a label starts with #";

  ASSERT_EQ(program_.start("#B", 0), GalilError::none);
  run();
  EXPECT_EQ(host_.commands, (std::vector<std::string>{"y=2"}));
}

TEST_F(GalilProgramThreads, AnEmptyProgramHasNoEntryAndAnEmptyListing) {
  download({});
  EXPECT_FALSE(program_.has_entry(""));
  EXPECT_EQ(program_.start("", 0), GalilError::undefined_label);
  EXPECT_EQ(program_.start("#A", 0), GalilError::undefined_label);
  EXPECT_EQ(program_.listing(), " ");
}

TEST_F(GalilProgramThreads, ADownloadKeepsAtMost2000Lines) {
  program_.clear();
  for (int i = 0; i < 2100; ++i) program_.append_line("x=1");
  EXPECT_EQ(program_.lines().size(), GalilProgram::kMaxLines);
}

TEST_F(GalilProgramThreads, XqStartsThreadsZeroToSevenAndHxHaltsThem) {
  download({"#LOOP", "JP#LOOP"});
  EXPECT_EQ(program_.start("#LOOP", 8), GalilError::number_out_of_range);
  ASSERT_EQ(program_.start("#LOOP", 0), GalilError::none);
  ASSERT_EQ(program_.start("#LOOP", 7), GalilError::none);
  sample();
  EXPECT_TRUE(program_.thread_running(0));
  EXPECT_TRUE(program_.thread_running(7));
  EXPECT_FALSE(program_.thread_running(3));
  program_.halt(0);
  EXPECT_FALSE(program_.thread_running(0));
  EXPECT_TRUE(program_.running());
  program_.halt_all();
  EXPECT_FALSE(program_.running());
}

TEST_F(GalilProgramThreads, EachCommandCosts40UsOfTheSamplesMillisecond) {
  // 1e6 / 1024 = 976.6 us per sample: 24 commands, the rest carried to the next sample.
  std::vector<std::string> lines(200, "x=1");
  download(lines);
  ASSERT_EQ(program_.start("", 0), GalilError::none);
  sample();
  EXPECT_EQ(program_.commands_executed(), 24);
  sample();
  EXPECT_EQ(program_.commands_executed(), 48);
  sample();
  EXPECT_EQ(program_.commands_executed(), 73) << "the 33.1 us carried buy a 25th command";
  EXPECT_EQ(GalilProgram::kCommandMicroseconds, 40.0);
}

TEST_F(GalilProgramThreads, WtWaitsItsMillisecondsInServoSamples) {
  download({"WT 10", "after=1"});
  ASSERT_EQ(program_.start("", 0), GalilError::none);
  const std::int64_t start = controller_.sample_count();
  while (program_.running() && controller_.sample_count() < start + 100) sample();
  ASSERT_EQ(host_.commands.size(), 1u);
  // WT 10 is 10.24 samples, rounded: the command after it runs in the 11th sample.
  EXPECT_EQ(controller_.sample_count() - start, 11);
}

TEST_F(GalilProgramThreads, JsPassesArgumentsAndEnReturnsAValueIntoJs) {
  download({"#MAIN", "JS#MUL(3,4)", "r=1", "EN", "#MUL", "p=^a*^b", "EN,,^a*^b+1"});
  ASSERT_EQ(program_.start("#MAIN", 0), GalilError::none);
  run();
  EXPECT_EQ(host_.commands, (std::vector<std::string>{"p=^a*^b", "r=1"}));
  EXPECT_EQ(host_.variables["p"], 12);
  EXPECT_EQ(program_.js_return(), 13);
  EXPECT_EQ(program_.current_arguments(), nullptr) << "no arguments outside a thread's command";
}

TEST_F(GalilProgramThreads, IfSkipsToElseAndNestedIfsToTheirEndif) {
  download({"x=2", "IF(x=1)", "IF(x=0);a=1;ENDIF", "b=1", "ELSE", "c=1", "ENDIF", "d=1"});
  ASSERT_EQ(program_.start("", 0), GalilError::none);
  run();
  EXPECT_EQ(host_.commands, (std::vector<std::string>{"x=2", "c=1", "d=1"}));
}

TEST_F(GalilProgramThreads, ARefusedCommandHaltsTheThreadWithItsLineUnsolicited) {
  download({"#A", "ok=1", "bad=1", "never=1"});
  host_.refused = {"bad=1"};
  ASSERT_EQ(program_.start("#A", 0), GalilError::none);
  run();
  EXPECT_EQ(host_.unsolicited, "?2 bad=1\r\n");
  EXPECT_EQ(program_.error_line(), 2) << "_ED";
  EXPECT_EQ(host_.commands, (std::vector<std::string>{"ok=1", "bad=1"}));
}

TEST_F(GalilProgramThreads, CmdErrRunsInsteadOfHaltingInThreadZeroOnly) {
  download({"#A", "bad=1", "after=1", "EN", "#CMDERR", "handled=1", "EN"});
  host_.refused = {"bad=1"};
  ASSERT_EQ(program_.start("#A", 0), GalilError::none);
  run();
  EXPECT_EQ(host_.unsolicited, "");
  EXPECT_EQ(host_.commands, (std::vector<std::string>{"bad=1", "handled=1", "after=1"}));

  host_.commands.clear();
  ASSERT_EQ(program_.start("#A", 1), GalilError::none);
  run();
  EXPECT_EQ(host_.unsolicited, "?1 bad=1\r\n") << "thread 1 halts";
  EXPECT_EQ(host_.commands, (std::vector<std::string>{"bad=1"}));
}

TEST_F(GalilProgramThreads, AJumpToAnUndefinedLabelSetsTcAndHaltsTheThread) {
  download({"#A", "JP#NOWHERE", "never=1"});
  ASSERT_EQ(program_.start("#A", 0), GalilError::none);
  run();
  EXPECT_EQ(host_.error_code, protocol::galil_error_code(GalilError::undefined_label));
  EXPECT_EQ(host_.unsolicited, "?1 JP#NOWHERE\r\n");
  EXPECT_TRUE(host_.commands.empty());
}

}  // namespace
}  // namespace hexapod::sim

namespace hexapod::sim {
namespace {

// The whole emulator: a host's command is in no subroutine, so it has no ^a..^h. Before
// the interpreter had a room of its own, the subroutine frame of a thread's last command
// stayed current after it (and, after an EN, pointed at the popped frame): a host's
// `MG ^a` while a thread waited in a subroutine answered that thread's argument.
TEST(GalilProgramArguments, AHostsCaretArgumentIsRefusedWhileAThreadWaitsInASubroutine) {
  GalilEmulator emulator(Controller(Plant(test::m3(), {}, {})));
  const int handle = *emulator.open_handle();
  ASSERT_EQ(emulator.receive(handle, "DL\r#A\rJS#S(5)\rEN\r#S\rx=^a\rWT 1000\rEN\r\\"), "::");
  ASSERT_EQ(emulator.receive(handle, "XQ #A\r"), ":");
  emulator.advance_samples(10);
  ASSERT_TRUE(emulator.program_running()) << "waiting in #S";
  EXPECT_EQ(emulator.variable("x"), 5.0) << "inside the subroutine ^a is its argument";
  EXPECT_EQ(emulator.receive(handle, "MG ^a\r"), "?");
  EXPECT_EQ(emulator.receive(handle, "^a=1\r"), "?");
  for (int i = 0; i < 2048 && emulator.program_running(); ++i) emulator.advance_samples(1);
  EXPECT_FALSE(emulator.program_running());
}

}  // namespace
}  // namespace hexapod::sim
