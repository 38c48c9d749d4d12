// Change and periodic events over loopback: thresholds, quality, coalescing of a
// 1 kHz listener, text watches, unsubscribe, and a slow reader beside fast ones.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <atomic>
#include <thread>

#include "test_support.hpp"

namespace hexapod::test {
namespace {

using ::testing::HasSubstr;
using ::testing::MatchesRegex;
using ::testing::StartsWith;

std::uint64_t subscribe(LineClient& c, const std::string& line) {
  const Json reply = c.request(line);
  EXPECT_EQ(reply["ok"], true) << reply;
  return reply.value("sub", std::uint64_t{0});
}

TEST(Events, ChangeEventsFollowTheAbsoluteThreshold) {
  ServerFixture f;
  LineClient c(f.port());
  const auto sub = subscribe(c, R"({"id":1,"op":"subscribe","attr":"z","event":"change","abs_change":0.01})");
  ASSERT_GT(sub, 0u);
  // The first event is the current value, right after the reply.
  const Json first = c.next_event();
  EXPECT_EQ(first, (Json{{"event", "change"}, {"sub", sub}, {"device", "sim/hexapod/m3"}, {"attr", "z"}, {"value", 0.0},
                         {"w_value", 0.0}, {"quality", "VALID"}, {"time", kFixedTime}}));
  f.device().set("z", 0.005);  // below the threshold: no event
  f.device().set("z", 0.02);   // 0.02 from the last sent value: an event
  const Json second = c.next_event();
  EXPECT_EQ(second["value"], 0.02) << second;
  f.device().set("z", 0.025);
  f.device().set("z", 0.029);  // 0.009 from 0.02: still nothing
  f.device().set("z", 0.031);  // 0.011: an event
  EXPECT_EQ(c.next_event()["value"], 0.031);
}

TEST(Events, RelativeThresholdInPercent) {
  ServerFixture f;
  f.device().set("x", 10.0);
  LineClient c(f.port());
  subscribe(c, R"({"id":1,"op":"subscribe","attr":"x","rel_change":10})");
  EXPECT_EQ(c.next_event()["value"], 10.0);
  f.device().set("x", 10.5);  // 5 %
  f.device().set("x", 11.2);  // 12 %
  EXPECT_EQ(c.next_event()["value"], 11.2);
}

TEST(Events, AQualityChangeIsAnEventEvenAtTheSameValue) {
  ServerFixture f;
  LineClient c(f.port());
  subscribe(c, R"({"id":1,"op":"subscribe","attr":"z","abs_change":1})");
  EXPECT_EQ(c.next_event()["quality"], "VALID");
  f.device().set("z", 0.0, dev::Quality::CHANGING);
  const Json moving = c.next_event();
  EXPECT_EQ(moving["quality"], "CHANGING");
  EXPECT_EQ(moving["value"], 0.0);
}

TEST(Events, NoThresholdMeansEveryChangeAndEveryWriteIsSeen) {
  ServerFixture f;
  LineClient watcher(f.port());
  LineClient writer(f.port());
  subscribe(watcher, R"({"id":1,"op":"subscribe","attrs":["y","label"]})");
  EXPECT_EQ(watcher.next_event()["attr"], "y");
  EXPECT_EQ(watcher.next_event()["attr"], "label");
  EXPECT_EQ(writer.text("write label hello"), "OK");
  const Json label = watcher.next_event();
  EXPECT_EQ(label["attr"], "label");
  EXPECT_EQ(label["value"], "hello");
}

TEST(Events, AThousandUpdatesAreCoalescedAndTheLastValueArrives) {
  ServerFixture f;
  LineClient c(f.port());
  subscribe(c, R"({"id":1,"op":"subscribe","attr":"z"})");
  c.next_event();
  const std::size_t reads_before = f.device().reads();
  std::thread worker([&] {
    for (int i = 1; i <= 1000; ++i) f.device().set("z", i * 0.001);
  });
  worker.join();
  bool last_seen = false;
  int events = 0;
  for (int i = 0; i < 1000 && !last_seen; ++i) {
    const Json event = c.next_event();
    ASSERT_FALSE(event.contains("timeout")) << "the final value never arrived";
    ++events;
    last_seen = event["value"] == 1.0;
  }
  EXPECT_TRUE(last_seen);
  EXPECT_LE(events, 1000);
  // One read per evaluation, never more evaluations than updates.
  EXPECT_LE(f.device().reads() - reads_before, 1000u);
}

TEST(Events, MinIntervalThrottlesChangeEventsAndTheLatestValueFollows) {
  ServerFixture f;
  LineClient c(f.port());
  subscribe(c, R"({"id":1,"op":"subscribe","attr":"z","min_interval":0.2})");
  EXPECT_EQ(c.next_event()["value"], 0.0);
  const auto start = std::chrono::steady_clock::now();
  for (int i = 1; i <= 100; ++i) {  // a change every 8 ms for 0.8 s: 125 Hz
    f.device().set("z", i * 0.01);
    std::this_thread::sleep_for(std::chrono::milliseconds(8));
  }
  const double spent = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::this_thread::sleep_for(std::chrono::milliseconds(250));
  f.device().set("z", 1.0);  // the same value: only an evaluation, past the interval
  int events = 0;
  double last = 0;
  while (last != 1.0) {
    const Json event = c.next_event(5);
    ASSERT_FALSE(event.contains("timeout")) << "the latest value never arrived";
    last = event["value"].get<double>();
    ++events;
  }
  // At most one event per 0.2 s of the changes, and the one after them.
  EXPECT_LE(events, static_cast<int>(spent / 0.2) + 2) << spent;
  EXPECT_GE(events, 2);
}

TEST(Events, PeriodicEventsAndUnsubscribe) {
  ServerFixture f;
  LineClient c(f.port());
  const auto sub = subscribe(c, R"({"id":1,"op":"subscribe","attr":"x","period":0.02})");
  for (int i = 0; i < 4; ++i) {
    const Json event = c.next_event();
    EXPECT_EQ(event["event"], "periodic") << event;
    EXPECT_EQ(event["sub"], sub);
    EXPECT_EQ(event["attr"], "x");
  }
  const Json gone = c.request(fmt::format(R"({{"id":2,"op":"unsubscribe","sub":{}}})", sub));
  EXPECT_EQ(gone, (Json{{"id", 2}, {"ok", true}, {"removed", 1}}));
  c.pending_events().clear();  // what came before the reply
  // Nothing of that subscription follows its unsubscribe reply.
  std::this_thread::sleep_for(std::chrono::milliseconds(150));
  EXPECT_EQ(c.request(R"({"id":3,"op":"ping"})")["ok"], true);
  EXPECT_TRUE(c.pending_events().empty()) << c.pending_events().front();
  EXPECT_EQ(c.request(fmt::format(R"({{"id":4,"op":"unsubscribe","sub":{}}})", sub))["error"]["reason"], "BAD_REQUEST");
}

TEST(Events, AReadErrorIsAnEventOnceThenRecovery) {
  ServerFixture f;
  LineClient c(f.port());
  subscribe(c, R"({"id":1,"op":"subscribe","attr":"z"})");
  EXPECT_EQ(c.next_event()["value"], 0.0);
  f.device().set_broken("z", true);
  const Json failed = c.next_event();
  EXPECT_EQ(failed["error"], (Json{{"reason", "DRIVE_ERROR"}, {"desc", "the drive does not answer"}})) << failed;
  EXPECT_FALSE(failed.contains("value"));
  f.device().fire();  // still failing: not repeated
  f.device().set_broken("z", false);
  const Json recovered = c.next_event();
  EXPECT_EQ(recovered["value"], 0.0) << recovered;
  EXPECT_EQ(recovered["quality"], "VALID");
}

TEST(Events, UnknownAttributesAndDevicesAreRefused) {
  ServerFixture f;
  LineClient c(f.port());
  EXPECT_EQ(c.request(R"({"id":1,"op":"subscribe","attr":"nothing"})")["error"]["reason"], "UNKNOWN_ATTRIBUTE");
  EXPECT_EQ(c.request(R"({"id":2,"op":"subscribe","device":"a/b/c","attr":"z"})")["error"]["reason"], "UNKNOWN_DEVICE");
  EXPECT_EQ(c.text("watch nothing"), "ERROR UNKNOWN_ATTRIBUTE: no attribute named 'nothing' on sim/hexapod/m3");
  EXPECT_EQ(f.server->stats().subscriptions, 0u);
}

TEST(Events, SubscriptionsEndWithTheirSession) {
  ServerFixture f;
  {
    LineClient c(f.port());
    subscribe(c, R"({"id":1,"op":"subscribe","attr":"z"})");
    subscribe(c, R"({"id":2,"op":"subscribe","attr":"x","period":0.5})");
    EXPECT_EQ(f.server->stats().subscriptions, 2u);
  }
  EXPECT_TRUE(eventually([&] { return f.server->stats().subscriptions == 0; }));
  EXPECT_TRUE(eventually([&] { return f.server->stats().sessions_active == 0; }));
}

TEST(Events, UnsubscribeAll) {
  ServerFixture f;
  LineClient c(f.port());
  subscribe(c, R"({"id":1,"op":"subscribe","attr":"z"})");
  subscribe(c, R"({"id":2,"op":"subscribe","attr":"x"})");
  EXPECT_EQ(c.request(R"({"id":3,"op":"unsubscribe","all":true})")["removed"], 2);
  EXPECT_EQ(f.server->stats().subscriptions, 0u);
}

TEST(Events, TheSubscriptionLimitPerSession) {
  server::ServerOptions options;
  options.max_subscriptions_per_session = 2;
  ServerFixture f(options);
  LineClient c(f.port());
  subscribe(c, R"({"id":1,"op":"subscribe","attr":"z"})");
  subscribe(c, R"({"id":2,"op":"subscribe","attr":"x"})");
  const Json third = c.request(R"({"id":3,"op":"subscribe","attr":"y"})");
  EXPECT_EQ(third["error"]["reason"], "NOT_ALLOWED");
}

TEST(TextWatch, PrintsUntilTheNextLine) {
  ServerFixture f;
  LineClient c(f.port());
  f.device().set("z", 0.25);
  const std::string reply = c.text("watch z 0.02");
  EXPECT_THAT(reply, MatchesRegex("watching z every 0.02 s \\(sub [0-9]+\\); any line stops it"));
  for (int i = 0; i < 3; ++i) EXPECT_THAT(c.read_line().value_or(""), MatchesRegex("[0-9:.]+ z = 0.250000 mm VALID"));
  c.send_line("");
  // Watch lines already on their way may come first; then the confirmation.
  std::string line;
  for (int i = 0; i < 100 && line != "watch stopped"; ++i) line = c.read_line().value_or("<timeout>");
  EXPECT_EQ(line, "watch stopped");
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_EQ(c.text("ping"), "pong");
}

TEST(TextWatch, AnyLineEndsItAndIsNotRunUnlessItStops) {
  ServerFixture f;
  LineClient c(f.port());
  EXPECT_THAT(c.text("watch x y 0.05"), StartsWith("watching x y every 0.05 s"));
  EXPECT_THAT(c.read_line().value_or(""), HasSubstr(" x = "));
  c.send_line("read z");  // typed to end the watch: not a request
  std::string line;
  for (int i = 0; i < 100 && line.rfind("watch stopped", 0) != 0; ++i) line = c.read_line().value_or("<timeout>");
  EXPECT_EQ(line, "watch stopped; 'read z' was not run: a line typed during a watch only ends it (stop and abort are "
                  "run); type it again");
  EXPECT_TRUE(eventually([&] { return f.server->stats().subscriptions == 0; }));
  EXPECT_EQ(c.text("read z"), "z = 0.000000 mm VALID");  // typed again, it is
  // A token typed then is not echoed back.
  EXPECT_THAT(c.text("watch x 0.05"), StartsWith("watching x every 0.05 s"));
  c.send_line("login 0123456789abcdef0123456789abcdef");
  line.clear();
  for (int i = 0; i < 100 && line.rfind("watch stopped", 0) != 0; ++i) line = c.read_line().value_or("<timeout>");
  EXPECT_THAT(line, StartsWith("watch stopped; 'login ...' was not run"));
}

TEST(TextWatch, OnChangeAndUnwatch) {
  ServerFixture f;
  LineClient c(f.port());
  EXPECT_THAT(c.text("watch z change abs=0.1"), MatchesRegex("watching z on change \\(sub [0-9]+\\); any line stops it"));
  EXPECT_THAT(c.read_line().value_or(""), HasSubstr("z = 0.000000 mm VALID"));
  f.device().set("z", 0.5, dev::Quality::CHANGING);
  EXPECT_THAT(c.read_line().value_or(""), HasSubstr("z = 0.500000 mm CHANGING"));
  // `unwatch` is a line too: it ends the watch before it runs, so it finds none left.
  EXPECT_EQ(c.text("unwatch"), "unwatched 0");
  EXPECT_EQ(f.server->stats().subscriptions, 0u);
}

TEST(SlowReader, LosesEventsButNeverBlocksOthersOrGrowsWithoutBound) {
  server::ServerOptions options;
  options.max_queued_events = 32;
  options.socket_send_buffer = 4096;
  ServerFixture f(options);
  LineClient slow(f.port(), 4096);
  ASSERT_TRUE(slow.send_line(R"({"id":1,"op":"subscribe","attrs":["z","x"]})"));
  // The slow client never reads from here on.
  ASSERT_TRUE(eventually([&] { return f.server->stats().subscriptions == 1; }));

  std::atomic<bool> storm{true};
  std::thread worker([&] {
    for (int i = 0; storm.load() && i < 2'000'000; ++i) {
      f.device().set("z", i * 1e-6);
      f.device().set("x", -i * 1e-6);
    }
  });
  const bool dropped = eventually([&] { return f.server->stats().events_dropped > 0; }, 30);

  // Meanwhile another client gets every one of its replies.
  LineClient fast(f.port());
  int answered = 0;
  for (int i = 0; i < 100; ++i) answered += fast.request(fmt::format(R"({{"id":{},"op":"ping"}})", i))["id"] == i;
  storm = false;
  worker.join();

  EXPECT_TRUE(dropped);
  EXPECT_EQ(answered, 100);
  const auto stats = f.server->stats();
  for (const auto& session : stats.sessions) {
    EXPECT_LE(session.queued, options.max_queued_events + 1) << session.peer;
  }
  // The slow client's subscribe reply was never dropped: it is the first line it reads.
  const Json first = slow.next_reply();
  EXPECT_EQ(first["id"], 1);
  EXPECT_EQ(first["ok"], true);
}

}  // namespace
}  // namespace hexapod::test
