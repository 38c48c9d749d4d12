// The `wait` op over loopback: the reply comes when the device leaves MOVING or at
// the timeout, other requests (a Stop above all) are served meanwhile, and closing
// the connection ends the wait.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <thread>

#include "test_support.hpp"

namespace hexapod::test {
namespace {

using ::testing::StartsWith;

TEST(Wait, AtRestAnswersAtOnce) {
  ServerFixture f;
  LineClient c(f.port());
  const Json reply = c.request(R"({"id":1,"op":"wait","timeout":5})", 2);
  EXPECT_EQ(reply["ok"], true) << reply;
  EXPECT_EQ(reply["device"], "sim/hexapod/m3");
  EXPECT_EQ(reply["state"], "ON");
  EXPECT_EQ(reply["status"], "The device is in ON state.");
  EXPECT_LT(reply["waited_s"].get<double>(), 2.0);
  EXPECT_EQ(f.server->stats().waits, 0u);
}

TEST(Wait, AnswersWhenTheMoveEndsAndServesOtherRequestsMeanwhile) {
  ServerFixture f;
  f.device().set_state(dev::DevState::MOVING);
  LineClient c(f.port());
  ASSERT_TRUE(c.send_line(R"({"id":1,"op":"wait","timeout":10})"));
  // The wait holds up nothing: a ping and a Stop on the same connection are answered first.
  EXPECT_EQ(c.request(R"({"id":2,"op":"ping"})")["id"], 2);
  const Json stop = c.request(R"({"id":3,"op":"command","name":"Stop"})");
  EXPECT_EQ(stop["id"], 3);
  EXPECT_EQ(stop["ok"], true) << stop;
  EXPECT_TRUE(eventually([&] { return f.server->stats().waits == 1; }));
  EXPECT_FALSE(c.read_line(0.1).has_value());  // still moving: no reply yet
  f.device().set_state(dev::DevState::ON);
  const Json reply = c.next_reply(5);
  EXPECT_EQ(reply["id"], 1);
  EXPECT_EQ(reply["ok"], true) << reply;
  EXPECT_EQ(reply["state"], "ON");
  EXPECT_EQ(reply["status"], "The device is in ON state.");
  EXPECT_GT(reply["waited_s"].get<double>(), 0.05);
  EXPECT_EQ(f.server->stats().waits, 0u);
}

TEST(Wait, TimesOutWithTimeoutWhileStillMoving) {
  ServerFixture f;
  f.device().set_state(dev::DevState::MOVING);
  LineClient c(f.port());
  const auto started = std::chrono::steady_clock::now();
  const Json reply = c.request(R"({"id":7,"op":"wait","timeout":0.2})", 5);
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  EXPECT_EQ(reply, (Json{{"id", 7},
                         {"ok", false},
                         {"error",
                          {{"reason", "TIMEOUT"},
                           {"desc", "sim/hexapod/m3 still MOVING after 0.2 s (The device is in MOVING state.)"}}}}));
  EXPECT_GE(took, 0.2);
  EXPECT_LT(took, 3.0);
  EXPECT_EQ(f.server->stats().waits, 0u);
}

TEST(Wait, TextConsolePrintsTheStateAndStatus) {
  ServerFixture f;
  f.device().set_state(dev::DevState::MOVING);
  LineClient c(f.port());
  ASSERT_TRUE(c.send_line("wait 10"));
  EXPECT_TRUE(eventually([&] { return f.server->stats().waits == 1; }));
  f.device().set_state(dev::DevState::ON);
  EXPECT_EQ(c.read_line(5), "ON The device is in ON state.");
  EXPECT_EQ(c.text("wait 1e999"), "ERROR INVALID_VALUE: wait timeout '1e999' s is outside (0, 86400] s");
  f.device().set_state(dev::DevState::MOVING);
  EXPECT_EQ(c.text("wait 0.1", 5), "ERROR TIMEOUT: sim/hexapod/m3 still MOVING after 0.1 s (The device is in MOVING state.)");
}

TEST(Wait, ClosingTheConnectionEndsTheWait) {
  ServerFixture f;
  f.device().set_state(dev::DevState::MOVING);
  {
    LineClient c(f.port());
    ASSERT_TRUE(c.send_line(R"({"id":1,"op":"wait","timeout":3600})"));
    ASSERT_TRUE(eventually([&] { return f.server->stats().waits == 1; }));
  }
  EXPECT_TRUE(eventually([&] { return f.server->stats().waits == 0 && f.server->stats().sessions_active == 0; }));
  // And the server still stops at once: no hour-long timer keeps its threads running.
  const auto started = std::chrono::steady_clock::now();
  LineClient waiting(f.port());
  ASSERT_TRUE(waiting.send_line(R"({"id":2,"op":"wait","timeout":3600})"));
  ASSERT_TRUE(eventually([&] { return f.server->stats().waits == 1; }));
  f.server->stop();
  f.server->wait();
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count(), 5.0);
  EXPECT_TRUE(waiting.wait_closed());
}

TEST(Wait, EndingTheInputEndsTheWait) {
  // A half-close looks like a close to the server: the wait does not hold the slot for nobody.
  ServerFixture f;
  f.device().set_state(dev::DevState::MOVING);
  LineClient c(f.port());
  ASSERT_TRUE(c.send_line("wait 3600"));
  ASSERT_TRUE(eventually([&] { return f.server->stats().waits == 1; }));
  c.end_input();
  EXPECT_TRUE(c.wait_closed(5));
  EXPECT_TRUE(eventually([&] { return f.server->stats().waits == 0; }));
}

TEST(Wait, UnknownDeviceAndTooManyWaits) {
  ServerFixture f;
  f.device().set_state(dev::DevState::MOVING);
  LineClient c(f.port());
  const Json unknown = c.request(R"({"id":1,"op":"wait","device":"no/such/device"})");
  EXPECT_EQ(unknown["error"]["reason"], "UNKNOWN_DEVICE") << unknown;
  for (int i = 0; i < 16; ++i) ASSERT_TRUE(c.send_line(fmt::format(R"({{"id":{},"op":"wait"}})", 10 + i)));
  const Json refused = c.request(R"({"id":99,"op":"wait"})");
  EXPECT_EQ(refused["id"], 99);
  EXPECT_EQ(refused["error"]["reason"], "NOT_ALLOWED");
  EXPECT_EQ(refused["error"]["desc"], "this connection already has 16 waits pending (the maximum)");
  f.device().set_state(dev::DevState::ON);
  for (int i = 0; i < 16; ++i) EXPECT_EQ(c.next_reply(5)["ok"], true) << i;
}

TEST(Wait, IsObserverLevel) {
  server::ServerOptions options;
  options.access.rules = {server::AccessRule{"127.0.0.0/8", server::Role::Observer}};
  ServerFixture f(options);
  LineClient c(f.port());
  const Json reply = c.request(R"({"id":1,"op":"wait","timeout":1})");
  EXPECT_EQ(reply["ok"], true) << reply;
  EXPECT_THAT(c.text("stop"), StartsWith("ERROR PERMISSION_DENIED"));
}

}  // namespace
}  // namespace hexapod::test
