// Per-connection limits and the server's lifecycle: overlong lines, idle timeout,
// connection limit, replies never dropped, bad input isolated, orderly stop, bind errors.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <thread>

#include "test_support.hpp"

namespace hexapod::test {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

server::ServerOptions with_max_line(std::size_t bytes) {
  server::ServerOptions options;
  options.max_line_length = bytes;
  return options;
}

TEST(Limits, AnOverlongLineIsRefusedAndDiscardedTheSessionLives) {
  ServerFixture f(with_max_line(1024));
  LineClient c(f.port());
  c.send_line(std::string(5000, 'a'));
  EXPECT_EQ(c.read_line(), "ERROR LINE_TOO_LONG: a line may hold at most 1024 bytes; this one was discarded");
  EXPECT_EQ(c.text("ping"), "pong");
  EXPECT_EQ(f.server->stats().lines_too_long, 1u);
}

TEST(Limits, AnOverlongJsonLineIsAnsweredInJson) {
  ServerFixture f(with_max_line(256));
  LineClient c(f.port());
  c.send_line(R"({"id":1,"op":"write","attr":"label","value":")" + std::string(1000, 'x') + R"("})");
  const Json reply = c.next_reply();
  EXPECT_EQ(reply["id"], nullptr);
  EXPECT_EQ(reply["error"]["reason"], "LINE_TOO_LONG");
  EXPECT_EQ(c.request(R"({"id":2,"op":"read","attrs":["label"]})")["values"]["label"]["value"], "m3");
}

TEST(Limits, AnOverlongLineArrivingInPiecesGetsOneError) {
  ServerFixture f(with_max_line(1000));
  LineClient c(f.port());
  for (int i = 0; i < 20; ++i) {
    ASSERT_TRUE(c.send(std::string(300, 'b')));
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  c.send("\nping\n");
  EXPECT_THAT(c.read_line().value_or(""), StartsWith("ERROR LINE_TOO_LONG"));
  EXPECT_EQ(c.read_line(), "pong");
}

TEST(Limits, ALineOfExactlyTheLimitIsRead) {
  ServerFixture f(with_max_line(64));
  LineClient c(f.port());
  const std::string line = "read " + std::string(59, 'q');
  ASSERT_EQ(line.size(), 64u);
  EXPECT_THAT(c.text(line), StartsWith("ERROR UNKNOWN_ATTRIBUTE"));
}

TEST(Limits, IdleClientsAreToldAndClosed) {
  server::ServerOptions options;
  options.idle_timeout = 0.2;
  ServerFixture f(options);
  LineClient silent(f.port());
  EXPECT_EQ(silent.read_line(), "ERROR TIMEOUT: no input for 0.2 s; closing the connection");
  EXPECT_TRUE(silent.wait_closed());
  EXPECT_EQ(f.server->stats().idle_closed, 1u);
}

TEST(Limits, AnIdleJsonClientGetsAJsonFarewell) {
  server::ServerOptions options;
  options.idle_timeout = 0.2;
  ServerFixture f(options);
  LineClient c(f.port());
  EXPECT_EQ(c.request(R"({"id":1,"op":"ping"})")["ok"], true);
  const Json farewell = c.next_event();
  EXPECT_EQ(farewell["event"], "closing");
  EXPECT_EQ(farewell["error"]["reason"], "TIMEOUT");
  EXPECT_TRUE(c.wait_closed());
}

TEST(Limits, ActiveClientsOutliveTheIdleTimeout) {
  server::ServerOptions options;
  options.idle_timeout = 0.3;
  ServerFixture f(options);
  LineClient c(f.port());
  for (int i = 0; i < 12; ++i) {  // 0.6 s or more in all, never 0.3 s silent
    ASSERT_EQ(c.text("ping"), "pong") << i;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
}

TEST(Limits, ConnectionsOverTheLimitAreRefusedWithAReason) {
  server::ServerOptions options;
  options.max_sessions = 3;
  options.reserved_sessions = 0;  // no slots beyond the limit: refused outright
  ServerFixture f(options);
  std::vector<std::unique_ptr<LineClient>> clients;
  for (int i = 0; i < 3; ++i) {
    clients.push_back(std::make_unique<LineClient>(f.port()));
    ASSERT_EQ(clients.back()->text("ping"), "pong");
  }
  LineClient extra(f.port());
  EXPECT_EQ(extra.read_line(),
            "ERROR NOT_ALLOWED: the server has 3 connections open, its maximum (max_sessions = 3); try again later");
  EXPECT_TRUE(extra.wait_closed());
  clients.pop_back();
  EXPECT_TRUE(eventually([&] { return f.server->stats().sessions_active == 2; }));
  LineClient later(f.port());
  EXPECT_EQ(later.text("ping"), "pong");
  EXPECT_EQ(f.server->stats().sessions_refused, 1u);
}

// ---- one address, reserved slots (a Stop is always served) ---------------------------

TEST(Limits, OneAddressHoldsNoMoreThanItsCap) {
  server::ServerOptions options;
  options.max_sessions_per_address = 2;
  options.reserved_sessions = 0;
  ServerFixture f(options);
  LineClient a(f.port(), 0, "127.0.0.2");
  LineClient b(f.port(), 0, "127.0.0.2");
  ASSERT_EQ(a.text("ping"), "pong");
  ASSERT_EQ(b.text("ping"), "pong");
  LineClient third(f.port(), 0, "127.0.0.2");
  EXPECT_EQ(third.read_line(), "ERROR NOT_ALLOWED: 127.0.0.2 already has 2 connections open, the most one address may "
                               "hold (max_sessions_per_address = 2); try again later");
  EXPECT_TRUE(third.wait_closed());
  LineClient other(f.port(), 0, "127.0.0.1");  // another address is not held back
  EXPECT_EQ(other.text("ping"), "pong");
  EXPECT_EQ(f.server->stats().sessions_refused, 1u);
}

TEST(Limits, AConnectionOverItsAddressCapIsServedStopAndStateOnly) {
  server::ServerOptions options;
  options.max_sessions_per_address = 2;
  ServerFixture f(options);
  LineClient a(f.port(), 0, "127.0.0.2");
  LineClient b(f.port(), 0, "127.0.0.2");
  ASSERT_EQ(a.text("ping"), "pong");
  ASSERT_EQ(b.text("ping"), "pong");
  LineClient third(f.port(), 0, "127.0.0.2");
  EXPECT_EQ(third.text("read z"),
            "ERROR NOT_ALLOWED: 127.0.0.2 already has 2 connections open, the most one address may hold "
            "(max_sessions_per_address = 2): this connection has one of the reserved slots, where only Stop, Abort, "
            "state and status are served; close some connections and try read again");
  EXPECT_THAT(third.text("move z=1"), StartsWith("ERROR NOT_ALLOWED: 127.0.0.2 already has 2 connections open"));
  EXPECT_EQ(third.text("stop"), "OK");
  EXPECT_EQ(third.text("abort"), "OK");
  EXPECT_EQ(third.text("state"), "ON");
  EXPECT_EQ(third.text("device sim/hexapod/m3"), "device sim/hexapod/m3");  // which device to stop
  const Json status = third.request(R"({"id":4,"op":"status"})");
  EXPECT_EQ(status["ok"], true) << status.dump();
  const auto commands = f.device().commands();
  ASSERT_EQ(commands.size(), 2u);  // the move never reached the device
  EXPECT_EQ(commands[0].first, "Stop");
  EXPECT_EQ(commands[1].first, "Abort");
  EXPECT_EQ(f.server->stats().sessions_reserved, 1u);
}

TEST(Limits, StopIsServedWhenEverySlotIsTaken) {
  server::ServerOptions options;
  options.max_sessions = 4;
  options.max_sessions_per_address = 2;
  options.reserved_sessions = 2;
  ServerFixture f(options);
  std::vector<std::unique_ptr<LineClient>> idle;
  for (const char* from : {"127.0.0.2", "127.0.0.2", "127.0.0.3", "127.0.0.3"}) {
    idle.push_back(std::make_unique<LineClient>(f.port(), 0, from));
    ASSERT_EQ(idle.back()->text("ping"), "pong");
  }
  LineClient operator_console(f.port(), 0, "127.0.0.4");
  EXPECT_EQ(operator_console.text("write z 1"),
            "ERROR NOT_ALLOWED: the server has 4 connections open, its maximum (max_sessions = 4): this connection has "
            "one of the reserved slots, where only Stop, Abort, state and status are served; close some connections "
            "and try write z again");
  EXPECT_EQ(operator_console.text("stop"), "OK");
  // A flood of one address into the reserve evicts its own connections, not the console's.
  std::vector<std::unique_ptr<LineClient>> flood;
  for (int i = 0; i < 5; ++i) {
    flood.push_back(std::make_unique<LineClient>(f.port(), 0, "127.0.0.5"));
    ASSERT_EQ(flood.back()->text("ping"), "pong") << i;
  }
  EXPECT_EQ(operator_console.text("stop"), "OK");
  EXPECT_EQ(flood.front()->read_line(),
            "ERROR NOT_ALLOWED: a newer connection took this reserved slot; closing the connection");
  EXPECT_TRUE(flood.front()->wait_closed());
  EXPECT_EQ(flood.back()->text("ping"), "pong");
  EXPECT_EQ(f.server->stats().sessions_reserved, 2u);
  EXPECT_EQ(f.device().value("z"), Json(0.0));
}

TEST(Limits, AReservedSlotIsNotForStaying) {
  server::ServerOptions options;
  options.max_sessions = 1;
  options.idle_timeout = 0.2;  // a reserved slot closes after 10 s idle, or this when shorter
  ServerFixture f(options);
  LineClient ordinary(f.port());
  ASSERT_EQ(ordinary.text("ping"), "pong");
  LineClient reserved(f.port());
  ASSERT_EQ(reserved.text("state"), "ON");
  EXPECT_EQ(reserved.read_line(5), "ERROR TIMEOUT: no input for 0.2 s in a reserved slot; closing the connection");
  EXPECT_TRUE(reserved.wait_closed());
}

TEST(Limits, RepliesAreNeverDroppedWhenTheClientReadsLate) {
  server::ServerOptions options;
  options.max_queued_reply_bytes = 4096;
  options.socket_send_buffer = 4096;
  ServerFixture f(options);
  LineClient c(f.port(), 4096);
  constexpr int kRequests = 3000;
  std::thread sender([&] {
    for (int i = 0; i < kRequests; ++i) c.send_line(fmt::format(R"({{"id":{},"op":"read","attrs":["x","y","z"]}})", i));
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(200));  // let the queues fill up
  int in_order = 0;
  for (int i = 0; i < kRequests; ++i) in_order += c.next_reply()["id"] == i;
  sender.join();
  EXPECT_EQ(in_order, kRequests);
  EXPECT_EQ(f.server->stats().events_dropped, 0u);
}

TEST(Limits, EachBadInputLeavesTheDeviceAndOtherClientsAsTheyWere) {
  ServerFixture f(with_max_line(512));
  EXPECT_EQ(f.device().value("z"), Json(0.0));
  LineClient good(f.port());
  EXPECT_EQ(good.text("write z 1"), "OK");
  const std::vector<std::string> bad_inputs = {
      R"({"id":1,"op":"write","attr":"z","value":NaN})",
      "write z nan",
      "move z=inf",
      std::string(2000, '{'),
      std::string("\xff\xfe\x00\x01 garbage", 12),
      R"({"id":2,"op":"write","attr":"z","value":"1"})",
      R"({"id":3,"op":"command","name":"MoveTo","arg":[1,2,3]})",
      "write z 100",
      R"({"id":4})",
      "cmd Throw",
      "]]]]",
  };
  for (const auto& input : bad_inputs) {
    LineClient bad(f.port());
    bad.send_line(input);
    const auto answer = bad.read_line();
    ASSERT_TRUE(answer.has_value()) << input;
    const Json parsed = Json::parse(*answer, nullptr, false);
    const bool error = answer->rfind("ERROR ", 0) == 0 || (parsed.is_object() && parsed["ok"] == false);
    EXPECT_TRUE(error) << input << " -> " << *answer;
    EXPECT_EQ(bad.text("ping"), "pong") << input;
    EXPECT_EQ(good.text("read z"), "z = 1.000000 mm VALID") << input;
  }
  EXPECT_EQ(f.device().value("z"), Json(1));
}

TEST(Lifecycle, StopClosesEveryClientAndWaitReturns) {
  auto device = std::make_shared<FakeDevice>();
  dev::Registry registry;
  registry.add(device);
  server::ServerOptions options;
  options.port = 0;
  server::Server server(registry, options);
  ASSERT_TRUE(server.start());
  EXPECT_TRUE(device->has_listener());
  LineClient a(server.port());
  LineClient b(server.port());
  EXPECT_EQ(a.text("ping"), "pong");
  EXPECT_EQ(b.request(R"({"id":1,"op":"subscribe","attr":"z","period":0.01})")["ok"], true);
  std::thread stopper([&] { server.stop(); });  // from another thread, as a signal watcher would
  stopper.join();
  server.wait();
  EXPECT_TRUE(server.stopped());
  EXPECT_TRUE(a.wait_closed());
  EXPECT_TRUE(b.wait_closed());
  EXPECT_FALSE(device->has_listener());
  LineClient late(server.port());
  EXPECT_FALSE(late.connected() && late.read_line(0.5).has_value());
  server.stop();  // idempotent
}

TEST(Lifecycle, PortZeroPicksAFreePortAndBindErrorsAreReported) {
  dev::Registry registry;
  registry.add(std::make_shared<FakeDevice>());
  server::ServerOptions options;
  options.port = 0;
  server::Server first(registry, options);
  ASSERT_TRUE(first.start());
  EXPECT_GT(first.port(), 0);
  options.port = first.port();
  server::Server second(registry, options);
  const auto taken = second.start();
  ASSERT_FALSE(taken);
  EXPECT_THAT(taken.error().desc, HasSubstr(fmt::format("cannot bind 127.0.0.1:{}", first.port())));
  options.bind_address = "not-an-address";
  server::Server third(registry, options);
  const auto bad = third.start();
  ASSERT_FALSE(bad);
  EXPECT_THAT(bad.error().desc, HasSubstr("bad bind address 'not-an-address'"));
}

TEST(Lifecycle, BindHoldsThePortBeforeAnyoneIsServed) {
  // hexapodd binds before it touches a drive: a second daemon fails on the port first.
  dev::Registry registry;
  server::ServerOptions options;
  options.port = 0;
  server::Server server(registry, options);
  ASSERT_TRUE(server.bind());
  ASSERT_GT(server.port(), 0);
  options.port = server.port();
  server::Server second(registry, options);
  const auto taken = second.bind();
  ASSERT_FALSE(taken);
  EXPECT_EQ(taken.error().reason, dev::reason::kNotAllowed);
  EXPECT_THAT(taken.error().desc, StartsWith(fmt::format("127.0.0.1:{} is in use", server.port())));
  LineClient early(server.port());  // in the backlog: connected, not yet served
  ASSERT_TRUE(early.connected());
  EXPECT_FALSE(early.read_line(0.1).has_value());
  auto device = std::make_shared<FakeDevice>();
  registry.add(device);  // devices come after the bind
  ASSERT_TRUE(server.start());
  EXPECT_TRUE(device->has_listener());
  EXPECT_EQ(early.text("read z"), "z = 0.000000 mm VALID");
}

TEST(Lifecycle, DestroyingARunningServerStopsIt) {
  dev::Registry registry;
  registry.add(std::make_shared<FakeDevice>());
  server::ServerOptions options;
  options.port = 0;
  options.io_threads = 2;
  auto server = std::make_unique<server::Server>(registry, options);
  ASSERT_TRUE(server->start());
  LineClient c(server->port());
  EXPECT_EQ(c.text("ping"), "pong");
  server.reset();
  EXPECT_TRUE(c.wait_closed());
}

}  // namespace
}  // namespace hexapod::test
