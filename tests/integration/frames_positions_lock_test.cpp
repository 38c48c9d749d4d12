// Issue 24 items 15, 17 and 18 on the real daemon over the simulator, through the
// protocol: the console's `save` stores what was typed, a move's reply speaks in the
// user frame, and the recorder is the lock holder's (docs/frames.md, docs/security.md).
#include <gtest/gtest.h>

#include <cstdio>

#include "daemon_fixture.hpp"

namespace hexapod::test {
namespace {

json command(LineClient& c, const std::string& name, const json& arg = nullptr) {
  json request{{"id", 20}, {"op", "command"}, {"name", name}};
  if (!arg.is_null()) request["arg"] = arg;
  return ask(c, request);
}

json read_json(LineClient& c, const std::string& attr) {
  json r = ask(c, {{"id", 21}, {"op", "read"}, {"attrs", {attr}}});
  return r.value("ok", false) ? r["values"][attr]["value"] : json(nullptr);
}

std::string text(LineClient& c, const std::string& line) { return c.request(line).value_or("(no reply)"); }

// Item 15: `save NAME AXIS=VALUE...` is what help shows, and stores those axes.
TEST(ConsolePositions, SaveStoresTheAxesTypedAndRefusesWhatItCannotStore) {
  Daemon daemon("console_save");
  LineClient c = daemon.client();
  // help's reply is several lines: read them all (until the daemon is silent) before the next request.
  ASSERT_TRUE(c.send_line("help"));
  bool listed = false;
  while (auto line = c.read_line(std::chrono::milliseconds(500)))
    listed = listed || line->find("save NAME [AXIS=VALUE...]") != std::string::npos;
  EXPECT_TRUE(listed);
  EXPECT_EQ(text(c, "save b x=-0.5 z=2").rfind("stored b", 0), 0u);
  const json positions = read_json(c, "positions");
  ASSERT_TRUE(positions.contains("b")) << positions.dump();
  EXPECT_NEAR(positions["b"]["pose"][0].get<double>(), -0.5, 1e-9);
  EXPECT_NEAR(positions["b"]["pose"][2].get<double>(), 2.0, 1e-9);
  EXPECT_EQ(text(c, "save name=c z=1").rfind("stored c", 0), 0u);
  EXPECT_NEAR(read_json(c, "positions")["c"]["pose"][2].get<double>(), 1.0, 1e-9);
  // Beyond the machine's range, or a field SavePosition does not know: refused, nothing stored.
  EXPECT_EQ(text(c, "save d z=500").rfind("ERROR OUT_OF_RANGE", 0), 0u);
  EXPECT_EQ(text(c, R"(cmd SavePosition {"name":"q","pos":{"z":5}})").rfind("ERROR INVALID_VALUE: 'pos'", 0), 0u);
  const json after = read_json(c, "positions");
  EXPECT_FALSE(after.contains("d"));
  EXPECT_FALSE(after.contains("q"));
}

// Item 17: in shifted and rotated frames the reply names the target in the user frame.
TEST(ConsoleFrames, AMovesReplyAndStatusSpeakInTheUserFrame) {
  Daemon daemon("console_frames");
  LineClient c = daemon.client();
  ASSERT_EQ(text(c, "frame user 1.5 -2 0.5 0.3 -0.2 1"), "OK");
  ASSERT_EQ(text(c, "frame object 0 40 25 0 0 90"), "OK");
  const json before = ask(c, {{"id", 1}, {"op", "read"}, {"attrs", {"position"}}})["values"]["position"]["w_value"];
  const std::string reply = text(c, "move phi=0");
  double v[6] = {};
  ASSERT_EQ(std::sscanf(reply.c_str(), "OK moving to (%lf, %lf, %lf mm, %lf, %lf, %lf deg)", &v[0], &v[1], &v[2], &v[3],
                        &v[4], &v[5]),
            6)
      << reply;
  for (int a = 0; a < 6; ++a) {
    const double asked = a == 4 ? 0.0 : before[a].get<double>();
    EXPECT_NEAR(v[a], asked, a < 3 ? 1e-4 : 1e-6) << "axis " << a << ": " << reply;
  }
  EXPECT_EQ(wait_not_moving(c), "ON");
  EXPECT_NEAR(read_value(c, "phi"), 0.0, 2e-4);
}

// Item 18: another client's Record is held back by the lock; reading is not.
TEST(RecorderLock, AnotherClientCannotStopOrClearTheLockHoldersRecording) {
  Daemon daemon("recorder_lock");
  LineClient alice = daemon.client(), bob = daemon.client();
  ASSERT_TRUE(ask(alice, {{"id", 1}, {"op", "lock"}}).value("ok", false));
  ASSERT_TRUE(command(alice, "Record", {{"on", true}, {"clear", true}}).value("ok", false));
  ASSERT_TRUE(command(alice, "MoveTo", {{"z", 0.2}}).value("ok", false));
  EXPECT_EQ(wait_not_moving(alice), "ON");
  const json recording = read_json(alice, "recorder");
  ASSERT_GT(recording["rows"].get<int>(), 10) << recording.dump();

  const json refused = command(bob, "Record", {{"on", false}, {"clear", true}});
  EXPECT_EQ(refused["error"]["reason"], "LOCKED") << refused.dump();
  EXPECT_NE(refused["error"]["desc"].get<std::string>().find("command Record"), std::string::npos) << refused.dump();
  EXPECT_EQ(text(bob, "record on=false").rfind("ERROR LOCKED", 0), 0u);
  // Reading it is not held back, and the recording goes on, nothing lost.
  const json seen = read_json(bob, "recorder");
  EXPECT_TRUE(seen["on"].get<bool>()) << seen.dump();
  EXPECT_GE(seen["rows"].get<int>(), recording["rows"].get<int>()) << seen.dump();
  EXPECT_EQ(seen["oldest"], recording["oldest"]) << seen.dump();
  EXPECT_TRUE(command(bob, "RecordedData", {{"every", 100}}).value("ok", false));
  // The holder stops its own recording; once it unlocks, the others may record.
  EXPECT_TRUE(command(alice, "Record", {{"on", false}}).value("ok", false));
  ASSERT_TRUE(ask(alice, {{"id", 2}, {"op", "unlock"}}).value("ok", false));
  EXPECT_TRUE(command(bob, "Record", {{"clear", true}}).value("ok", false));
}

}  // namespace
}  // namespace hexapod::test
