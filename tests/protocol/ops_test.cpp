// The op table (hexapod/protocol/ops.hpp) against what reads it: the JSON codec, help
// and the unknown-op message. tests/server/access_test.cpp checks its roles.
#include "hexapod/protocol/ops.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fmt/format.h>
#include <string>
#include <vector>

#include "hexapod/protocol/json_codec.hpp"

namespace hexapod::protocol {
namespace {

using ::testing::HasSubstr;

TEST(OpTable, EveryNameDecodesToItsOpAndEncodesBack) {
  for (const OpInfo& row : kOps) {
    EXPECT_EQ(op_from_string(row.name), row.op) << row.name;
    EXPECT_STREQ(to_string(row.op), row.name);
    // Decoding sets the op before it reads the op's fields: a missing field is refused
    // with the op named, never as an unknown op.
    const Decoded decoded = decode_json(fmt::format(R"({{"op":"{}"}})", row.name));
    EXPECT_EQ(decoded.request.op, row.op) << row.name;
    if (!decoded.ok()) {
      EXPECT_THAT(decoded.error->desc, ::testing::Not(HasSubstr("unknown op"))) << row.name;
    }
  }
}

TEST(OpTable, HelpAndTheUnknownOpMessageListEveryOp) {
  std::string every_op;
  for (const OpInfo& row : kOps) every_op += (every_op.empty() ? "" : ", ") + std::string(row.name);
  const Decoded unknown = decode_json(R"({"id":3,"op":"fly"})");
  ASSERT_FALSE(unknown.ok());
  EXPECT_EQ(unknown.error->reason, dev::reason::kBadRequest);
  EXPECT_EQ(unknown.error->desc, "unknown op \"fly\" (ops: " + every_op + ")");
  EXPECT_EQ(unknown.request.id, 3);
  ASSERT_EQ(op_names().size(), kOps.size());
  for (std::size_t i = 0; i < kOps.size(); ++i) EXPECT_EQ(op_names()[i], kOps[i].name);
}

TEST(OpTable, OnlyWhatStopsOrShowsTheStateIsServedInAReservedSlot) {
  // docs/protocol.md, Connections and limits: state and status, the device to stop,
  // logging in to get the role that stops, and leaving (commands that stop pass by
  // their CommandInfo, not by their op).
  std::vector<std::string> served;
  for (const OpInfo& row : kOps)
    if (row.in_reserved_slot) served.emplace_back(row.name);
  EXPECT_THAT(served, ::testing::UnorderedElementsAre("state", "status", "select", "ping", "help", "login", "quit"));
}

TEST(OpTable, DeviceCallsNeverRunOnTheIoThread) {
  for (const OpInfo& row : kOps)
    if (row.runs_on == RunsOn::IoThread) {
      EXPECT_THAT(std::vector<std::string>({"ping", "help"}), ::testing::Contains(row.name));
    }
}

}  // namespace
}  // namespace hexapod::protocol
