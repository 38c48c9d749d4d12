// What hexapodd's text console answers a person (issue 24), through a real daemon on
// loopback: Stop and Abort at rest say there was nothing to stop, the line that ends a
// watch is not run (unless it stops motion), GotoPosition says when it converted a
// position saved in other frames, and numbers carry no binary noise.
#include <gtest/gtest.h>

#include <regex>

#include "daemon_fixture.hpp"

namespace hexapod::test {
namespace {

using namespace std::chrono_literals;

// The next line that starts with `prefix`, skipping the watch's event lines.
std::optional<std::string> line_starting(LineClient& c, const std::string& prefix) {
  for (int lines = 0; lines < 1000; ++lines) {
    auto line = c.read_line(5000ms);
    if (!line) return std::nullopt;
    if (line->rfind(prefix, 0) == 0) return line;
  }
  return std::nullopt;
}

TEST(ConsoleReplies, StopAndAbortAtRestSayThatNothingMoved) {
  Daemon d("console-stop-at-rest");
  LineClient c = d.client();
  ASSERT_EQ(wait_not_moving(c), "ON");
  EXPECT_EQ(c.request("stop").value_or(""), "nothing to stop: the platform was at rest");
  EXPECT_EQ(c.request("abort").value_or(""), "nothing to abort: the platform was at rest");
  json r = ask(c, {{"id", 1}, {"op", "command"}, {"name", "Stop"}});
  EXPECT_EQ(r.value("result", ""), "nothing to stop: the platform was at rest") << r.dump();
  EXPECT_EQ(state_of(c), "ON");
  // During a move the reply says what happens.
  ASSERT_EQ(c.request("move z=2").value_or("").rfind("OK moving", 0), 0u);
  EXPECT_EQ(c.request("stop").value_or(""), "stopping");
  EXPECT_EQ(wait_not_moving(c), "ON");
}

TEST(ConsoleReplies, TheLineThatEndsAWatchIsNotRunUnlessItStops) {
  Daemon d("console-watch-end");
  LineClient c = d.client();
  ASSERT_EQ(wait_not_moving(c), "ON");
  const double z0 = read_value(c, "z");
  ASSERT_EQ(c.request("watch z 0.05").value_or("").rfind("watching z every 0.05 s", 0), 0u);
  ASSERT_TRUE(c.read_line(5000ms));  // an event: the watch runs
  ASSERT_TRUE(c.send_line("move z=1"));
  auto ended = line_starting(c, "watch stopped");
  ASSERT_TRUE(ended);
  EXPECT_EQ(*ended,
            "watch stopped; 'move z=1' was not run: a line typed during a watch only ends it (stop and abort are run); "
            "type it again");
  std::this_thread::sleep_for(300ms);
  EXPECT_EQ(state_of(c), "ON");  // nothing moved
  EXPECT_EQ(read_value(c, "z"), z0);
  // A blank line ends it quietly; typed again, the move runs.
  ASSERT_EQ(c.request("watch z 0.05").value_or("").rfind("watching", 0), 0u);
  ASSERT_TRUE(c.send_line(""));
  EXPECT_EQ(line_starting(c, "watch stopped").value_or(""), "watch stopped");
  ASSERT_EQ(c.request("move z=20").value_or("").rfind("OK moving", 0), 0u);  // 22 s at 0.9 mm/s, 1.1 s at x20
  // Watching that move, `stop` ends the watch and is run: a Stop is never lost.
  ASSERT_EQ(c.request("watch z 0.05").value_or("").rfind("watching", 0), 0u);
  ASSERT_TRUE(c.send_line("stop"));
  EXPECT_EQ(line_starting(c, "stopping").value_or(""), "stopping");
  EXPECT_EQ(wait_not_moving(c), "ON");
  EXPECT_LT(read_value(c, "z"), 19.0);  // stopped on the way
}

TEST(ConsoleReplies, GotoOfAPositionSavedInOtherFramesSaysItWasConverted) {
  Daemon d("console-goto-converted");
  LineClient c = d.client();
  ASSERT_EQ(wait_not_moving(c), "ON");
  ASSERT_EQ(c.request("save here").value_or("").rfind("stored here", 0), 0u);
  ASSERT_EQ(c.request("write user_frame 0 0 27 0 0 0").value_or(""), "OK");
  const std::string reply = c.request("goto here").value_or("");
  EXPECT_EQ(reply.rfind("OK moving to", 0), 0u) << reply;
  EXPECT_NE(reply.find("; saved in other frames: the same place of the platform, now "), std::string::npos) << reply;
  EXPECT_EQ(wait_not_moving(c), "ON");
}

// Every number of a text line has at most `decimals` decimals.
void expect_at_most_decimals(const std::string& text, int decimals) {
  static const std::regex number(R"(-?\d+\.(\d+))");
  for (auto it = std::sregex_iterator(text.begin(), text.end(), number); it != std::sregex_iterator(); ++it)
    EXPECT_LE(static_cast<int>((*it)[1].length()), decimals) << it->str() << " in " << text;
}

TEST(ConsoleReplies, NumbersCarryNoFloatNoise) {
  Daemon d("console-numbers");
  LineClient c = d.client();
  ASSERT_EQ(wait_not_moving(c), "ON");
  // 30 deg is 29.999999999999996 once through radians: JSON keeps that, text says 30.
  ASSERT_EQ(c.request("write user_frame 0 0 0 0 0 30").value_or(""), "OK");
  ASSERT_EQ(c.request("save p").value_or("").rfind("stored p", 0), 0u);
  const std::string positions = c.request("read positions").value_or("");
  EXPECT_NE(positions.find("\"user_frame\":[0,0,0,0,0,30]"), std::string::npos) << positions;
  expect_at_most_decimals(positions, 7);
  expect_at_most_decimals(c.request("reach").value_or(""), 7);
  ASSERT_EQ(c.request("move z=0.5").value_or("").rfind("OK moving", 0), 0u);
  EXPECT_EQ(wait_not_moving(c), "ON");
  expect_at_most_decimals(c.request("read move").value_or(""), 7);
  const std::string legs = c.request("read leg_errors").value_or("");
  EXPECT_EQ(legs.rfind("leg_errors = [", 0), 0u) << legs;
  expect_at_most_decimals(legs, 3);  // um at 1 nm: the encoders count 0.1 um
}

}  // namespace
}  // namespace hexapod::test
