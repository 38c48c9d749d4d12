// The dispatcher alone, with requests built in process (what no client can send).
#include "hexapod/server/dispatcher.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fmt/format.h>

#include <limits>
#include <optional>
#include <stdexcept>

#include "test_support.hpp"

namespace hexapod::test {
namespace {

using protocol::Op;
using protocol::Request;

struct DispatcherTest : ::testing::Test {
  DispatcherTest() { registry.add(device); }
  std::shared_ptr<FakeDevice> device = std::make_shared<FakeDevice>();
  dev::Registry registry;
  server::Dispatcher dispatcher{registry};
};

TEST_F(DispatcherTest, NonFiniteValuesNeverReachTheDevice) {
  Request write;
  write.op = Op::Write;
  write.attr = "z";
  write.value = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(dispatcher.dispatch(write).error->reason, dev::reason::kInvalidValue);
  Request move;
  move.op = Op::Command;
  move.name = "MoveTo";
  move.arg = {{"z", std::numeric_limits<double>::infinity()}};
  EXPECT_EQ(dispatcher.dispatch(move).error->reason, dev::reason::kInvalidValue);
  EXPECT_TRUE(device->commands().empty());
}

TEST_F(DispatcherTest, ExceptionsBecomeInternalErrors) {
  Request request;
  request.op = Op::Command;
  request.name = "Throw";
  const auto reply = dispatcher.dispatch(request);
  ASSERT_TRUE(reply.error.has_value());
  EXPECT_EQ(reply.error->reason, dev::reason::kInternal);
  EXPECT_EQ(reply.error->desc, "command failed: the fake device threw");
}

TEST_F(DispatcherTest, TextReadsCarryUnitsForTheConsole) {
  Request request;
  request.op = Op::Read;
  request.form = protocol::Form::Text;
  request.attrs = {"theta"};
  const auto reply = dispatcher.dispatch(request);
  ASSERT_FALSE(reply.error.has_value());
  EXPECT_EQ(reply.text_meta["theta"]["unit"], "deg");
  EXPECT_EQ(reply.text_meta["theta"]["format"], "%.4f");
  // The JSON form sends none of it.
  request.form = protocol::Form::Json;
  EXPECT_TRUE(dispatcher.dispatch(request).text_meta.is_null());
}

TEST_F(DispatcherTest, CommandsWithoutResultHaveNoResultField) {
  Request request;
  request.op = Op::Command;
  request.name = "Stop";
  request.id = 7;
  EXPECT_EQ(protocol::encode_reply(request, dispatcher.dispatch(request)), "{\"id\":7,\"ok\":true}\n");
}

TEST_F(DispatcherTest, OpsOfTheSessionAreNotTheDispatchers) {
  Request request;
  request.op = Op::Unsubscribe;
  EXPECT_EQ(dispatcher.dispatch(request).error->reason, dev::reason::kInternal);
  // Neither is any op whose row says it runs in the session (select among them).
  for (const protocol::OpInfo& row : protocol::kOps) {
    if (row.runs_on != protocol::RunsOn::Session) continue;
    request.op = row.op;
    const auto reply = dispatcher.dispatch(request);
    ASSERT_TRUE(reply.error.has_value()) << row.name;
    EXPECT_EQ(reply.error->desc, fmt::format("op {} is not handled by the dispatcher", row.name));
  }
}

TEST_F(DispatcherTest, AnOpThatThrowsIsAnsweredByTheOneGuard) {
  Request request;
  request.op = Op::Subscribe;
  const auto reply = server::answer_guarded(request, []() -> protocol::Reply { throw std::runtime_error("the hub threw"); });
  ASSERT_TRUE(reply.error.has_value());
  EXPECT_EQ(reply.error->reason, dev::reason::kInternal);
  EXPECT_EQ(reply.error->desc, "subscribe failed: the hub threw");
  const auto later = server::answer_guarded(request, []() -> std::optional<protocol::Reply> { throw 7; });
  ASSERT_TRUE(later.has_value());
  EXPECT_EQ(later->error->desc, "subscribe failed");
}

}  // namespace
}  // namespace hexapod::test
