// Reply framing against ../shared/spec/galil-dmc.md: ':' / value CR LF ':' / '?',
// leading space on data, unsolicited bytes with bit 7 set, binary QR replies.
#include <gtest/gtest.h>

#include "hexapod/protocol/galil_errors.hpp"
#include "hexapod/protocol/galil_reply.hpp"

namespace hexapod::protocol {
namespace {

TEST(GalilFormat, NumbersAsMgPrintsThem) {
  EXPECT_EQ(galil_format_number(500), " 500.0000");
  EXPECT_EQ(galil_format_number(-1.25), "-1.2500");
  EXPECT_EQ(galil_format_number(-0.00001), " 0.0000");
  EXPECT_EQ(galil_format_number(2, 2), " 2.00");
  EXPECT_EQ(galil_format_integer(1000), " 1000");
  EXPECT_EQ(galil_format_integer(-5), "-5");
  const std::int64_t values[] = {1, 2, -3};
  EXPECT_EQ(galil_format_integers(values), " 1, 2,-3");
  EXPECT_EQ(galil_value_reply(" 7"), " 7\r\n:");
}

TEST(GalilReplyReader, SplitsCompoundRepliesInCommandOrder) {
  GalilReplyReader reader;
  reader.feed(std::string_view(":? 12, 3\r\n::"));
  auto r1 = reader.next();
  ASSERT_TRUE(r1);
  EXPECT_EQ(r1->kind, GalilReply::Kind::ok);
  auto r2 = reader.next();
  ASSERT_TRUE(r2);
  EXPECT_EQ(r2->kind, GalilReply::Kind::rejected);
  EXPECT_FALSE(r2->ok());
  auto r3 = reader.next();
  ASSERT_TRUE(r3);
  EXPECT_EQ(r3->kind, GalilReply::Kind::value);
  EXPECT_EQ(r3->text, " 12, 3");
  EXPECT_EQ(r3->trimmed(), "12, 3");
  auto r4 = reader.next();
  ASSERT_TRUE(r4);
  EXPECT_EQ(r4->kind, GalilReply::Kind::ok);
  EXPECT_FALSE(reader.next());
}

TEST(GalilReplyReader, WaitsForTheTerminatorAcrossReads) {
  GalilReplyReader reader;
  reader.feed(std::string_view(" 50"));
  EXPECT_FALSE(reader.next());
  reader.feed(std::string_view("0.0000\r"));
  EXPECT_FALSE(reader.next());
  reader.feed(std::string_view("\n"));
  EXPECT_FALSE(reader.next());
  reader.feed(std::string_view(":"));
  auto r = reader.next();
  ASSERT_TRUE(r);
  EXPECT_EQ(r->text, " 500.0000");
  EXPECT_EQ(reader.pending_bytes(), 0u);
}

TEST(GalilReplyReader, AColonInsideTheTextDoesNotEndTheReply) {
  GalilReplyReader reader;
  reader.feed(std::string_view("TIME: 12:30\r\n:"));
  auto r = reader.next();
  ASSERT_TRUE(r);
  EXPECT_EQ(r->text, "TIME: 12:30");
}

TEST(GalilReplyReader, SeparatesUnsolicitedBytesWithBit7) {
  GalilReplyReader reader;
  std::string bytes = " 1\r\n";
  for (char c : std::string("HELLO\r\n")) bytes.push_back(static_cast<char>(static_cast<unsigned char>(c) | 0x80));
  bytes += ":";
  reader.feed(bytes);
  auto r = reader.next();
  ASSERT_TRUE(r);
  EXPECT_EQ(r->text, " 1");
  EXPECT_EQ(reader.take_unsolicited(), "HELLO\r\n");
  EXPECT_EQ(reader.take_unsolicited(), "");
}

TEST(GalilReplyReader, BinaryReplyTakesItsBytesRaw) {
  GalilReplyReader reader;
  reader.expect_binary(4);
  std::string bytes = "\x87\xff\x3a\x3f";  // contains ':' and '?' and bit-7 bytes
  bytes += ": 5\r\n:";
  reader.feed(bytes);
  auto r = reader.next();
  ASSERT_TRUE(r);
  EXPECT_EQ(r->kind, GalilReply::Kind::binary);
  ASSERT_EQ(r->bytes.size(), 4u);
  EXPECT_EQ(r->bytes[2], 0x3a);
  auto v = reader.next();
  ASSERT_TRUE(v);
  EXPECT_EQ(v->text, " 5");
}

TEST(GalilReplyReader, RejectedBinaryRequestIsOneQuestionMark) {
  GalilReplyReader reader;
  reader.expect_binary(370);
  reader.feed(std::string_view("?"));
  auto r = reader.next();
  ASSERT_TRUE(r);
  EXPECT_EQ(r->kind, GalilReply::Kind::rejected);
}

TEST(GalilNumbers, ParsesCommaAndSpaceSeparatedValues) {
  auto v = parse_galil_numbers(" 1, 2,-3");
  ASSERT_TRUE(v);
  EXPECT_EQ(*v, (std::vector<double>{1, 2, -3}));
  auto m = parse_galil_numbers(" 1.0000 2.5000");
  ASSERT_TRUE(m);
  EXPECT_EQ(*m, (std::vector<double>{1, 2.5}));
  EXPECT_FALSE(parse_galil_numbers(" 1, x"));
}

TEST(GalilNumbers, GarbageThatLooksNumericIsNoValue) {
  // from_chars reads these; a controller never sends them (found by the galil_reply fuzz target).
  for (const char* garbage : {" 1, nan,-3", " inf", " 1e999", " +-5", " 0x10"})
    EXPECT_FALSE(parse_galil_numbers(garbage)) << garbage;
  auto plus = parse_galil_numbers(" +5, -0");
  ASSERT_TRUE(plus);
  EXPECT_EQ(*plus, (std::vector<double>{5, 0}));
}

TEST(GalilErrors, CodesAndTextsOfTheSpec) {
  EXPECT_EQ(galil_error_code(GalilError::unrecognized_command), 1);
  EXPECT_EQ(galil_error_text(GalilError::unrecognized_command), "Unrecognized command");
  EXPECT_EQ(galil_error_code(GalilError::number_out_of_range), 6);
  EXPECT_EQ(galil_error_code(GalilError::not_valid_while_running), 7);
  EXPECT_EQ(galil_error_code(GalilError::begin_with_motor_off), 20);
  EXPECT_EQ(galil_error_code(GalilError::begin_into_limit_switch), 22);
  for (int code = 100; code <= 105; ++code) EXPECT_TRUE(is_known_galil_error(code)) << code;
  EXPECT_EQ(galil_error_text(GalilError::ecam_bad_table_index), "Improper index into ET (must be 0-256)");
  EXPECT_FALSE(is_known_galil_error(0));
  EXPECT_FALSE(is_known_galil_error(99));
}

}  // namespace
}  // namespace hexapod::protocol
